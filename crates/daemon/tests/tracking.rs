//! Torque tracking and power of the controller on the simulated prosthesis, in process, with the
//! sensor-triggered cycle's one-period pipeline as the driver has it (`walk::record_in_process`:
//! sample `k`, the controller's step on it, its command applied over the period `k → k+1`):
//! 20 strides walked after the warm-up, the configuration's fixed seed, the embedded default
//! gait, scored by `walk::score` exactly as `ankled walk` scores the processes.
//!
//! The bounds are what the controller achieves, with margins; where a goal of the tracking
//! work is not reached, the test says so and pins the real figure. Percentages are of the peak
//! reference torque (135.4 N·m). Figures when written (`cargo test -p ankled --test tracking
//! print_figures -- --ignored --nocapture`):
//!
//! | motor | actuator RMS / peak | ankle RMS / peak | work, peak power, electrical vs ideal |
//! |---|---|---|---|
//! | ec4pole30_14 | 1.9 % / 8.6 % | 3.0 % / 18.3 % | 1.04×, 1.36×, 0.87× |
//! | re30_86 | 8.1 % / 18.5 % | 8.7 % / 30.3 % | 0.92×, 0.56×, 0.03× (ideal beyond the drive) |
//!
//! With the sound-heel-strike correction in one step (before it was blended in with `1/k_p`)
//! the EC-4pole's were 1.9 % / 8.2 %, 3.0 % / 18.4 %, 1.03×, 1.36×, 0.87×. The peak power is
//! that of 3 of the 20 strides (6, 13, 18: 248, 221, 241 W at φ ≈ 0.47–0.48; the others'
//! stride peaks are 162–208 W against the ideal's 182 W), and it is 248 W whatever the blend's
//! time constant (0, 25, 50 and 100 ms measured): the phase correction is not its cause.

use ankled::cli::{Override, load_config};
use ankled::walk::{PHASE_BINS, WalkSummary, record_in_process, score};

fn walk(motor: &str, strides: u64) -> WalkSummary {
    let cfg = load_config(None, &[Override::Motor(motor.into())]).unwrap();
    let rec = record_in_process(&cfg, strides).unwrap();
    score(&rec, &cfg)
}

/// Goals (EC-4pole 30 14:1, 20 strides): actuator tracking RMS ≤ 5 % and peak ≤ 15 %: reached
/// (1.9 %, 8.6 %). Ankle torque vs the reference at the true phase RMS ≤ 6 % and peak ≤ 20 %:
/// reached (3.0 %, 18.3 %; the peak is at the ET release, half the cable's torque either side
/// of it, `controller::EtRelease`). Work at the moment arm ≤ 1.3× the ideal: reached (1.03×);
/// peak mechanical power ≤ 1.3×: **not reached**, 1.36× (3 of 20 strides at φ ≈ 0.48, module
/// docs; not the phase correction at the sound heel strike); electrical energy ≤ 1.3× the motor model's prediction: reached (0.87×).
#[test]
fn the_ec4pole30_14_tracks_the_actuator_torque_within_the_goals() {
    let s = walk("ec4pole30_14", 20);
    assert!(s.strides_scored >= 20, "{s}");
    assert_eq!(s.safe_episodes, 0, "{s}");
    assert!(s.actuator.rms_pct <= 3.0, "actuator RMS {:.2} %", s.actuator.rms_pct);
    assert!(s.actuator.peak_pct <= 12.0, "actuator peak {:.2} %", s.actuator.peak_pct);
    assert!(s.ankle.rms_pct <= 4.5, "ankle RMS {:.2} %", s.ankle.rms_pct);
    assert!(s.ankle.peak_pct <= 20.0, "ankle peak {:.2} %", s.ankle.peak_pct);
    let p = &s.power;
    assert!(p.valid, "{s}");
    assert!(p.work_ratio() <= 1.2, "work {:.3}×", p.work_ratio());
    assert!(p.peak_power_ratio() <= 1.5, "peak power {:.3}× (goal 1.3×)", p.peak_power_ratio());
    assert!(p.electrical_ratio() <= 1.0, "electrical {:.3}×", p.electrical_ratio());
    // The drive never clipped: no current or voltage saturation, no velocity-command clip.
    assert_eq!(s.saturation.current + s.saturation.voltage, 0, "{s}");
    assert_eq!(s.saturation.command_velocity, 0, "{s}");
}

