use super::*;
use crate::cam::CamCheck;
use crate::maccepa::MaccepaAt;
use crate::spring::{Stride, optimize};

fn winter(mass: f64, stride: f64, n: usize) -> CodesignStride {
    let g = GaitCycle::winter1991().scaled_to(mass, stride).unwrap();
    CodesignStride::from_gait(&g, n, None).unwrap()
}

/// A stand-in for knee-core's cable torque (ankle-core does not link knee-core): up to 30 % of
/// the push-off torque between 40 and 62 % of the stride under a smooth sin² window (a cable's
/// tension has no steps), zero elsewhere.
fn with_synthetic_et(mut s: CodesignStride) -> CodesignStride {
    let n = s.len();
    let et = (0..n)
        .map(|i| {
            let pct = 100.0 * i as f64 / n as f64;
            if (40.0..62.0).contains(&pct) {
                let w = (std::f64::consts::PI * (pct - 40.0) / 22.0).sin().powi(2);
                0.3 * w * s.torque_nm[i].min(0.0)
            } else {
                0.0
            }
        })
        .collect();
    s.et_torque_nm = Some(et);
    s
}

/// The small case: 50 kg, 2 s strides (where the EC-4pole 86:1 drive has feasible designs;
/// at 80 kg and 1 s nothing is feasible), 200 samples, degree 2, one mix.
fn small_opts(objective: Objective) -> CodesignOptions {
    CodesignOptions {
        degrees: vec![2],
        mixes: vec![0.5],
        spring_scales: vec![1.0],
        drives: vec![MotorChoice::Ec4pole30_86],
        coarse: 5,
        refine_levels: 3,
        objective,
        ..Default::default()
    }
}

fn spline_slope(t: &[f64], y: &[f64], p: f64) -> Vec<f64> {
    let sp = PeriodicSpline::new(t, y, p).unwrap();
    t.iter().map(|&x| sp.eval_with_slope(x).1).collect()
}

/// An independent evaluation of one design on one stride: the MACCEPA's inverse solved cold per
/// sample (no warm start, no clip: `None` if a sample is out of reach), the motor per sample by
/// `Drive::sample`. Returns (peak |P_e|, energy, peak |I|, RMS I, peak |ω_m|, peak |V|).
fn recompute(
    s: &CodesignStride,
    spring: Option<&[f64]>,
    et: bool,
    mac: Option<MaccepaAt>,
    drive: &Drive,
) -> Option<[f64; 6]> {
    let n = s.len();
    let tau: Vec<f64> = (0..n)
        .map(|i| {
            let mut t = s.torque_nm[i];
            if et {
                t -= s.et_torque_nm.as_ref().unwrap()[i];
            }
            if let Some(k) = spring {
                t -= ParallelSpring::new(k).unwrap().torque_nm(s.theta_rad[i]);
            }
            t
        })
        .collect();
    let (speed, torque) = match mac {
        Some(at) => {
            let mut alpha = Vec::with_capacity(n);
            for &t in &tau {
                alpha.push(at.inverse(t).ok()?);
            }
            let ad = spline_slope(&s.time_s, &alpha, s.stride_s);
            let w: Vec<f64> = (0..n).map(|i| s.theta_velocity_rad_s[i] + ad[i]).collect();
            (w, tau)
        }
        None => (s.theta_velocity_rad_s.clone(), tau),
    };
    let acc = spline_slope(&s.time_s, &speed, s.stride_s);
    let dt = s.stride_s / n as f64;
    let mut r = [0.0f64; 6];
    let mut i2 = 0.0;
    for i in 0..n {
        let m = drive.sample(speed[i], torque[i], acc[i]);
        r[0] = r[0].max(m.electrical_power_w.abs());
        r[1] += m.electrical_power_w.max(0.0) * dt;
        r[2] = r[2].max(m.current_a.abs());
        i2 += m.current_a * m.current_a * dt;
        r[4] = r[4].max(m.speed_rad_s.abs());
        r[5] = r[5].max(m.voltage_v.abs());
    }
    r[3] = (i2 / s.stride_s).sqrt();
    Some(r)
}

fn within_limits(r: &[f64; 6], d: &Drive) -> bool {
    let m = d.motor();
    r[2] <= m.peak_current_a
        && r[3] <= m.nominal_current_a
        && r[4] <= m.max_speed_rad_s
        && r[5] <= m.supply_voltage_v
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-12)
}

#[test]
fn inner_lp_matches_the_eq8_optimiser_on_one_stride() {
    // One stride: the co-design LP with mix λ is Eq 8 with w1 = λ/E0, w2 = (1−λ)/P0.
    let g = GaitCycle::winter1991().scaled_to(80.0, 1.0).unwrap().resampled(400).unwrap();
    let s = CodesignStride::from_gait(&g, 400, None).unwrap();
    let base = vec![s.torque_nm.clone()];
    let st = Stride::from_gait(&g);
    let none = crate::spring::metrics(&st, &ParallelSpring::new(&[0.0]).unwrap());
    for (deg, mix) in [(1, 0.5), (3, 0.25), (3, 0.75)] {
        let (k, obj, _) = spring_lp(std::slice::from_ref(&s), &base, deg, mix).unwrap();
        let w = [mix / none.positive_energy_j, (1.0 - mix) / none.peak_positive_power_w, 0.0];
        let eq8 = optimize(&st, deg, w).unwrap();
        let mine = crate::spring::metrics(&st, &ParallelSpring::new(&k).unwrap()).objective(w);
        assert!(
            close(mine, eq8.objective, 1e-6),
            "deg {deg} mix {mix}: {mine} vs {}",
            eq8.objective
        );
        assert!(close(obj, eq8.objective, 1e-6));
    }
}

