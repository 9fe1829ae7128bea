//! `ankled`: the prosthesis controller daemon.
//!
//! Until the 1 kHz loop lands, the default command prints a design summary of the default
//! reference gait for an 80 kg user at one stride per second.

use ankle_core::GaitCycle;
use std::process::ExitCode;

fn summary() -> Result<(), ankle_core::GaitError> {
    let g = GaitCycle::winter1991().scaled_to(80.0, 1.0)?.resampled(1000)?;
    let torque = g.ankle_torque_nm();
    let (i_min, t_min) = torque
        .iter()
        .enumerate()
        .fold((0, f64::INFINITY), |(bi, bv), (i, &v)| if v < bv { (i, v) } else { (bi, bv) });
    let power = g.ankle_power_w();
    let p_max = power.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let th = g.ankle_angle_rad();
    let rom = th.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - th.iter().copied().fold(f64::INFINITY, f64::min);
    let w = g.ankle_work_j();
    let k = g.knee_work_j();
    println!(
        "reference gait: {} (source stride {:.4} s)",
        g.name(),
        GaitCycle::winter1991().stride_s()
    );
    println!("user: {:.0} kg, stride {:.3} s, {} samples", 80.0, g.stride_s(), g.len());
    println!(
        "peak ankle plantarflexor torque: {:.1} N·m at {:.1} % of the stride",
        t_min,
        g.gait_pct()[i_min]
    );
    println!("peak ankle power: {:.1} W", p_max);
    println!("ankle range of motion: {:.1} deg", rom.to_degrees());
    println!(
        "ankle work per stride: +{:.2} J, {:.2} J, net {:.2} J",
        w.positive, w.negative, w.net
    );
    println!("knee work per stride: +{:.2} J, {:.2} J, net {:.2} J", k.positive, k.negative, k.net);
    Ok(())
}

fn main() -> ExitCode {
    match summary() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ankled: {e}");
            ExitCode::FAILURE
        }
    }
}
