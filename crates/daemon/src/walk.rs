//! `ankled walk`: the main job. Starts `ankle-sim` and `ankled run` as two processes over real
//! iceoryx2 shared memory, listens as a third process to `status`, `command` and `truth`, walks a
//! set number of strides, stops the daemon with SIGTERM (fade-out) and scores the run against the
//! simulator's ground truth.
//!
//! Scoring window: from the first true heel strike after the daemon's first detected heel strike
//! (the state machine starts in its fallback and needs one sound-leg single support to lock on)
//! to the end of walking.
//! * **Gait events**: each true prosthesis heel strike is matched to the nearest detected one
//!   within ±[`HEEL_STRIKE_MATCH_WINDOW_NS`] (150 ms); found / missed / spurious and the timing
//!   error.
//! * **Gait states**: the fraction of cycles whose state equals the true state of the same sensor
//!   frame.
//! * **Torque tracking**: true actuator torque `T(α, P)` of the sensor frame a status answers
//!   minus the torque the daemon demanded from the actuator in that cycle; RMS and peak, N·m and %
//!   of the peak |reference torque|. Also the total ankle torque (actuator + ET cable) against the
//!   reference at the true phase, which adds the phase-estimation error.
//! * **Motor**: electrical energy drawn (positive electrical power, no regeneration) per stride,
//!   and peak mechanical power.
//! * **Timing**: the loop's wake-up lateness percentiles and overruns (from every status frame);
//!   sensor-to-command latency (simulator receipt of a command minus the sample time of the
//!   sensor frame it answers), and the sensor frame's age when the controller acted on it
//!   (status `sensor_age_ns` over RUNNING cycles: with `loop.sensor_phase_lock` it sits near
//!   `loop.sensor_phase_offset_us`; free-running it spreads over a period).
//! * **Trigger** (the figures of the sensor-triggered cycle): sample → command published (daemon
//!   side: each status frame's `sensor_age_ns` plus the next frame's `compute_ns`, wake → command
//!   published, over cycles with a fresh frame), sample → command applied (driver side: the
//!   simulator's `command_latency_ns`, the same as the sensor-to-command latency above), the
//!   commands applied in the same period as their sample and those late past
//!   `sim.apply_offset_us` (`TruthFrame::commands_applied_in_period`, `commands_late`), and the
//!   daemon's missed samples (from its exit line).

use crate::config::Config;
use crate::histogram::{Summary, exact_summary};
use crate::transport;
use ankle_msgs::{CommandFrame, StatusFrame, TruthFrame, gait_state, lock, mode, services};
use std::collections::HashMap;
use std::fmt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A detected heel strike is matched to a true one within ± this, ns (150 ms): about 15 % of a
/// 1 s stride, far above the detector's delay (contact debounce `gait.contact_debounce_ms` plus
/// a control cycle) and far below the ≈ 0.6 s between a heel strike and the next contact edge
/// (toe-off), so a match is never a neighbouring event. The same window keeps the scoring
/// window's start and end from counting spurious detections at its edges.
pub const HEEL_STRIKE_MATCH_WINDOW_NS: u64 = 150_000_000;

/// The smallest peak reference torque the tracking percentages divide by, N·m (a run with no
/// reference torque reports its errors against this instead of dividing by zero).
pub const MIN_PEAK_REFERENCE_NM: f64 = 1e-9;

/// How to run the main job.
#[derive(Debug, Clone)]
pub struct WalkOptions {
    /// `ankled` binary.
    pub ankled: PathBuf,
    /// `ankle-sim` binary.
    pub sim: PathBuf,
    /// Config file for both processes; the embedded default when `None`.
    pub config_path: Option<PathBuf>,
    /// The configuration (already loaded from `config_path`), with the instance name to use.
    pub config: Config,
    /// Strides to walk after the warm-up stride.
    pub strides: u64,
    /// Extra arguments for `ankle-sim` (e.g. `--inject nan@3`).
    pub sim_args: Vec<String>,
    /// Give up after this long.
    pub timeout: Duration,
}