#[test]
fn codesign_optimum_is_no_worse_than_each_device_alone_on_a_finer_exhaustive_grid() {
    let s = with_synthetic_et(winter(50.0, 2.0, 200));
    let strides = std::slice::from_ref(&s);
    let drive = MotorChoice::Ec4pole30_86.drive();
    for objective in [Objective::PeakPower, Objective::Energy] {
        let opts = small_opts(objective);
        let r = codesign(strides, &opts, &mut |_, _| {}).unwrap();
        let best = r.chosen.expect("the small case has feasible designs");
        let best_obj = r.objective_of(best);
        let pick = |x: &[f64; 6]| if objective == Objective::PeakPower { x[0] } else { x[1] };
        // Independent references, feasible only: each device alone, ET off and on.
        let mut refs: Vec<(String, f64)> = Vec::new();
        for et in [false, true] {
            let base: Vec<f64> = s.base_torque(et);
            // The PEA spring by the Eq 8 optimiser with the same weights.
            let g = GaitCycle::winter1991().scaled_to(50.0, 2.0).unwrap().resampled(200).unwrap();
            let st_t =
                Stride::new(g.ankle_angle_rad(), g.ankle_velocity_rad_s(), &base, 2.0 / 200.0)
                    .unwrap();
            let none = crate::spring::metrics(&st_t, &ParallelSpring::new(&[0.0]).unwrap());
            let w = [0.5 / none.positive_energy_j, 0.5 / none.peak_positive_power_w, 0.0];
            let k = optimize(&st_t, 2, w).unwrap().spring.coefficients().to_vec();
            for (label, spring) in [("direct", None), ("pea", Some(&k[..]))] {
                if let Some(x) = recompute(&s, spring, et, None, &drive)
                    && within_limits(&x, &drive)
                {
                    refs.push((format!("{label} et={et}"), pick(&x)));
                }
            }
            // MACCEPA alone and PEA + MACCEPA on a 41 × 41 grid (coarse 5 × 5, final pattern
            // step 1/16 of the coarse spacing; this grid's step is 1/10).
            for (label, spring) in [("maccepa", None), ("pea+maccepa", Some(&k[..]))] {
                let mut b = f64::INFINITY;
                for i in 0..41 {
                    for j in 0..41 {
                        let kk = 50e3 + 5e3 * i as f64;
                        let p = 0.0005 * j as f64;
                        let m = Maccepa::new(MaccepaParams {
                            lever_m: DEFAULT_LEVER_M,
                            linkage_m: DEFAULT_LINKAGE_M,
                            spring_n_per_m: kk,
                        })
                        .unwrap();
                        if let Some(x) = recompute(&s, spring, et, Some(m.at(p).unwrap()), &drive)
                            && within_limits(&x, &drive)
                        {
                            b = b.min(pick(&x));
                        }
                    }
                }
                assert!(b.is_finite(), "{label} et={et}: the small case has feasible designs");
                refs.push((format!("{label} et={et} (41x41 grid)"), b));
            }
        }
        eprintln!(
            "{objective:?}: codesign {best_obj:.4} ({:?}); references {refs:?}",
            r.designs[best].class()
        );
        for (label, v) in &refs {
            // The LP spring of the references is the same optimum (to its tolerance), and the
            // pattern search's final step is 1/16 of the coarse spacing: 0.5 % margin.
            assert!(best_obj <= v * 1.005, "{objective:?}: codesign {best_obj} > {label} {v}");
        }
        // And the result's own baselines: each class's best is at least the chosen.
        for b in &r.baselines {
            if r.designs[b.design].feasible {
                assert!(best_obj <= r.objective_of(b.design));
            }
        }
    }
}

