//! Parallel-spring optimiser (Clarabel LP, Eq 8) at p = 50 and p = 1000 samples (n = 3,
//! w = [1 1 1], Winter 1991 at 80 kg and 1 stride/s), cam synthesis, and the per-cycle spring torque.
//! The Python counterpart (pyankle vs CVXPY + Clarabel on the same data) is
//! `crates/pyankle/bench/bench_spring.py`.
use ankle_core::GaitCycle;
use ankle_core::cam::{Cam, CamLimits, CurvatureForm, smallest_cam_constant};
use ankle_core::spring::{ParallelSpring, Stride, optimize};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const K: [f64; 4] = [41.0, 301.0, 617.0, 439.0];

fn bench(c: &mut Criterion) {
    let base = GaitCycle::winter1991().scaled_to(80.0, 1.0).expect("valid scaling");
    for p in [50, 1000] {
        let g = base.resampled(p).expect("valid resampling");
        let s = Stride::from_gait(&g);
        c.bench_function(&format!("spring_optimize_p{p}_n3"), |b| {
            b.iter(|| black_box(optimize(black_box(&s), 3, [1.0, 1.0, 1.0]).expect("solves")))
        });
    }
    let (lo, hi) = ((-22f64).to_radians(), 20f64.to_radians());
    let cam = Cam::new(&K, 817e3, 1.25e-5, 0.025, 0.0095, 0.00875).expect("Table 3 cam");
    c.bench_function("cam_check_2001", |b| {
        b.iter(|| black_box(cam.check(lo, hi, 2001, CamLimits::default()).expect("real")))
    });
    c.bench_function("cam_profile_361", |b| {
        b.iter(|| black_box(cam.profile(lo, hi, 361).expect("real")))
    });
    c.bench_function("cam_smallest_constant_501", |b| {
        b.iter(|| {
            black_box(
                smallest_cam_constant(
                    &cam,
                    lo,
                    hi,
                    501,
                    CamLimits::default(),
                    0.0,
                    CurvatureForm::Eq26,
                )
                .expect("exists"),
            )
        })
    });
    let spring = ParallelSpring::new(&K).expect("valid");
    let mut th = 0.0_f64;
    c.bench_function("parallel_spring_torque_per_cycle", |b| {
        b.iter(|| {
            th = if th > 0.3 { -0.3 } else { th + 1e-3 };
            black_box(spring.torque_nm(black_box(th)))
        })
    });
    c.bench_function("cam_follower_per_cycle", |b| {
        b.iter(|| {
            th = if th > 0.3 { -0.3 } else { th + 1e-3 };
            black_box(cam.follower(black_box(th)).expect("real"))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