/// The as-built RE 30 86:1 (Flynn reports it undersized): the supply voltage clips the motor
/// (its speed limit at the current drawn) in every scored stride, the velocity command sits at
/// its limit for ≈ 2/3 of the cycles, and the tracking goals are not reached (actuator 8.1 % /
/// 18.5 %, ankle 8.7 % / 30.3 %). The ideal stride asks the motor model for 7.5× its speed
/// limit and ≈ 13× its RMS current: the drive cannot deliver the stride within its limits.
#[test]
fn the_re30_86_is_speed_limited_in_every_stride_as_flynn_reports() {
    let s = walk("re30_86", 20);
    assert!(s.strides_scored >= 20, "{s}");
    let sat = &s.saturation;
    assert_eq!(sat.strides_clipped as u64, s.strides_scored, "{s}");
    assert!(sat.voltage > 2000, "{s}");
    assert!(sat.command_velocity > sat.cycles / 2, "{s}");
    assert!(s.actuator.rms_pct > 5.0 && s.actuator.rms_pct <= 10.0, "{s}");
    assert!(s.actuator.peak_pct <= 25.0, "{s}");
    assert!(s.ankle.rms_pct <= 11.0, "{s}");
    let p = &s.power;
    assert!(!p.ideal_peak_speed.ok() && p.ideal_peak_speed.demand > 5.0 * p.ideal_peak_speed.limit);
    assert!(!p.ideal_rms_current.ok(), "{s}");
}

/// The phase profile partitions the scored cycles: the bins' counts sum to the cycles scored,
/// their mean squares weighted by counts give the overall RMS, and the largest bin peak is the
/// overall peak (identities of the same errors, binned).
#[test]
fn the_phase_profile_partitions_the_overall_tracking_error() {
    let s = walk("ec4pole30_14", 3);
    let n: usize = s.profile.iter().map(|b| b.cycles).sum();
    assert_eq!(n, s.saturation.cycles);
    assert_eq!(s.profile.len(), PHASE_BINS);
    for (overall, get) in [
        (s.actuator, (|b: &ankled::walk::PhaseBin| b.actuator) as fn(&_) -> _),
        (s.ankle, |b: &ankled::walk::PhaseBin| b.ankle),
    ] {
        let ms: f64 =
            s.profile.iter().map(|b| get(b).rms_nm.powi(2) * b.cycles as f64).sum::<f64>()
                / n as f64;
        assert!((ms.sqrt() - overall.rms_nm).abs() < 1e-9 * overall.rms_nm.max(1.0));
        let peak = s.profile.iter().map(|b| get(b).peak_nm).fold(0.0, f64::max);
        assert_eq!(peak, overall.peak_nm);
    }
}

#[test]
#[ignore]
fn print_figures() {
    let extra = std::env::var("EXTRA").unwrap_or_default().replace("\\n", "\n");
    for m in ["ec4pole30_14", "re30_86"] {
        let c: ankled::config::MotorChoice = m.parse().unwrap();
        let text =
            format!("[motor]\nchoice = \"{m}\"\n{}{extra}\n", ankled::sim::motor_limits_toml(c));
        let cfg = ankled::config::Config::from_toml_str(&text).unwrap();
        let rec = record_in_process(&cfg, 20).unwrap();
        let s = score(&rec, &cfg);
        println!("{s}\n");
    }
}

/// `ankled walk --plot`: a 1000 × 700 palette PNG (signature, IHDR) with every series drawn:
/// the four torque curves and the four error curves use five colours of `plot::PALETTE`.
#[test]
fn the_walk_plot_is_a_png_with_every_series_drawn() {
    use ankled::plot::PALETTE;
    let cfg = load_config(None, &[Override::Motor("ec4pole30_14".into())]).unwrap();
    let rec = record_in_process(&cfg, 2).unwrap();
    let png = ankled::walk::plot_png(&rec, &cfg);
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&png[12..16], b"IHDR");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 1000);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 700);
    // The stored (uncompressed) image data holds each pixel's palette index: count them.
    let mut seen = [0usize; PALETTE.len()];
    let idat = png.windows(4).position(|w| w == b"IDAT").unwrap() + 4;
    for &b in &png[idat..png.len() - 16] {
        if (b as usize) < PALETTE.len() {
            seen[b as usize] += 1;
        }
    }
    for (c, n) in seen.iter().enumerate().skip(3) {
        assert!(*n > 500, "colour {c} drawn in {n} pixels");
    }
}