impl WalkOptions {
    /// Binaries next to the running executable (as installed, or in `target/<profile>/`).
    pub fn sibling_binaries() -> std::io::Result<(PathBuf, PathBuf)> {
        let exe = std::env::current_exe()?;
        let dir = exe.parent().map(PathBuf::from).unwrap_or_default();
        Ok((dir.join("ankled"), dir.join("ankle-sim")))
    }
}

/// Everything received during a run.
#[derive(Debug, Default, Clone)]
pub struct Recording {
    pub truth: Vec<TruthFrame>,
    pub status: Vec<StatusFrame>,
    pub commands: Vec<CommandFrame>,
    pub daemon_exit: Option<i32>,
    pub sim_exit: Option<i32>,
    pub daemon_stderr: String,
}

/// A percentile summary of a run quantity.
#[derive(Debug, Clone, Copy, Default)]
pub struct Tracking {
    pub rms_nm: f64,
    pub peak_nm: f64,
    pub rms_pct: f64,
    pub peak_pct: f64,
}

/// The scored run.
#[derive(Debug, Clone, Default)]
pub struct WalkSummary {
    pub motor: String,
    pub strides_walked: u64,
    pub strides_scored: u64,
    pub heel_strikes_true: usize,
    pub heel_strikes_found: usize,
    pub heel_strikes_spurious: usize,
    pub heel_strike_error_ms_mean: f64,
    pub heel_strike_error_ms_max: f64,
    pub state_agreement: f64,
    pub stride_estimate_s: f64,
    pub stride_true_mean_s: f64,
    pub peak_reference_nm: f64,
    pub actuator: Tracking,
    pub ankle: Tracking,
    pub wa_lock_delay_ms_mean: f64,
    pub et_lock_pct_mean: f64,
    pub et_unlock_pct_mean: f64,
    pub motor_energy_j_per_stride: f64,
    pub motor_peak_mech_power_w: f64,
    pub motor_peak_elec_power_w: f64,
    pub lateness: Summary,
    pub overruns: u64,
    pub latency: Summary,
    /// Age of the sensor frame each control cycle acted on (wake time − sample time).
    pub sensor_age: Summary,
    /// Sample → command published, daemon side (module docs).
    pub sample_to_published: Summary,
    /// Samples whose command the driver applied in the same period, and those late.
    pub applied_in_period: u64,
    pub commands_late: u64,
    /// The daemon's missed-sample cycles (its exit line; 0 if absent).
    pub missed_samples: u64,
    pub cycles: usize,
    pub lost_status: u64,
    pub final_mode: u32,
    pub latched: u32,
    /// Entries into the safe state while walking (before the simulator's last truth frame).
    pub safe_episodes: usize,
    /// Fault bits latched during those episodes.
    pub episode_faults: u32,
    pub degraded: u32,
    pub daemon_exit: Option<i32>,
}

/// Starts `bin` with stdin and stdout closed and stderr piped (the walk and the process tests).
pub fn spawn<S: AsRef<std::ffi::OsStr>>(
    bin: impl AsRef<std::ffi::OsStr>,
    args: &[S],
) -> std::io::Result<Child> {
    Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
}

/// Sends `sig` to a child.
pub fn signal(child: &Child, sig: i32) {
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as libc::pid_t, sig) };
}

