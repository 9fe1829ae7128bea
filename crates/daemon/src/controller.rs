//! The controller: one pure struct, `Controller::step(t_ns, &SensorFrame) -> (CommandFrame,
//! StatusFrame)`, with time passed in. The same code runs in the 1 kHz thread, in tests faster
//! than real time, and on a replayed log (bit for bit: no clock, no randomness, no I/O inside).
//!
//! # Stages of one step (the numbered comments in [`Controller::step`]; 8's latch runs before 7)
//! 1. **check** ([`crate::safety::Supervisor::check`]): stale, NaN, range, sequence, time, driver.
//! 2. **gait state and locks** (knee-core [`GaitStateMachine::step`]): the insole state machine of
//!    Flynn §4.2 and the lock schedule of Fig. 17 (WA at heel strike, WA→ET at the CoP threshold,
//!    ET open past a knee angle or at toe-off). In its fallback both insoles are distrusted and
//!    the ankle torque is zero.
//! 3. **phase** ([`PhaseEstimator`]): `φ_g = (t − t_hs) / T̂`, where `t_hs` is the last prosthesis
//!    heel strike and `T̂` the stride estimate, updated at every heel strike by
//!    `T̂ ← T̂ + g (T_meas − T̂)` when `T_meas` is within `[stride_min_s, stride_max_s]`. Past
//!    `stride_max_s` without a heel strike the user has stopped: phase 0 (heel-strike torque ≈ 0).
//! 4. **desired torque**: `τ_d = s · f · τ_ref(φ_g)` with `τ_ref` the reference gait scaled to the
//!    user's mass (N·m), `f` the configured fraction, `s = s_fade · r` the torque scale: the fade
//!    factor `s_fade` (1, or falling to 0 after SIGTERM) times the **ramp-in** `r` (below). The actuator supplies `τ_a = τ_d − τ_ET − τ_p`, where `τ_ET` is the ET
//!    cable's ankle torque (knee-core [`EtCable::state`], from the measured lock state and the
//!    angles at engagement; ≤ 0) and `τ_p = −Σᵢ₌₀ⁿ kᵢ θⁱ` a parallel spring's (Realmuto Eq. 4,
//!    ankle-core [`ParallelSpring::torque_nm`]) where configured. `|τ_a|` is limited to `limits.torque_max_nm`.
//! 5. **MACCEPA inverse** (ankle-core [`MaccepaAt::inverse`]): `α* = T⁻¹(τ_a, P)` on the rising
//!    branch (Flynn Eqs 1–3). Beyond the reach, `α*` is clipped to `±α*_peak` and flagged; past
//!    `safety.unreachable_cycles` consecutive cycles that is an **unreachable torque** fault.
//!    `α*` is limited to `[alpha_min, alpha_max]`.
//! 6. **moment-arm set-point**: `φ* = θ + α*` (Flynn §2.1.1: the lever angle relative to the
//!    shank, the motor's coordinate).
//! 7. **PID** ([`PositionPid`], Flynn Fig. 5: the moment-arm position error through a PID gives the
//!    EPOS velocity set-point): `φ̇_cmd = φ̇*_ff + k_p e + k_i ∫e + k_d ė_f`, `e = φ* − φ`, then
//!    `ω_cmd = N φ̇_cmd` at the motor shaft (N = planetary × final stage, from ankle-core's drive
//!    for `[motor]`: [`drive_from`]), limited in range and in
//!    rate (`limits.motor_velocity_max_rad_s`, `limits.motor_accel_max_rad_s2`) by ankle-core's
//!    [`SetpointLimiter`] — the same code the motor sizing (`ankle_core::motor::fig6`) shapes a
//!    stride's commands with, as stages 4–5's clips are ankle-core's [`LeverLimits::shape`].
//! 8. **safety** ([`crate::safety::Supervisor::latch`]): latched faults replace the command by the
//!    safe state (motor held, locks safe).
//!
//! # Torque ramp-in
//! After the start and after a fault clears (every cycle in STARTING or SAFE restarts it), the
//! ramp factor is `r = min(1, (k + φ_g) / N)` in the `k`-th prosthesis stride since then (`k = 0`
//! from the first heel strike the machine accepts, so `r = 0` until that heel strike), with
//! `N = reference.ramp_in_strides` (live-tunable); `N = 0` is `r = 1` (off, the default). `r` rises
//! continuously through each stride and reaches 1 at the end of the `N`-th; the status frame's
//! `torque_scale` carries `s_fade · r`, `ankled ctl status` shows `r` as `torque_ramp`.
//!
//! # Tare
//! `ankled ctl tare` runs here, on the frames the controller steps on: [`crate::fitting`] (the
//! window, the unloaded-frame rule, the refusals) with knee-core's fixed-size
//! [`knee_core::TareAccumulator`]; the new offsets go into the gait machine at the window's end.
//!
//! The measured torque in the status is the load-cell force times the MACCEPA's torque per unit
//! spring force at the measured deflection: `τ_m = F · T(α_m, P)/F_k(α_m, P)`, with
//! `α_m = φ − θ` (Fig. 5: "the force on the spring is measured using a load cell and the output
//! torque is calculated").
//!
//! `step` allocates nothing and its work is bounded (the MACCEPA inverse is capped at
//! `ankle_core::maccepa::MAX_ITERATIONS`; the state machine reads two 64-channel insoles).

