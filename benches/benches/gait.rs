//! Gait reference: the per-cycle `sample(phase)` the controller calls at 1 kHz, and resampling.
use ankle_core::GaitCycle;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let g = GaitCycle::winter1991().scaled_to(80.0, 1.0).expect("valid scaling");
    let mut phase = 0.0;
    c.bench_function("gait_sample_phase", |b| {
        b.iter(|| {
            phase = (phase + 0.001) % 1.0;
            black_box(g.sample(black_box(phase)))
        })
    });
    c.bench_function("gait_resample_1000", |b| b.iter(|| black_box(g.resampled(1000))));
}

criterion_group!(benches, bench);
criterion_main!(benches);
