//! `Controller::step` allocates nothing: a counting global allocator, armed only around the
//! controller's steps, over three simulated strides of every path (starting, standing, walking
//! with the locks switching, the safe state after a NaN, the fade-out and the final stop).

use ankled::config::Config;
use ankled::controller::Controller;
use ankled::sim::Simulator;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::SeqCst};

struct Counting;
static ARMED: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.load(SeqCst) {
            ALLOCS.fetch_add(1, SeqCst);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ARMED.load(SeqCst) {
            ALLOCS.fetch_add(1, SeqCst);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn controller_step_allocates_nothing_on_any_path() {
    let cfg = Config::default_config();
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut sim = Simulator::new(&cfg).unwrap();
    let mut steps = 0u64;
    let mut modes = [0u64; 5];
    for k in 1..=5000u64 {
        let t = k * 1_000_000;
        let mut out = sim.step(t);
        if k <= 50 {
            out.sensor = ankle_msgs::SensorFrame::default(); // nothing received yet: STARTING
        }
        if (2500..2550).contains(&k) {
            out.sensor.knee_angle_rad = f64::NAN; // → safe state (auto-clears later)
        }
        if k == 3700 {
            ctl.request_stop(t);
        }
        ARMED.store(true, SeqCst);
        let (cmd, st) = ctl.step(t, &out.sensor);
        ARMED.store(false, SeqCst);
        steps += 1;
        modes[st.mode as usize] += 1;
        sim.command(&cmd);
        if ctl.finished() {
            break;
        }
    }
    assert!(steps > 3700, "{steps}");
    assert!(modes.iter().all(|&m| m > 0), "every mode was exercised: {modes:?}");
    assert_eq!(ALLOCS.load(SeqCst), 0, "allocations during {steps} controller steps");
}