use crate::config::Config;
use crate::safety::Supervisor;
pub use crate::si::{
    BuildError, command_limits_from, drive_from, et_cable_from, gait_config_from,
    lever_limits_from, load_gait, maccepa_from,
};
use crate::si::{deg_to_rad, mm_to_m, ms_to_s};
use ankle_core::GaitCycle;
use ankle_core::command::{LeverLimits, SetpointLimiter};
use ankle_core::maccepa::MaccepaAt;
use ankle_core::spring::ParallelSpring;
use ankle_msgs::{CommandFrame, SensorFrame, StatusFrame, fault, gait_state, lock, mode};
use knee_core::springs::EtCable;
use knee_core::{Channels, FootInput, GaitInputs, GaitState, GaitStateMachine, Side};

/// The last phase [`PhaseEstimator::phase`] reports in a stride that runs longer than the
/// estimate (up to `user.stride_max_s`): just below 1, so the reference is held at the end of
/// its stride instead of wrapping to the next heel strike's torque.
pub const LATE_STRIDE_PHASE: f64 = 0.999_999;

/// Below this model spring force, N, the torque per unit force `T/F_k` is 0/0 (a slack spring:
/// no pretension and no deflection) and the measured torque is reported as 0.
pub const SLACK_SPRING_FORCE_N: f64 = 1e-9;

impl crate::tunables::ApplyTunable for Controller {
    fn apply(&mut self, t: crate::tunables::Tunable, value: f64) -> Result<(), String> {
        self.apply_tunable(t, value).map(|_| ()).map_err(|e| e.to_string())
    }
}

/// Gait phase from heel strikes, adapting to the user's stride time (module docs, stage 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseEstimator {
    stride_s: f64,
    min_s: f64,
    max_s: f64,
    gain: f64,
    last_hs_s: Option<f64>,
    strikes: u64,
}

impl PhaseEstimator {
    /// Starts with `stride_s`, accepting measured strides in `[min_s, max_s]`.
    pub fn new(stride_s: f64, min_s: f64, max_s: f64, gain: f64) -> Self {
        Self { stride_s, min_s, max_s, gain, last_hs_s: None, strikes: 0 }
    }
    /// A prosthesis heel strike at `t_s`.
    pub fn heel_strike(&mut self, t_s: f64) {
        if let Some(prev) = self.last_hs_s {
            let measured = t_s - prev;
            if measured < self.min_s {
                return; // a bounce, not a stride: keep the earlier heel strike
            }
            if measured <= self.max_s {
                self.stride_s += self.gain * (measured - self.stride_s);
            }
        }
        self.last_hs_s = Some(t_s);
        self.strikes += 1;
    }
    /// Phase in [0, 1) at `t_s`, or `None` before the first heel strike or after a stop.
    pub fn phase(&self, t_s: f64) -> Option<f64> {
        let hs = self.last_hs_s?;
        let dt = t_s - hs;
        if !(dt >= 0.0) || dt > self.max_s {
            return None;
        }
        Some((dt / self.stride_s).min(LATE_STRIDE_PHASE))
    }
    /// Current stride estimate, s.
    pub fn stride_s(&self) -> f64 {
        self.stride_s
    }
    /// Heel strikes accepted.
    pub fn strikes(&self) -> u64 {
        self.strikes
    }
}

/// The moment-arm position loop (module docs, stage 7). Works in joint-side rad and rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionPid {
    kp: f64,
    ki: f64,
    kd: f64,
    feedforward: bool,
    integral_limit: f64,
    /// Derivative filter coefficient a = dt / (dt + 1/(2π f_c)).
    deriv_a: f64,
    integral: f64,
    prev_error: Option<f64>,
    deriv: f64,
    /// The last `FF_WINDOW` set-points (a ring), for the feed-forward velocity.
    history: [f64; FF_WINDOW],
    filled: usize,
    head: usize,
    ff: f64,
}

