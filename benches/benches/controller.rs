//! One full controller step (all stages: checks, gait-state machine, phase, desired torque, ET
//! share, MACCEPA inverse, PID, limits, safety), on sensor frames recorded from the simulator in
//! closed loop, so every cycle walks the normal RUNNING path.
//!
//! `cargo bench -p ankle-benches --bench controller -- --warm-up-time 1 --measurement-time 3`

use ankled::config::Config;
use ankled::controller::Controller;
use ankled::sim::closed_loop_frames;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let cfg = Config::default_config();
    // Three strides; cycles repeat with fresh seq and time so the checks always pass.
    let frames = closed_loop_frames(&cfg, 3000).unwrap();
    let mut ctl = Controller::new(&cfg).unwrap();
    let mut k = 0u64;
    // Warm into the walking state (past the state machine's start-up fallback).
    for f in &frames {
        k += 1;
        let _ = ctl.step(k * 1_000_000, f);
    }
    let base = frames.len() as u64;
    let mut i = 1500usize; // start mid-stance of the second stride
    c.bench_function("controller_step", |b| {
        b.iter(|| {
            let mut f = frames[i];
            k += 1;
            f.seq = base + k;
            f.t_sample_ns = k * 1_000_000;
            let out = ctl.step(black_box(k * 1_000_000), black_box(&f));
            i = if i + 1 == frames.len() { 1000 } else { i + 1 };
            black_box(out)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
