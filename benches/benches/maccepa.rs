//! MACCEPA: the per-cycle forward torque and inverse solves the controller calls at 1 kHz, the
//! peak search, the motor sample, and the Eq. 4 design search over the default grid.
use ankle_core::GaitCycle;
use ankle_core::maccepa::{
    Maccepa, default_pretension_grid_m, default_spring_grid_n_per_m, design_search,
};
use ankle_core::motor::Drive;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn per_cycle(c: &mut Criterion) {
    let m = Maccepa::cyberlegs_alpha();
    let at = m.at(0.007).expect("valid pretension");
    let t_max = at.peak().torque_nm;
    // Targets sweep the gait's range, ±135 N·m, so the iteration count varies as in use.
    let mut i = 0u32;
    let mut next = move || {
        i = i.wrapping_add(1);
        (i % 1000) as f64 / 1000.0 * 2.0 - 1.0
    };
    c.bench_function("maccepa_torque", |b| {
        b.iter(|| black_box(m.torque(black_box(next() * 0.6), 0.007)))
    });
    c.bench_function("maccepa_torque_and_stiffness", |b| {
        b.iter(|| black_box(m.torque_and_stiffness(black_box(next() * 0.6), 0.007)))
    });
    c.bench_function("maccepa_inverse_cached_peak", |b| {
        b.iter(|| black_box(at.inverse(black_box(next() * 135.0))))
    });
    c.bench_function("maccepa_inverse_near_peak", |b| {
        b.iter(|| black_box(at.inverse(black_box(t_max * (0.99 + 0.01 * next().abs())))))
    });
    // The 1 kHz case: consecutive targets of a 1000-sample stride, warm-started from the last α.
    let g = GaitCycle::winter1991().scaled_to(80.0, 1.0).unwrap().resampled(1000).unwrap();
    let taus = g.ankle_torque_nm().to_vec();
    let (mut k, mut prev) = (0usize, 0.0f64);
    c.bench_function("maccepa_inverse_warm_along_stride", |b| {
        b.iter(|| {
            k = (k + 1) % taus.len();
            prev = at.inverse_near(black_box(taus[k]), prev).unwrap_or(0.0);
            black_box(prev)
        })
    });
    c.bench_function("maccepa_inverse_with_peak_search", |b| {
        b.iter(|| black_box(m.inverse(black_box(next() * 135.0), 0.007)))
    });
    c.bench_function("maccepa_peak", |b| b.iter(|| black_box(m.peak(black_box(0.007)))));
    c.bench_function("maccepa_pretension_for", |b| {
        b.iter(|| black_box(m.pretension_for(black_box(-100.0), black_box(-0.45))))
    });
    let d = Drive::re30_60w_86_and_10_to_1();
    c.bench_function("motor_sample", |b| {
        b.iter(|| black_box(d.sample(black_box(next()), black_box(-100.0), black_box(10.0))))
    });
}

fn search(c: &mut Criterion) {
    let g = GaitCycle::winter1991().scaled_to(80.0, 1.0).unwrap().resampled(1000).unwrap();
    let (ks, ps) = (default_spring_grid_n_per_m(), default_pretension_grid_m());
    let mut group = c.benchmark_group("maccepa_design_search");
    group.sample_size(10);
    group.bench_function("default_grid_21x21_on_1000_samples", |b| {
        b.iter(|| black_box(design_search(&g, 0.07, 0.1, &ks, &ps).unwrap()))
    });
    let m = Maccepa::cyberlegs_alpha();
    group.bench_function("one_stride_1000_samples", |b| b.iter(|| black_box(m.stride(&g, 0.007))));
    group.finish();
}

criterion_group!(benches, per_cycle, search);
criterion_main!(benches);