/// Samples spanned by the feed-forward velocity estimate `(φ*_k − φ*_{k−W}) / (W dt)`: a 10 ms
/// baseline at 1 kHz divides the set-point's encoder noise by W (a one-sample difference would
/// amplify the quantum into hundreds of rad/s at the motor shaft) at a cost of W/2 samples of lag.
pub const FF_WINDOW: usize = 10;

impl PositionPid {
    /// From `[pid]` at control period `dt`.
    pub fn new(cfg: &Config) -> Self {
        let p = &cfg.pid;
        let dt = cfg.period_s();
        let tau = 1.0 / (2.0 * std::f64::consts::PI * p.derivative_cutoff_hz);
        Self {
            kp: p.kp_per_s,
            ki: p.ki_per_s2,
            kd: p.kd,
            feedforward: p.feedforward,
            integral_limit: deg_to_rad(p.integral_limit_deg_s),
            deriv_a: dt / (dt + tau),
            integral: 0.0,
            prev_error: None,
            deriv: 0.0,
            history: [0.0; FF_WINDOW],
            filled: 0,
            head: 0,
            ff: 0.0,
        }
    }
    /// Clears the integral and the derivative history (after a safe state).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_error = None;
        self.deriv = 0.0;
        self.filled = 0;
        self.head = 0;
        self.ff = 0.0;
    }
    /// Joint-side velocity command, rad/s, for set-point `sp` and measurement `pv` (rad), period
    /// `dt`; `saturated` freezes the integral (anti-windup).
    pub fn update(&mut self, sp: f64, pv: f64, dt: f64, saturated: bool) -> f64 {
        let e = sp - pv;
        if !saturated {
            self.integral =
                (self.integral + self.ki * e * dt).clamp(-self.integral_limit, self.integral_limit);
        }
        let de = self.prev_error.map_or(0.0, |p| (e - p) / dt);
        self.prev_error = Some(e);
        self.deriv += self.deriv_a * (de - self.deriv);
        if self.feedforward {
            // history[head] is the oldest stored set-point once the ring is full.
            let v = if self.filled == FF_WINDOW {
                (sp - self.history[self.head]) / (FF_WINDOW as f64 * dt)
            } else {
                0.0
            };
            self.ff += self.deriv_a * (v - self.ff);
        }
        self.history[self.head] = sp;
        self.head = (self.head + 1) % FF_WINDOW;
        self.filled = (self.filled + 1).min(FF_WINDOW);
        self.ff + self.kp * e + self.integral + self.kd * self.deriv
    }
}

/// SI parameters derived once from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Params {
    dt_s: f64,
    torque_fraction: f64,
    /// The torque clip, reach clip and deflection clamp (ankle-core's set-point shaping).
    lever: LeverLimits,
    gear_ratio: f64,
    unreachable_cycles: u32,
    safe_wa: u32,
    safe_et: u32,
    fade_ns: u64,
    parallel: Option<ParallelSpring>,
    /// Reference scaling by a live `user.mass_kg`: `m_now / m_config` (1 until tuned).
    mass_ratio: f64,
    mass_config_kg: f64,
    /// `reference.ramp_in_strides` (module docs: torque ramp-in); 0 = off.
    ramp_strides: f64,
    /// The tare's window (controller time, ns) and least unloaded frames from `[insole]`.
    tare_window_ns: u64,
    tare_min_samples: u64,
}

/// The ramp-in factor `r = min(1, (k + φ) / N)` of the `k`-th stride since the ramp began
/// (`strides` heel strikes since then: `k = strides − 1`), at phase `φ` (module docs). `N = 0` is
/// off (1); before the first heel strike (`strides = 0`) or without a phase it is 0.
pub fn ramp_factor(n_strides: f64, strides: u64, phase: Option<f64>) -> f64 {
    if !(n_strides > 0.0) {
        return 1.0;
    }
    match phase {
        Some(ph) if strides > 0 => (((strides - 1) as f64 + ph) / n_strides).clamp(0.0, 1.0),
        _ => 0.0,
    }
}

/// One tare in progress (module docs of [`crate::fitting`]); fixed size.
#[derive(Debug, Clone, Copy)]
struct TareRun {
    id: u64,
    foot: crate::fitting::Foot,
    acc: knee_core::TareAccumulator,
    window_ns: u64,
    /// The window's end, controller time (set by the first step of the tare).
    end_ns: Option<u64>,
    min_samples: u64,
    loaded_sum_n: f64,
    loaded_samples: u64,
}