/// Runs both processes and records what they publish (module docs).
pub fn run_and_record(opts: &WalkOptions) -> anyhow::Result<Recording> {
    let inst = opts.config.instance.name.clone();
    transport::configure(&opts.config.instance.ipc_root_path())?;
    let node = transport::node(&format!("walk_{inst}"))?;
    let truth_sub = transport::subscriber::<TruthFrame>(&node, &inst, services::TRUTH)?;
    let status_sub = transport::subscriber::<StatusFrame>(&node, &inst, services::STATUS)?;
    let cmd_sub = transport::subscriber::<CommandFrame>(&node, &inst, services::COMMAND)?;

    let mut common = vec!["--instance".to_string(), inst.clone()];
    if let Some(p) = &opts.config_path {
        common.push("--config".into());
        common.push(p.display().to_string());
    }
    let mut daemon_args = vec!["run".to_string()];
    daemon_args.extend(common.iter().cloned());
    let mut daemon = spawn(&opts.ankled, &daemon_args)?;
    let mut sim_args = common.clone();
    sim_args.push("--strides".into());
    sim_args.push((opts.strides + 1).to_string());
    sim_args.extend(opts.sim_args.iter().cloned());
    let mut sim = match spawn(&opts.sim, &sim_args) {
        Ok(c) => c,
        Err(e) => {
            signal(&daemon, libc::SIGKILL);
            let _ = daemon.wait();
            return Err(e.into());
        }
    };

    let mut rec = Recording::default();
    let start = Instant::now();
    let mut sim_done = false;
    let mut daemon_done = false;
    let mut term_sent = false;
    while !(sim_done && daemon_done) {
        std::thread::sleep(Duration::from_millis(2));
        transport::drain(&truth_sub, |f| rec.truth.push(*f));
        transport::drain(&status_sub, |f| rec.status.push(*f));
        transport::drain(&cmd_sub, |f| rec.commands.push(*f));
        if !sim_done && let Some(s) = sim.try_wait()? {
            rec.sim_exit = s.code();
            sim_done = true;
        }
        if !daemon_done && let Some(s) = daemon.try_wait()? {
            rec.daemon_exit = s.code();
            daemon_done = true;
        }
        if sim_done && !term_sent && !daemon_done {
            signal(&daemon, libc::SIGTERM);
            term_sent = true;
        }
        if start.elapsed() > opts.timeout {
            signal(&sim, libc::SIGKILL);
            signal(&daemon, libc::SIGKILL);
            let _ = sim.wait();
            let _ = daemon.wait();
            anyhow::bail!(
                "walk timed out after {:?} ({} truth frames)",
                opts.timeout,
                rec.truth.len()
            );
        }
    }
    transport::drain(&status_sub, |f| rec.status.push(*f));
    transport::drain(&cmd_sub, |f| rec.commands.push(*f));
    if let Some(mut e) = daemon.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut rec.daemon_stderr);
    }
    Ok(rec)
}

fn tracking(errors: &[f64], peak_ref: f64) -> Tracking {
    if errors.is_empty() {
        return Tracking::default();
    }
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    let peak = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    Tracking {
        rms_nm: rms,
        peak_nm: peak,
        rms_pct: 100.0 * rms / peak_ref,
        peak_pct: 100.0 * peak / peak_ref,
    }
}

