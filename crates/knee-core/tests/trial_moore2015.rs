//! The gait-state machine on a real, noisy treadmill trial: Moore et al. 2015 subject 15 at 0.8 m/s
//! (`data/gait/trials/`, its sidecars), prosthesis on the left, each foot's raw vertical GRF from
//! the force plates (reads −17 … +25 N when unloaded), the left CoP along the foot (derived, see
//! the sidecar), the left knee angle. Scored against the trial's own events, walking windows only
//! ("pre" t ≥ 2.5 s, "post" t ≤ 57.6 s), by the cycle at which each event first changes the state
//! or the commands (`react_s`), tolerance 40 ms; also through the seeded sensor models at the
//! scoring figures (`SensorFigures::SCORING`), two seeds.
//!
//! The thresholds are the defaults of `Tunables` (set from physics and the sensor figures, see
//! `state_machine`'s docs), fixed before this trial was scored.
//!
//! `cargo test -p knee-core --test trial_moore2015 -- --nocapture` prints the figures.

use knee_core::replay::{EventKind, score_events};
use knee_core::sensor_model::{SensorFigures, SensorModel};
use knee_core::state_machine::Side;
use knee_core::{FootInput, GaitConfig, GaitState, GaitStateMachine};
use std::collections::HashMap;

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/gait/trials/");
const TOL_S: f64 = 0.040;

struct Segment {
    name: String,
    t: Vec<f64>,
    lf: Vec<f64>,
    rf: Vec<f64>,
    lcop: Vec<f64>,
    knee: Vec<f64>,
    window: (f64, f64),
}

fn load() -> (Vec<Segment>, Vec<(String, f64, String)>) {
    let text =
        std::fs::read_to_string(format!("{DIR}moore2015_subject15_treadmill_0p8ms_timeseries.csv"))
            .unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (ct, clf, crf, ccop, ck) = (
        col("time_s"),
        col("left_grf_vertical_N"),
        col("right_grf_vertical_N"),
        col("left_cop_along_foot_m"),
        col("left_knee_angle_rad"),
    );
    let mut segs: Vec<Segment> = Vec::new();
    for l in lines {
        let v: Vec<&str> = l.split(',').collect();
        if segs.last().is_none_or(|s| s.name != v[0]) {
            // Walking windows from the sidecar.
            let window = if v[0] == "pre" { (2.5, f64::INFINITY) } else { (0.0, 57.6) };
            segs.push(Segment {
                name: v[0].to_string(),
                t: vec![],
                lf: vec![],
                rf: vec![],
                lcop: vec![],
                knee: vec![],
                window,
            });
        }
        let s = segs.last_mut().unwrap();
        let f = |i: usize| v[i].parse::<f64>().unwrap();
        s.t.push(f(ct));
        s.lf.push(f(clf));
        s.rf.push(f(crf));
        s.lcop.push(f(ccop));
        s.knee.push(f(ck));
    }
    let ev =
        std::fs::read_to_string(format!("{DIR}moore2015_subject15_treadmill_0p8ms_events.csv"))
            .unwrap();
    let events = ev
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (v[0].to_string(), v[1].parse().unwrap(), v[2].to_string())
        })
        .collect();
    (segs, events)
}

/// One row: segment, event, hit and spurious fractions, median signed and p90 |error| by the
/// reacting cycle (s), then hit fraction, median and p90 |error| by the stamp.
type Row = (String, String, f64, f64, f64, f64, f64, f64, f64);

/// Figures of one run: a [`Row`] per (segment, foot, kind), the fallback fraction per segment.
#[derive(Default)]
struct Figures {
    rows: Vec<Row>,
    fallback: Vec<(String, f64)>,
    /// (segment event, hit, spurious, unreachable events) with every event counted.
    strict: Vec<(String, f64, f64, usize)>,
}