/// The controller (module docs).
#[derive(Debug, Clone)]
pub struct Controller {
    p: Params,
    reference: GaitCycle,
    actuator: MaccepaAt,
    et: Option<EtCable>,
    gait: GaitStateMachine,
    phase: PhaseEstimator,
    pid: PositionPid,
    safety: Supervisor,
    seq: u64,
    /// The motor command's velocity and rate limits, holding the previous command.
    limiter: SetpointLimiter,
    unreachable_run: u32,
    et_lock_angles: Option<(f64, f64)>,
    fade_start_ns: Option<u64>,
    forced_stop: bool,
    finished: bool,
    channels_p: Channels,
    channels_s: Channels,
    /// Each tunable's value in force, in its configuration unit (`crate::tunables`).
    tuned: [f64; crate::tunables::COUNT],
    /// Heel strikes counted when the ramp-in (re)started.
    ramp_origin: u64,
    /// The ramp factor of the last step.
    ramp: f64,
    tare: Option<TareRun>,
    /// The id of the newest tare request taken, and a finished tare's outcome to publish.
    tare_seen: u64,
    tare_done: Option<(u64, crate::fitting::TareOutcome)>,
}

/// Why the controller refused a tunable (all `Copy`: built on the control thread).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ApplyError {
    #[error("tunable `{key}` = {value}: not a finite number")]
    NotFinite { key: &'static str, value: f64 },
    #[error("tunable `{key}`: {source}")]
    Gait { key: &'static str, source: knee_core::state_machine::TunablesError },
    #[error("tunable `{key}`: {source}")]
    Pretension { key: &'static str, source: ankle_core::maccepa::PretensionError },
}

impl Controller {
    /// Builds the controller; every error names the configuration key or section.
    pub fn new(cfg: &Config) -> Result<Self, BuildError> {
        cfg.validate()?;
        let reference = load_gait(&cfg.reference.gait)?
            .scaled_to(cfg.user.mass_kg, cfg.user.stride_s)
            .map_err(|e| BuildError::Gait {
                path: cfg.reference.gait.clone(),
                message: e.to_string(),
            })?;
        let actuator = maccepa_from(cfg)?;
        let et = et_cable_from(cfg)?;
        let gait = GaitStateMachine::new(crate::si::gait_config_with_insoles(cfg)?)
            .map_err(|e| BuildError::GaitMachine(e.to_string()))?;
        let parallel = if cfg.parallel_spring.enabled {
            Some(
                ParallelSpring::new(&cfg.parallel_spring.coefficients_nm)
                    .map_err(|e| BuildError::ParallelSpring(e.to_string()))?,
            )
        } else {
            None
        };
        let lock_of = |s: &str| if s == "locked" { lock::LOCKED } else { lock::UNLOCKED };
        let u = &cfg.user;
        Ok(Self {
            p: Params {
                dt_s: cfg.period_s(),
                torque_fraction: cfg.reference.torque_fraction,
                lever: lever_limits_from(cfg),
                gear_ratio: drive_from(cfg)?.gearbox().ratio,
                unreachable_cycles: cfg.safety.unreachable_cycles,
                safe_wa: lock_of(&cfg.safety.safe_wa_lock),
                safe_et: lock_of(&cfg.safety.safe_et_lock),
                fade_ns: (cfg.safety.fade_out_ms * 1e6) as u64,
                parallel,
                mass_ratio: 1.0,
                mass_config_kg: cfg.user.mass_kg,
                ramp_strides: cfg.reference.ramp_in_strides,
                tare_window_ns: (cfg.insole.tare_window_ms * 1e6).round() as u64,
                tare_min_samples: (cfg.insole.tare_min_unloaded_ms * 1e-3 * cfg.loop_.rate_hz)
                    .round() as u64,
            },
            reference,
            actuator,
            et,
            gait,
            phase: PhaseEstimator::new(
                u.stride_s,
                u.stride_min_s,
                u.stride_max_s,
                u.stride_adapt_gain,
            ),
            pid: PositionPid::new(cfg),
            safety: Supervisor::new(cfg),
            seq: 0,
            limiter: SetpointLimiter::new(command_limits_from(cfg)),
            unreachable_run: 0,
            et_lock_angles: None,
            fade_start_ns: None,
            forced_stop: false,
            finished: false,
            channels_p: [0.0; knee_core::CHANNELS],
            channels_s: [0.0; knee_core::CHANNELS],
            tuned: crate::tunables::ALL.map(|t| t.get(cfg)),
            ramp_origin: 0,
            ramp: ramp_factor(cfg.reference.ramp_in_strides, 0, None),
            tare: None,
            tare_seen: 0,
            tare_done: None,
        })
    }

    /// Applies a tunable (value in its configuration unit, see [`crate::tunables`]) from the next
    /// [`Self::step`]; returns the previous value. The caller validates first
    /// ([`crate::tunables::validate`]); the cores' own checks run again here and a refusal changes
    /// nothing. Allocation-free and bounded (the pretension change re-finds the MACCEPA's torque
    /// peak: one bounded Brent search).
    pub fn apply_tunable(
        &mut self,
        t: crate::tunables::Tunable,
        value: f64,
    ) -> Result<f64, ApplyError> {
        use crate::tunables::Tunable as T;
        let key = t.key();
        if !value.is_finite() {
            return Err(ApplyError::NotFinite { key, value });
        }
        let mut g = self.gait.tunables();
        match t {
            T::ContactOnN => g.contact.on_n = value,
            T::ContactOffN => g.contact.off_n = value,
            T::ContactDebounceMs => g.contact.debounce_s = ms_to_s(value),
            T::CopThresholdMm => g.cop_threshold_m = mm_to_m(value),
            T::EtReleaseKneeDeg => g.et_release_knee_rad = deg_to_rad(value),
            T::DropoutGraceMs => g.dropout_grace_s = ms_to_s(value),
            T::PidKp => self.pid.kp = value,
            T::PidKi => self.pid.ki = value,
            T::PidKd => self.pid.kd = value,
            T::TorqueFraction => self.p.torque_fraction = value,
            T::MassKg => self.p.mass_ratio = value / self.p.mass_config_kg,
            T::RampInStrides => self.p.ramp_strides = value,
            T::PretensionMm => {
                self.actuator = self
                    .actuator
                    .maccepa()
                    .at(mm_to_m(value))
                    .map_err(|source| ApplyError::Pretension { key, source })?;
            }
        }
        if g != self.gait.tunables() {
            self.gait.set_tunables(g).map_err(|source| ApplyError::Gait { key, source })?;
        }
        let i = t.index() as usize;
        let previous = self.tuned[i];
        self.tuned[i] = value;
        Ok(previous)
    }

    /// A tunable's value in force (configuration unit).
    pub fn tunable(&self, t: crate::tunables::Tunable) -> f64 {
        self.tuned[t.index() as usize]
    }

    /// The sequence number the next [`Self::step`] will give its command and status.
    pub fn next_seq(&self) -> u64 {
        self.seq + 1
    }

    /// Starts the SIGTERM fade-out at `t_ns` (idempotent).
    pub fn request_stop(&mut self, t_ns: u64) {
        self.fade_start_ns.get_or_insert(t_ns);
    }

    /// Ends the fade at once (a second SIGTERM): the next step publishes the final STOPPED
    /// frame (motor held, locks safe) and [`Self::finished`] turns true.
    pub fn force_stop(&mut self) {
        self.forced_stop = true;
    }

    /// True once the fade-out has completed and the final (STOPPED) frame was produced.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The torque scale at `t_ns`: 1 in normal running, falling linearly to 0 over the fade.
    fn torque_scale(&self, t_ns: u64) -> f64 {
        if self.forced_stop {
            return 0.0;
        }
        match self.fade_start_ns {
            None => 1.0,
            Some(_) if self.p.fade_ns == 0 => 0.0,
            Some(t0) => {
                (1.0 - t_ns.saturating_sub(t0) as f64 / self.p.fade_ns as f64).clamp(0.0, 1.0)
            }
        }
    }

    /// One control cycle at controller time `t_ns` with the newest sensor frame `s` (module docs).
    pub fn step(&mut self, t_ns: u64, s: &SensorFrame) -> (CommandFrame, StatusFrame) {
        self.seq += 1;
        let t_s = t_ns as f64 * 1e-9;
        let dt = self.p.dt_s;

        // 1. check
        let mut bits = self.safety.check(s, t_ns);
        let started = self.safety.started();
        let usable = started && bits & fault::SAFETY_MASK == 0;

        // 2. gait state and lock schedule (only on a frame that passed the checks)
        let (state, locks, heel_strike) = if usable {
            for (d, v) in self.channels_p.iter_mut().zip(s.insole_prosthesis_n.iter()) {
                *d = *v as f64;
            }
            for (d, v) in self.channels_s.iter_mut().zip(s.insole_sound_n.iter()) {
                *d = *v as f64;
            }
            let (p, so) =
                (FootInput::Channels(self.channels_p), FootInput::Channels(self.channels_s));
            let (left, right) = match self.gait.prosthesis_side() {
                Side::Right => (so, p),
                Side::Left => (p, so),
            };
            let out =
                self.gait.step(t_s, &GaitInputs { left, right, knee_angle_rad: s.knee_angle_rad });
            if self.tare.is_some() {
                self.feed_tare(&out);
            }
            // A heel strike counts only where the machine took it as one (SW → ES or MS); a
            // contact edge in its fallback (e.g. standing up) is not a stride boundary.
            let hs = out.events.contains(knee_core::Events::HEEL_STRIKE)
                && matches!(out.state, GaitState::EarlyStance | GaitState::MidStance);
            (out.state, out.commands, hs)
        } else {
            (self.gait.state(), knee_core::LockCommands { wa_lock: true, et_lock: false }, false)
        };

        // 3. phase
        if heel_strike {
            self.phase.heel_strike(t_s);
        }
        let phase = if state == GaitState::Fallback { None } else { self.phase.phase(t_s) };

        // 4. desired torque and the actuator's share (the fade and the ramp-in)
        self.ramp = ramp_factor(
            self.p.ramp_strides,
            self.phase.strikes().saturating_sub(self.ramp_origin),
            phase,
        );
        let scale = self.torque_scale(t_ns) * self.ramp;
        let tau_d = match phase {
            Some(ph) => {
                scale
                    * self.p.torque_fraction
                    * self.p.mass_ratio
                    * self.reference.sample(ph).ankle_torque_nm
            }
            None => 0.0,
        };
        // A frame that failed its checks contributes nothing (its values may be NaN).
        let (tau_et, tau_p) = if usable {
            (self.et_share(s), self.parallel_torque(s.ankle_angle_rad))
        } else {
            (0.0, 0.0)
        };
        // 4–5. the torque clip, the MACCEPA inverse (rising branch) clipped at the reach, the
        // deflection clamp: ankle-core's set-point shaping, shared with the motor sizing.
        let lever = self.p.lever.shape(&self.actuator, tau_d - tau_et - tau_p);
        let (tau_a, alpha, reachable) = (lever.torque_nm, lever.alpha_rad, lever.reachable);
        if lever.limited {
            bits |= fault::LIMITED;
        }
        if reachable {
            self.unreachable_run = 0;
        } else {
            self.unreachable_run = self.unreachable_run.saturating_add(1);
            if usable && self.unreachable_run > self.p.unreachable_cycles {
                bits |= fault::UNREACHABLE_TORQUE;
            }
        }

        // 6. moment-arm set-point relative to the shank
        let theta = if usable { s.ankle_angle_rad } else { finite_or_zero(s.ankle_angle_rad) };
        let phi_sp = theta + alpha;

        // 8 (latch first, so the PID is not run into a safe state)
        let latched = self.safety.latch(t_ns, bits);
        // A fade has nothing to fade when no torque is being delivered (starting or safe).
        let fade_done = self.forced_stop
            || (self.fade_start_ns.is_some() && (scale == 0.0 || latched != 0 || !started));
        let m = if fade_done {
            mode::STOPPED
        } else if !started {
            mode::STARTING
        } else if latched != 0 {
            mode::SAFE
        } else if self.fade_start_ns.is_some() {
            mode::FADE_OUT
        } else {
            mode::RUNNING
        };

        // 7. PID → motor velocity, with range and rate limits
        let (motor_cmd, wa, et) = if m == mode::RUNNING || m == mode::FADE_OUT {
            let sat_prev = self.limiter.saturated();
            let joint = self.pid.update(phi_sp, s.moment_arm_angle_rad, dt, sat_prev);
            // Velocity and rate limits: ankle-core's limiter, shared with the motor sizing.
            let shaped = self.limiter.limit(joint * self.p.gear_ratio, dt);
            if shaped.limited {
                bits |= fault::LIMITED;
            }
            let lk = |b: bool| if b { lock::LOCKED } else { lock::UNLOCKED };
            (shaped.velocity_rad_s, lk(locks.wa_lock), lk(locks.et_lock))
        } else {
            self.pid.reset();
            self.limiter.hold(0.0);
            (0.0, self.p.safe_wa, self.p.safe_et)
        };
        if m == mode::STOPPED {
            self.finished = true;
        }
        if m != mode::RUNNING && m != mode::FADE_OUT {
            // Starting or safe: the ramp-in starts again from the next heel strike.
            self.ramp_origin = self.phase.strikes();
        }
        self.tick_tare(t_ns);

        let cmd = CommandFrame {
            mode: m,
            seq: self.seq,
            sensor_seq: s.seq,
            t_command_ns: t_ns,
            motor_velocity_rad_s: motor_cmd,
            moment_arm_setpoint_rad: phi_sp,
            pretension_setpoint_m: self.actuator.pretension_m(),
            wa_lock_cmd: wa,
            et_lock_cmd: et,
            fault_bits: bits,
            ..CommandFrame::default()
        };
        let status = StatusFrame {
            mode: m,
            seq: self.seq,
            sensor_seq: s.seq,
            t_ns,
            gait_state: msg_state(state),
            fault_bits: bits,
            latched_fault_bits: latched,
            phase: phase.unwrap_or(0.0),
            stride_s: self.phase.stride_s(),
            heel_strikes: self.phase.strikes(),
            desired_torque_nm: tau_d,
            actuator_torque_nm: tau_a,
            measured_torque_nm: finite_or_zero(self.measured_torque(s)),
            alpha_setpoint_rad: alpha,
            moment_arm_setpoint_rad: phi_sp,
            torque_scale: scale,
            sensor_age_ns: t_ns.saturating_sub(s.t_sample_ns),
            ..StatusFrame::default()
        };
        (cmd, status)
    }

    /// The loop's fitting hand-off, once a cycle before [`Self::step`] (`crate::fitting`):
    /// publishes a finished tare's outcome and the ramp factor, and takes a new tare request,
    /// returned so that the loop records it (a replay starts it again before the same cycle).
    /// No allocation, no lock: atomics only.
    pub fn service_fitting(
        &mut self,
        sh: &crate::fitting::FittingShared,
    ) -> Option<crate::fitting::TareRequest> {
        sh.ramp_bits.store(self.ramp.to_bits(), std::sync::atomic::Ordering::Relaxed);
        if let Some((id, o)) = self.tare_done.take() {
            sh.publish(id, &o);
        }
        let r = sh.pending(self.tare_seen)?;
        self.tare_seen = r.id;
        self.start_tare(r.id, r.foot, r.window_ns, r.min_samples);
        Some(r)
    }

    /// Starts tare `id` of `foot` over `window_ns` of controller time from the next step,
    /// needing `min_samples` unloaded frames (0 = the configuration's `insole.tare_*`). Replaces a
    /// tare in progress.
    pub fn start_tare(
        &mut self,
        id: u64,
        foot: crate::fitting::Foot,
        window_ns: u64,
        min_samples: u64,
    ) {
        let w = if window_ns == 0 { self.p.tare_window_ns } else { window_ns };
        let m = if min_samples == 0 { self.p.tare_min_samples } else { min_samples };
        self.tare = Some(TareRun {
            id,
            foot,
            acc: knee_core::TareAccumulator::default(),
            window_ns: w.max(1),
            end_ns: None,
            min_samples: m.max(1),
            loaded_sum_n: 0.0,
            loaded_samples: 0,
        });
    }

    /// A finished tare's outcome not yet handed to [`Self::service_fitting`] (for tests and
    /// replays: taking it here means the loop will not publish it).
    pub fn take_tare_outcome(&mut self) -> Option<(u64, crate::fitting::TareOutcome)> {
        self.tare_done.take()
    }

    /// The ramp-in factor of the last step (module docs).
    pub fn ramp(&self) -> f64 {
        self.ramp
    }

    /// The insole calibration in force for the prosthesis (`true`) or the sound foot.
    pub fn insole_calibration(&self, prosthesis: bool) -> knee_core::InsoleCalibration {
        self.gait.calibration(prosthesis)
    }

    /// Adds this step's frame of the tared foot when it is unloaded (`crate::fitting`).
    fn feed_tare(&mut self, out: &knee_core::Output) {
        let off_n = self.gait.tunables().contact.off_n;
        let Some(t) = self.tare.as_mut() else { return };
        let (reading, raw) = match t.foot {
            crate::fitting::Foot::Prosthesis => (&out.prosthesis, &self.channels_p),
            crate::fitting::Foot::Sound => (&out.sound, &self.channels_s),
        };
        if !reading.valid {
            return;
        }
        if !reading.contact && reading.force_n < off_n {
            t.acc.add(raw);
        } else {
            t.loaded_sum_n += reading.force_n;
            t.loaded_samples += 1;
        }
    }

    /// Counts the tare's window down and, at its end, decides (`crate::fitting` module docs).
    fn tick_tare(&mut self, t_ns: u64) {
        use crate::fitting::{Foot, TareOutcome};
        let Some(t) = self.tare.as_mut() else { return };
        let end = *t.end_ns.get_or_insert(t_ns.saturating_add(t.window_ns));
        if t_ns < end {
            return;
        }
        let t = *t;
        self.tare = None;
        let prosthesis = t.foot == Foot::Prosthesis;
        let limit_n = self.gait.tunables().contact.off_n;
        let samples = t.acc.samples();
        let outcome = match t.acc.mean() {
            Some(mean) if samples >= t.min_samples => {
                let rule = crate::config::channel_rule(t.foot.offset_key());
                let bad =
                    mean.iter().enumerate().find(|&(_, &v)| rule.is_some_and(|r| !r.accepts(v)));
                let old = self.gait.calibration(prosthesis);
                match (bad, old.with_offset(&mean)) {
                    (Some((channel, &value)), _) => TareOutcome::BadOffset { channel, value },
                    (None, Err(_)) => TareOutcome::BadOffset { channel: 0, value: f64::NAN },
                    (None, Ok(cal)) => {
                        let before: f64 = mean
                            .iter()
                            .zip(old.offset().iter().zip(old.gain_n_per_unit().iter()))
                            .map(|(m, (o, g))| g * (m - o))
                            .sum();
                        self.gait.set_calibration(prosthesis, cal);
                        TareOutcome::Done { offsets: mean, samples, unloaded_before_n: before }
                    }
                }
            }
            _ => {
                let loaded_n = if t.loaded_samples > 0 {
                    t.loaded_sum_n / t.loaded_samples as f64
                } else {
                    f64::NAN
                };
                if loaded_n >= limit_n {
                    TareOutcome::Loaded {
                        force_n: loaded_n,
                        limit_n,
                        samples,
                        needed: t.min_samples,
                    }
                } else {
                    TareOutcome::NoSwing { samples, needed: t.min_samples }
                }
            }
        };
        self.tare_done = Some((t.id, outcome));
    }

    /// The ET cable's ankle torque (≤ 0) from the measured lock state.
    fn et_share(&mut self, s: &SensorFrame) -> f64 {
        let Some(c) = self.et else { return 0.0 };
        if s.et_lock_state != lock::LOCKED {
            self.et_lock_angles = None;
            return 0.0;
        }
        let (k0, a0) = *self.et_lock_angles.get_or_insert((s.knee_angle_rad, s.ankle_angle_rad));
        let t = c.state(s.knee_angle_rad, s.ankle_angle_rad, k0, a0).ankle_torque_nm;
        if t.is_finite() { t } else { 0.0 }
    }

    /// Parallel spring torque `T_p = −Σ kᵢ θⁱ` (Realmuto Eq. 4, ankle-core), N·m.
    fn parallel_torque(&self, theta: f64) -> f64 {
        self.p.parallel.map_or(0.0, |sp| sp.torque_nm(theta))
    }

    /// Load-cell torque (module docs).
    fn measured_torque(&self, s: &SensorFrame) -> f64 {
        let alpha = s.moment_arm_angle_rad - s.ankle_angle_rad;
        let m = self.actuator.maccepa();
        let f_model = m.spring_force_n(alpha, s.pretension_m);
        if !(f_model.abs() > SLACK_SPRING_FORCE_N) {
            return 0.0;
        }
        s.spring_force_n * m.torque(alpha, s.pretension_m) / f_model
    }

    /// The actuator model (for the simulator and tests).
    pub fn actuator(&self) -> &MaccepaAt {
        &self.actuator
    }
    /// The scaled reference.
    pub fn reference(&self) -> &GaitCycle {
        &self.reference
    }
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// knee-core's state as the wire value.
pub fn msg_state(s: GaitState) -> u32 {
    match s {
        GaitState::Swing => gait_state::SW,
        GaitState::EarlyStance => gait_state::ES,
        GaitState::MidStance => gait_state::MS,
        GaitState::LateStance => gait_state::LS,
        GaitState::Fallback => gait_state::FALLBACK,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_factor_is_k_plus_phase_over_n_and_off_at_zero() {
        // Hand values of r = min(1, (k + φ)/N), k = strides − 1.
        assert_eq!(ramp_factor(0.0, 0, None), 1.0, "off");
        assert_eq!(ramp_factor(3.0, 0, Some(0.5)), 0.0, "before the first heel strike");
        assert_eq!(ramp_factor(3.0, 2, None), 0.0, "no phase (stopped)");
        assert_eq!(ramp_factor(4.0, 1, Some(0.5)), 0.125);
        assert_eq!(ramp_factor(4.0, 3, Some(0.0)), 0.5);
        assert_eq!(ramp_factor(4.0, 4, Some(0.999)), 3.999 / 4.0);
        assert_eq!(ramp_factor(4.0, 5, Some(0.0)), 1.0);
        assert_eq!(ramp_factor(2.5, 9, Some(0.3)), 1.0);
    }
}