/// Scores a recording (module docs).
pub fn score(rec: &Recording, cfg: &Config) -> WalkSummary {
    let mut s = WalkSummary {
        motor: cfg.motor.choice.name().to_string(),
        daemon_exit: rec.daemon_exit,
        cycles: rec.status.len(),
        ..WalkSummary::default()
    };
    let truth = &rec.truth;
    if truth.is_empty() || rec.status.is_empty() {
        return s;
    }
    let by_seq: HashMap<u64, usize> = truth.iter().enumerate().map(|(i, t)| (t.seq, i)).collect();
    s.strides_walked = truth.last().map_or(0, |t| t.strides);

    // True and detected heel strikes.
    let true_hs: Vec<(u64, u64)> = truth
        .windows(2)
        .filter(|w| w[1].strides > w[0].strides)
        .map(|w| (w[1].t_ns, w[1].strides))
        .collect();
    let det_hs: Vec<u64> = rec
        .status
        .windows(2)
        .filter(|w| w[1].heel_strikes > w[0].heel_strikes)
        .map(|w| w[1].t_ns)
        .collect();
    let Some(&first_det) = det_hs.first() else { return s };
    let Some(&(t_start, stride_start)) =
        true_hs.iter().find(|(t, _)| *t + HEEL_STRIKE_MATCH_WINDOW_NS >= first_det)
    else {
        return s;
    };
    let t_end = true_hs.last().map_or(t_start, |h| h.0);
    s.strides_scored = s.strides_walked.saturating_sub(stride_start);
    let in_win = |t: u64| t >= t_start && t < t_end;

    let win_true: Vec<u64> =
        true_hs.iter().map(|h| h.0).filter(|&t| t >= t_start && t <= t_end).collect();
    let mut errs = Vec::new();
    let mut used = vec![false; det_hs.len()];
    for &t in &win_true {
        let best = det_hs
            .iter()
            .enumerate()
            .filter(|(i, d)| !used[*i] && d.abs_diff(t) <= HEEL_STRIKE_MATCH_WINDOW_NS)
            .min_by_key(|(_, d)| d.abs_diff(t));
        if let Some((i, &d)) = best {
            used[i] = true;
            errs.push((d as f64 - t as f64) * 1e-6);
        }
    }
    s.heel_strikes_true = win_true.len();
    s.heel_strikes_found = errs.len();
    s.heel_strikes_spurious = det_hs
        .iter()
        .enumerate()
        .filter(|(i, d)| {
            !used[*i]
                && **d >= t_start + HEEL_STRIKE_MATCH_WINDOW_NS
                && **d + HEEL_STRIKE_MATCH_WINDOW_NS <= t_end
        })
        .count();
    if !errs.is_empty() {
        s.heel_strike_error_ms_mean = errs.iter().sum::<f64>() / errs.len() as f64;
        s.heel_strike_error_ms_max = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    }

    // Per-cycle comparisons in the window.
    let mut agree = 0usize;
    let mut n = 0usize;
    let mut act_err = Vec::new();
    let mut ankle_err = Vec::new();
    let mut peak_ref = 0.0f64;
    for st in &rec.status {
        let Some(&i) = by_seq.get(&st.sensor_seq) else { continue };
        let tr = &truth[i];
        if !in_win(tr.t_ns) {
            continue;
        }
        n += 1;
        if st.gait_state == tr.gait_state {
            agree += 1;
        }
        if st.mode == mode::RUNNING {
            act_err.push(tr.actuator_torque_nm - st.actuator_torque_nm);
            ankle_err.push(tr.ankle_torque_nm - tr.reference_torque_nm);
        }
        s.stride_estimate_s = st.stride_s;
    }
    for tr in truth.iter().filter(|t| in_win(t.t_ns)) {
        peak_ref = peak_ref.max(tr.reference_torque_nm.abs());
    }
    s.peak_reference_nm = peak_ref;
    s.state_agreement = if n > 0 { agree as f64 / n as f64 } else { 0.0 };
    s.actuator = tracking(&act_err, peak_ref.max(MIN_PEAK_REFERENCE_NM));
    s.ankle = tracking(&ankle_err, peak_ref.max(MIN_PEAK_REFERENCE_NM));

    // Motor energy and power, stride times, lock timing.
    let dt = 1.0 / cfg.sim.rate_hz;
    let win: Vec<&TruthFrame> = truth.iter().filter(|t| in_win(t.t_ns)).collect();
    let energy: f64 = win.iter().map(|t| t.motor_electrical_power_w.max(0.0) * dt).sum();
    let strides_in_win = (win_true.len().saturating_sub(1)).max(1) as f64;
    s.motor_energy_j_per_stride = energy / strides_in_win;
    s.motor_peak_mech_power_w =
        win.iter().fold(0.0f64, |m, t| m.max(t.motor_mechanical_power_w.abs()));
    s.motor_peak_elec_power_w = win.iter().fold(0.0f64, |m, t| m.max(t.motor_electrical_power_w));
    let strides: Vec<f64> = win_true.windows(2).map(|w| (w[1] - w[0]) as f64 * 1e-9).collect();
    if !strides.is_empty() {
        s.stride_true_mean_s = strides.iter().sum::<f64>() / strides.len() as f64;
    }
    let mut wa_delays = Vec::new();
    let mut et_on = Vec::new();
    let mut et_off = Vec::new();
    for w in win.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.strides > a.strides {
            // time to WA locked after this heel strike
            if let Some(l) =
                win.iter().find(|t| t.t_ns >= b.t_ns && t.wa_lock_state == lock::LOCKED)
            {
                wa_delays.push((l.t_ns - b.t_ns) as f64 * 1e-6);
            }
        }
        if a.et_lock_state != lock::LOCKED && b.et_lock_state == lock::LOCKED {
            et_on.push(100.0 * b.phase);
        }
        if a.et_lock_state == lock::LOCKED && b.et_lock_state != lock::LOCKED {
            et_off.push(100.0 * b.phase);
        }
    }
    let mean =
        |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    s.wa_lock_delay_ms_mean = mean(&wa_delays);
    s.et_lock_pct_mean = mean(&et_on);
    s.et_unlock_pct_mean = mean(&et_off);

    // Safe-state episodes while the walker was walking (the end of the run, when the simulator
    // has exited, is stale by construction and not counted).
    let t_last_truth = truth.last().map_or(0, |t| t.t_ns);
    for w in rec.status.windows(2) {
        if w[1].t_ns <= t_last_truth && w[1].mode == mode::SAFE && w[0].mode != mode::SAFE {
            s.safe_episodes += 1;
            s.episode_faults |= w[1].latched_fault_bits;
        }
    }

    // Timing.
    let late: Vec<u64> = rec.status.iter().map(|st| st.wake_lateness_ns).collect();
    s.lateness = exact_summary(&late);
    let last = rec.status.last().copied().unwrap_or_default();
    s.overruns = last.overruns;
    s.final_mode = last.mode;
    s.latched = last.latched_fault_bits;
    s.degraded = last.degraded_bits;
    let first_seq = rec.status.first().map_or(0, |f| f.seq);
    s.lost_status = (last.seq - first_seq + 1).saturating_sub(rec.status.len() as u64);
    let lat: Vec<u64> = truth
        .windows(2)
        .filter(|w| w[1].commands_received > w[0].commands_received && w[1].command_latency_ns > 0)
        .map(|w| w[1].command_latency_ns)
        .collect();
    s.latency = exact_summary(&lat);
    let age: Vec<u64> = rec
        .status
        .iter()
        .filter(|st| st.mode == mode::RUNNING)
        .map(|st| st.sensor_age_ns)
        .collect();
    s.sensor_age = exact_summary(&age);
    let published: Vec<u64> = rec
        .status
        .windows(2)
        .filter(|w| w[1].seq == w[0].seq + 1 && w[0].sensor_seq > 0)
        .scan(0u64, |last, w| {
            let fresh = w[0].sensor_seq != *last;
            *last = w[0].sensor_seq;
            Some(fresh.then(|| w[0].sensor_age_ns + w[1].compute_ns))
        })
        .flatten()
        .collect();
    s.sample_to_published = exact_summary(&published);
    if let Some(t) = truth.last() {
        s.applied_in_period = t.commands_applied_in_period;
        s.commands_late = t.commands_late;
    }
    s.missed_samples = missed_samples(&rec.daemon_stderr).unwrap_or(0);
    s
}

