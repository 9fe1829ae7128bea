//! `ankle-design robust-spring`: one parallel spring for several strides (ankle-core `robust`).

use ankle_core::robust::{AngleZero, RobustObjective, optimize_robust, trials_from_csv};
use ankle_core::spring::{SolveOptions, Stride};
use anyhow::{Context, bail};
use clap::Args;
use std::path::PathBuf;

/// Options of `robust-spring`.
#[derive(Debug, Args)]
pub struct RobustSpringArgs {
    /// Multi-trial per-kg ankle CSV (the columns of moore2015_ankle_3speeds.csv).
    #[arg(long)]
    data: PathBuf,
    /// Keep only these walking speeds, m/s (default: all).
    #[arg(long, value_delimiter = ',')]
    speeds: Vec<f64>,
    /// Keep only these subject ids (default: all).
    #[arg(long, value_delimiter = ',')]
    subjects: Vec<u32>,
    /// Polynomial degree n of the spring.
    #[arg(long, default_value_t = 3)]
    degree: usize,
    /// Weights w1,w2,w3 of energy, peak power and peak torque (Eq 8).
    #[arg(long, default_value = "1,1,1", value_delimiter = ',')]
    weights: Vec<f64>,
    /// `worst_case` or `weighted_sum`.
    #[arg(long, default_value = "worst_case")]
    objective: String,
    /// Angle zero: `subject` (each subject's mean heel-strike angle, the default), `stride`
    /// (each stride's own heel-strike angle) or `none` (as given).
    #[arg(long, default_value = "subject")]
    align: String,
}

/// Runs `robust-spring`: prints the shared spring and one row per stride (per kg).
pub fn run(a: RobustSpringArgs) -> anyhow::Result<()> {
    let Ok(w) = <[f64; 3]>::try_from(a.weights.as_slice()) else {
        bail!("--weights needs three values w1,w2,w3, got {}", a.weights.len());
    };
    let kind = RobustObjective::from_name(&a.objective).with_context(|| {
        format!("--objective {:?}: must be worst_case or weighted_sum", a.objective)
    })?;
    let text = std::fs::read_to_string(&a.data)
        .with_context(|| format!("reading --data {}", a.data.display()))?;
    let trials: Vec<_> = trials_from_csv(&text)?
        .into_iter()
        .filter(|t| a.speeds.is_empty() || a.speeds.iter().any(|v| (v - t.speed_m_s).abs() < 1e-9))
        .filter(|t| a.subjects.is_empty() || a.subjects.contains(&t.subject_id))
        .collect();
    if trials.is_empty() {
        bail!(
            "no trial of {} matches --speeds {:?} --subjects {:?}",
            a.data.display(),
            a.speeds,
            a.subjects
        );
    }
    let strides = trials.iter().map(|t| t.stride()).collect::<Result<Vec<Stride<'_>>, _>>()?;
    let zero = match a.align.as_str() {
        "subject" => {
            AngleZero::HeelStrikeByGroup(trials.iter().map(|t| t.subject_id as usize).collect())
        }
        "stride" => AngleZero::HeelStrike,
        "none" => AngleZero::AsGiven,
        other => bail!("--align {other:?}: must be subject, stride or none"),
    };
    let r = optimize_robust(&strides, None, kind, &zero, a.degree, w, SolveOptions::default())?;
    println!(
        "{} over {} strides, degree {}, w = {w:?}: objective {:.6} (per kg), k/M = {:?} N·m/(kg·radⁱ)",
        kind.as_str(),
        strides.len(),
        a.degree,
        r.objective,
        r.spring.coefficients()
    );
    println!(
        "trial,subject,speed_m_s,angle_offset_deg,objective,own_optimum,price_pct,E+_J_per_kg,P+_W_per_kg,T_Nm_per_kg"
    );
    for (t, s) in trials.iter().zip(&r.strides) {
        println!(
            "{},{},{},{:.3},{:.6},{:.6},{:.3},{:.6},{:.6},{:.6}",
            t.trial,
            t.subject_id,
            t.speed_m_s,
            s.angle_offset_rad.to_degrees(),
            s.objective,
            s.own_optimum,
            100.0 * s.price_of_robustness,
            s.metrics.positive_energy_j,
            s.metrics.peak_positive_power_w,
            s.metrics.peak_torque_nm
        );
    }
    Ok(())
}