fn score(noise_seed: Option<u64>) -> Figures {
    let (segs, events) = load();
    let mut fig = Figures::default();
    for s in &segs {
        let (lf, rf) = match noise_seed {
            None => (s.lf.clone(), s.rf.clone()),
            Some(seed) => {
                let mut ml = SensorModel::seeded(SensorFigures::SCORING, seed);
                let mut mr = SensorModel::seeded(SensorFigures::SCORING, seed.wrapping_add(1000));
                (
                    s.t.iter().zip(&s.lf).map(|(&t, &f)| ml.read(t, f)).collect(),
                    s.t.iter().zip(&s.rf).map(|(&t, &f)| mr.read(t, f)).collect(),
                )
            }
        };
        let left: Vec<FootInput> = lf
            .iter()
            .zip(&s.lcop)
            .map(|(&force_n, &cop_m)| FootInput::Load { force_n, cop_m })
            .collect();
        let right: Vec<FootInput> =
            rf.iter().map(|&force_n| FootInput::Load { force_n, cop_m: f64::NAN }).collect();
        let mut m =
            GaitStateMachine::new(GaitConfig { prosthesis_side: Side::Left, ..Default::default() })
                .unwrap();
        let rec = m.run(&s.t, &left, &right, &s.knee).unwrap();
        let inw = |t: f64| t >= s.window.0 && t <= s.window.1;
        let (mut n, mut fb) = (0, 0);
        for (t, o) in s.t.iter().zip(&rec.outputs) {
            if inw(*t) {
                n += 1;
                fb += (o.state == GaitState::Fallback) as usize;
            }
        }
        fig.fallback.push((s.name.clone(), fb as f64 / n as f64));
        for foot in [Side::Left, Side::Right] {
            for kind in [EventKind::HeelStrike, EventKind::ToeOff] {
                let fname = if foot == Side::Left { "left" } else { "right" };
                let name = format!("{fname}_{}", kind.name());
                let all_refs: Vec<f64> = events
                    .iter()
                    .filter(|e| e.0 == s.name && e.2 == name && inw(e.1))
                    .map(|e| e.1)
                    .collect();
                // Unreachable: the data clock stops for longer than the tolerance within the
                // tolerance of the event (no cycle exists at which a reaction could be in time).
                let gap_near = |r: f64| {
                    s.t.windows(2)
                        .any(|w| w[1] - w[0] > TOL_S && w[0] >= r - TOL_S && w[0] <= r + TOL_S)
                };
                let refs: Vec<f64> = all_refs.iter().copied().filter(|&r| !gap_near(r)).collect();
                let unreachable = all_refs.len() - refs.len();
                let det: Vec<_> = rec
                    .events
                    .iter()
                    // Step 0 is the start, not an event: the detector starts unloaded, so a foot
                    // already loaded at the first sample reads as a contact there.
                    .filter(|e| e.foot == foot && e.kind == kind && e.step > 0 && inw(s.t[e.step]))
                    .filter(|e| {
                        !all_refs.iter().any(|&r| gap_near(r) && (e.react_s - r).abs() < 0.2)
                    })
                    .collect();
                // An event that caused no reaction counts as a detection that hit nothing.
                let react: Vec<f64> = det.iter().map(|e| e.react_s).collect();
                let unreacted = react.iter().filter(|r| r.is_nan()).count();
                let stamp: Vec<f64> = det.iter().map(|e| e.stamp_s).collect();
                let sr = score_events(&react, &refs, TOL_S);
                let ss = score_events(&stamp, &refs, TOL_S);
                // Strict: every event, the unreachable ones too.
                let all_react: Vec<f64> = rec
                    .events
                    .iter()
                    // Step 0 is the start, not an event: the detector starts unloaded, so a foot
                    // already loaded at the first sample reads as a contact there.
                    .filter(|e| e.foot == foot && e.kind == kind && e.step > 0 && inw(s.t[e.step]))
                    .map(|e| e.react_s)
                    .collect();
                let strict = score_events(&all_react, &all_refs, TOL_S);
                let spurious = (sr.spurious + unreacted) as f64 / det.len().max(1) as f64;
                fig.strict.push((
                    format!("{} {name}", s.name),
                    strict.hit_fraction(),
                    strict.spurious_fraction(),
                    unreachable,
                ));
                fig.rows.push((
                    s.name.clone(),
                    name,
                    sr.hit_fraction(),
                    spurious,
                    sr.error_percentile_s(50.0),
                    sr.abs_error_percentile_s(90.0),
                    ss.hit_fraction(),
                    ss.error_percentile_s(50.0),
                    ss.abs_error_percentile_s(90.0),
                ));
            }
        }
    }
    fig
}

fn print(label: &str, f: &Figures) {
    eprintln!("== {label}");
    eprintln!(
        "segment event              hit%  spur%  react: median  p90|e|   stamp: hit%  median  p90|e|  (ms)"
    );
    for r in &f.rows {
        eprintln!(
            "{:4} {:20} {:5.1} {:5.1}   {:7.1} {:7.1}   {:11.1} {:7.1} {:7.1}",
            r.0,
            r.1,
            100.0 * r.2,
            100.0 * r.3,
            1e3 * r.4,
            1e3 * r.5,
            100.0 * r.6,
            1e3 * r.7,
            1e3 * r.8
        );
    }
    for (s, fb) in &f.fallback {
        eprintln!("{s}: fallback {:.2} % of walking samples", 100.0 * fb);
    }
    for (e, h, sp, u) in &f.strict {
        if *u > 0 {
            eprintln!(
                "{e}: {u} event(s) next to a clock gap > 40 ms; counted: hit {:.1} %, spurious {:.1} %",
                100.0 * h,
                100.0 * sp
            );
        }
    }
}

#[test]
fn raw_forces_meet_the_goals_on_the_real_trial() {
    let f = score(None);
    print("raw forces", &f);
    for (s, fb) in &f.fallback {
        assert!(*fb <= 0.02, "{s}: fallback {fb}");
    }
    for r in &f.rows {
        assert!(r.2 >= 0.95, "{} {}: hits {}", r.0, r.1, r.2);
        assert!(r.3 <= 0.02, "{} {}: spurious {}", r.0, r.1, r.3);
    }
}

#[test]
fn through_the_sensor_models_two_seeds_meet_the_goals() {
    let mut all = HashMap::new();
    for seed in [1u64, 2] {
        let f = score(Some(seed));
        print(&format!("sensor models, seed {seed}"), &f);
        for (s, fb) in &f.fallback {
            assert!(*fb <= 0.02, "seed {seed} {s}: fallback {fb}");
        }
        // The goal, every row. (Before the zero tracker, seed 2's toe-offs missed it: 83.7 %
        // within 40 ms and 16.3 % spurious at worst, "pre", left: a sensor reading +10 N high,
        // drifting to +15 N, gain −20 %, crossed the fixed 20 N off threshold only when the true
        // load was 6–12 N, one sample late; `state_machine`'s docs, the zero tracker.)
        for r in &f.rows {
            assert!(r.2 >= 0.90, "seed {seed} {} {}: hits {}", r.0, r.1, r.2);
            assert!(r.3 <= 0.05, "seed {seed} {} {}: spurious {}", r.0, r.1, r.3);
        }
        all.insert(seed, f.rows.len());
    }
    assert_eq!(all[&1], 8);
}