/// The daemon's missed-sample count from its exit line (`… missed samples N; …`).
pub fn missed_samples(stderr: &str) -> Option<u64> {
    let line = stderr.lines().rev().find(|l| l.contains("ankled: stopped after"))?;
    line.split("missed samples ").nth(1)?.split(';').next()?.trim().parse().ok()
}

fn mode_name(m: u32) -> &'static str {
    mode::name(m).unwrap_or("?")
}

impl fmt::Display for WalkSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let us = |v: u64| v as f64 / 1e3;
        writeln!(f, "ankled walk — simulated prosthesis over iceoryx2, motor {}", self.motor)?;
        writeln!(
            f,
            "strides: {} walked, {} scored (true stride {:.3} s, daemon's estimate {:.3} s)",
            self.strides_walked,
            self.strides_scored,
            self.stride_true_mean_s,
            self.stride_estimate_s
        )?;
        writeln!(
            f,
            "heel strikes: {}/{} found, {} spurious, timing error mean {:+.1} ms, max {:.1} ms",
            self.heel_strikes_found,
            self.heel_strikes_true,
            self.heel_strikes_spurious,
            self.heel_strike_error_ms_mean,
            self.heel_strike_error_ms_max
        )?;
        writeln!(
            f,
            "gait states (SW/ES/MS/LS) agreeing with ground truth: {:.1} % of cycles",
            100.0 * self.state_agreement
        )?;
        writeln!(
            f,
            "locks: WA locked {:.0} ms after heel strike; ET locked at {:.1} %, released at {:.1} % of the stride",
            self.wa_lock_delay_ms_mean, self.et_lock_pct_mean, self.et_unlock_pct_mean
        )?;
        writeln!(
            f,
            "actuator torque tracking: RMS {:.2} N·m ({:.1} %), peak {:.2} N·m ({:.1} %) of peak torque {:.1} N·m",
            self.actuator.rms_nm,
            self.actuator.rms_pct,
            self.actuator.peak_nm,
            self.actuator.peak_pct,
            self.peak_reference_nm
        )?;
        writeln!(
            f,
            "ankle torque vs reference at the true phase: RMS {:.2} N·m ({:.1} %), peak {:.2} N·m ({:.1} %)",
            self.ankle.rms_nm, self.ankle.rms_pct, self.ankle.peak_nm, self.ankle.peak_pct
        )?;
        writeln!(
            f,
            "motor: {:.1} J per stride drawn, peak mechanical power {:.1} W, peak electrical power {:.1} W",
            self.motor_energy_j_per_stride,
            self.motor_peak_mech_power_w,
            self.motor_peak_elec_power_w
        )?;
        writeln!(
            f,
            "loop lateness: p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs; overruns {} in {} cycles{}",
            us(self.lateness.p50_ns),
            us(self.lateness.p99_ns),
            us(self.lateness.p999_ns),
            us(self.lateness.max_ns),
            self.overruns,
            self.cycles,
            if self.degraded != 0 { " (degraded: no SCHED_FIFO/mlockall)" } else { "" }
        )?;
        writeln!(
            f,
            "sensor-to-command latency (sample → command applied, driver): p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs",
            us(self.latency.p50_ns),
            us(self.latency.p99_ns),
            us(self.latency.p999_ns),
            us(self.latency.max_ns)
        )?;
        writeln!(
            f,
            "sensor age at control (wake − sample, running cycles): p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
            us(self.sensor_age.p50_ns),
            us(self.sensor_age.p99_ns),
            us(self.sensor_age.max_ns)
        )?;
        let samples = self.applied_in_period + self.commands_late;
        write!(
            f,
            "sample → command published (daemon): p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs; ",
            us(self.sample_to_published.p50_ns),
            us(self.sample_to_published.p99_ns),
            us(self.sample_to_published.p999_ns),
            us(self.sample_to_published.max_ns),
        )?;
        if samples > 0 {
            writeln!(
                f,
                "applied in the same period: {} of {} samples ({:.2} %), {} late past the apply \
                 offset; missed samples {}",
                self.applied_in_period,
                samples,
                100.0 * self.applied_in_period as f64 / samples as f64,
                self.commands_late,
                self.missed_samples
            )?;
        } else {
            // The timer trigger: the driver applies each command at its next tick.
            writeln!(
                f,
                "timer trigger: commands applied at the driver's next tick; missed samples {}",
                self.missed_samples
            )?;
        }
        let mut names = String::new();
        for (b, n) in ankle_msgs::fault::NAMES {
            if self.episode_faults & b != 0 {
                names.push_str(if names.is_empty() { "" } else { ", " });
                names.push_str(n);
            }
        }
        write!(
            f,
            "daemon: {} safe-state episode{} while walking{}; final mode {}, exit code {}, status frames lost {}",
            self.safe_episodes,
            if self.safe_episodes == 1 { "" } else { "s" },
            if names.is_empty() { String::new() } else { format!(" ({names})") },
            mode_name(self.final_mode),
            self.daemon_exit.map_or("?".to_string(), |c| c.to_string()),
            self.lost_status
        )
    }
}

/// The first status frame at or after the last sensor frame, in the given mode (for fault tests).
pub fn first_in_mode(rec: &Recording, m: u32) -> Option<&StatusFrame> {
    rec.status.iter().find(|s| s.mode == m)
}

/// True gait state names for display.
pub fn state_name(s: u32) -> &'static str {
    gait_state::name(s).unwrap_or("?")
}
