use super::*;

fn winter(mass: f64, stride: f64, n: usize) -> CodesignStride {
    let g = GaitCycle::winter1991().scaled_to(mass, stride).unwrap();
    CodesignStride::from_gait(&g, n, None).unwrap()
}

#[test]
fn explore_winter() {
    let s = [winter(80.0, 1.0, 500)];
    let o = CodesignOptions { coarse: 5, refine_levels: 2, degrees: vec![3], mixes: vec![0.25, 0.75], ..Default::default() };
    let t = std::time::Instant::now();
    let r = codesign(&s, &o, &mut |_, _| {}).unwrap();
    eprintln!("{} designs, {} evals, {:?}", r.designs.len(), r.evaluations, t.elapsed());
    for sp in &r.springs {
        eprintln!("spring {:?} cam {:?}", sp.coefficients, sp.cam_c_m2);
    }
    for b in &r.baselines {
        let d = &r.designs[b.design];
        eprintln!("{:?} et={} {:?} {:?} peak {:.1} W energy {:.2} J feas {} viol {:.3} fails {:?} {:?}", b.class, b.et, d.drive, d.maccepa, d.peak_power_w, d.energy_j, d.feasible, d.violation, d.failures(), d.strides[0]);
    }
    eprintln!("chosen {:?} pareto {}", r.chosen, r.pareto.len());
}
