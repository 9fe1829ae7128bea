//! The per-cycle MACCEPA and motor calls (what the 1 kHz loop may call) allocate nothing: a
//! counting global allocator sees zero allocations on this thread across many calls.

use ankle_core::maccepa::Maccepa;
use ankle_core::motor::Drive;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCS.with(Cell::get);
    f();
    ALLOCS.with(Cell::get) - before
}

#[test]
fn inverse_forward_peak_pretension_and_motor_sample_allocate_nothing() {
    let m = Maccepa::cyberlegs_alpha();
    let d = Drive::re30_60w_86_and_10_to_1();
    let n = allocations_in(|| {
        let mut acc = 0.0;
        for i in 0..10_000 {
            let x = i as f64 / 10_000.0 * 2.0 - 1.0;
            let at = m.at(0.007).unwrap();
            acc += at.inverse(x * 135.0).unwrap();
            acc += at.inverse_clipped(x * 5000.0).0;
            acc += at.inverse_near(x * 135.0, x).unwrap();
            acc += m.inverse(x * 100.0, 0.003).unwrap();
            acc += at.inverse(1e9).map_or(0.0, |a| a); // the error path too
            acc += m.torque(x, 0.007) + m.stiffness(x, 0.007) + m.energy(x, 0.007);
            acc += m.pretension_for(-100.0, -0.45 - 0.01 * x.abs()).unwrap();
            let s = d.sample(x, -100.0 * x, 10.0);
            acc += s.current_a + f64::from(u8::from(d.limits_of(&s).ok()));
        }
        std::hint::black_box(acc);
    });
    assert_eq!(n, 0, "{n} allocations on the per-cycle path");
}