#[test]
fn every_chosen_and_pareto_design_meets_its_constraints_recomputed_independently() {
    let s = with_synthetic_et(winter(50.0, 2.0, 200));
    let opts = small_opts(Objective::Balanced);
    let r = codesign(std::slice::from_ref(&s), &opts, &mut |_, _| {}).unwrap();
    let mut check: Vec<usize> = r.pareto.clone();
    check.extend(r.chosen);
    assert!(check.len() > 1, "the small case has a front");
    let (lo, hi) = s
        .theta_rad
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &t| (a.0.min(t), a.1.max(t)));
    for i in check {
        let d = &r.designs[i];
        assert!(d.feasible && d.violation == 0.0);
        let drive = d.drive.drive();
        let spring = d.spring.map(|k| &r.springs[k].coefficients[..]);
        let mac = d.maccepa.map(|m| {
            Maccepa::new(MaccepaParams {
                lever_m: DEFAULT_LEVER_M,
                linkage_m: DEFAULT_LINKAGE_M,
                spring_n_per_m: m.spring_n_per_m,
            })
            .unwrap()
            .at(m.pretension_m)
            .unwrap()
        });
        let x = recompute(&s, spring, d.et, mac, &drive).expect("every sample within reach");
        assert!(within_limits(&x, &drive), "design {i}: {x:?}");
        assert!(close(x[0], d.peak_power_w, 1e-6), "peak {} vs {}", x[0], d.peak_power_w);
        assert!(close(x[1], d.energy_j, 1e-6), "energy {} vs {}", x[1], d.energy_j);
        if d.spring.is_some() {
            let cam = r.cam_of(i, &opts.cam).unwrap().unwrap();
            // A denser check (4001 points) than the sizing (401), with no margin.
            let ck: CamCheck = cam.check(lo, hi, 4001, CamLimits::default()).unwrap();
            assert!(ck.pressure_ok() && ck.curvature_ok(CurvatureForm::Eq26), "{ck:?}");
        }
    }
}

#[test]
fn pareto_front_is_feasible_non_dominated_and_covers_every_feasible_design() {
    let s = winter(50.0, 2.0, 200);
    let r =
        codesign(std::slice::from_ref(&s), &small_opts(Objective::Energy), &mut |_, _| {}).unwrap();
    let dominates = |a: &DesignEval, b: &DesignEval| {
        a.peak_power_w <= b.peak_power_w
            && a.energy_j <= b.energy_j
            && (a.peak_power_w < b.peak_power_w || a.energy_j < b.energy_j)
    };
    for &i in &r.pareto {
        for &j in &r.pareto {
            assert!(!dominates(&r.designs[i], &r.designs[j]));
        }
    }
    for d in r.designs.iter().filter(|d| d.feasible) {
        let on_front = r.pareto.iter().any(|&i| {
            let f = &r.designs[i];
            dominates(f, d) || (f.peak_power_w == d.peak_power_w && f.energy_j == d.energy_j)
        });
        assert!(on_front);
    }
    for w in r.pareto.windows(2) {
        assert!(r.designs[w[0]].peak_power_w <= r.designs[w[1]].peak_power_w);
        assert!(r.designs[w[0]].energy_j > r.designs[w[1]].energy_j);
    }
}

#[test]
fn at_80_kg_and_1_s_no_drive_is_feasible_and_the_reason_is_named() {
    // Winter at 80 kg, 1 stride/s (the paper's case): every design breaks a limit; the least
    // violating one says which.
    let s = winter(80.0, 1.0, 200);
    let o = CodesignOptions {
        coarse: 3,
        refine_levels: 1,
        mixes: vec![0.5],
        spring_scales: vec![1.0],
        ..Default::default()
    };
    let r = codesign(std::slice::from_ref(&s), &o, &mut |_, _| {}).unwrap();
    assert!(r.chosen.is_none() && r.pareto.is_empty());
    let l = &r.designs[r.least_violation];
    assert!(l.violation > 0.0 && !l.failures().is_empty());
    // Direct drive: the RE 30's speed at 860:1 exceeds its 12 000 rpm (≈ 3800 vs 1257 rad/s).
    let dd = r
        .designs
        .iter()
        .find(|d| d.class() == DeviceClass::Direct && d.drive == MotorChoice::Re30_86)
        .unwrap();
    let sf = &dd.strides[0];
    assert!(sf.peak_speed_rad_s > 3000.0 && sf.peak_speed_limit_rad_s < 1300.0, "{sf:?}");
}

#[test]
fn bad_options_are_refused_naming_the_field() {
    let s = winter(50.0, 2.0, 100);
    let one = std::slice::from_ref(&s);
    let err = |o: CodesignOptions| codesign(one, &o, &mut |_, _| {}).unwrap_err().to_string();
    assert!(
        err(CodesignOptions { degrees: vec![11], ..Default::default() }).contains("degrees = 11")
    );
    assert!(
        err(CodesignOptions { mixes: vec![1.5], ..Default::default() }).contains("mixes = 1.5")
    );
    assert!(err(CodesignOptions { coarse: 1, ..Default::default() }).contains("coarse = 1"));
    assert!(
        err(CodesignOptions { spring_scales: vec![0.0], ..Default::default() })
            .contains("spring_scales = 0")
    );
    assert!(
        err(CodesignOptions { pretension_range_m: (0.0, 0.5), ..Default::default() })
            .contains("pretension_range_m")
    );
    assert!(err(CodesignOptions { et: EtSearch::On, ..Default::default() }).contains("et = 1"));
    assert!(codesign(&[], &CodesignOptions::default(), &mut |_, _| {}).is_err());
    let mut bad = s.clone();
    bad.torque_nm[3] = f64::NAN;
    assert!(
        err_of(codesign(&[bad], &CodesignOptions::default(), &mut |_, _| {}))
            .contains("torque_nm[3] = NaN")
    );
}

fn err_of(r: Result<CodesignResult, CodesignError>) -> String {
    r.unwrap_err().to_string()
}
