//! The safety supervisor: per-cycle sensor checks, the latched safe state and its clear rules.
//!
//! Each cycle [`Supervisor::check`] looks at the newest sensor frame and returns the fault bits
//! ([`ankle_msgs::fault`]) it raises:
//! * **stale**: no new `seq` within `stale_cycles` control cycles (a dead or frozen publisher);
//! * **non-finite**: a NaN or ±∞ in any float field (insole channels included);
//! * **out of range**: a value outside its configured range;
//! * **sequence / time backwards**: a `seq` lower than the last one, or a new frame whose sample
//!   time is earlier than the last one's;
//! * **driver fault**: any bit in `driver_fault_bits`;
//! * **protocol mismatch**: another `protocol_version`.
//!
//! The controller adds **unreachable torque** (a demand beyond the actuator's reach for longer than
//! `unreachable_cycles`). [`Supervisor::latch`] ORs the safety bits into the latched set; while
//! anything is latched the command is the safe state: motor held (velocity set-point 0, the drive
//! holds position) and the locks in the configured safe configuration. Latched faults clear only by
//! the configured rule: `never` (restart), or `auto` after `clear_after_healthy_ms` without any
//! new fault, at most `max_auto_clears` times.
//!
//! Until the first frame arrives nothing is stale: the daemon is `STARTING` with the motor held.

use crate::config::Config;
use ankle_msgs::{PROTOCOL_VERSION, SensorFrame, fault};

/// Sensor ranges in SI units (from `[safety]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorLimits {
    pub ankle_rad: (f64, f64),
    pub knee_rad: (f64, f64),
    /// Moment-arm deflection range α = φ − θ (from `[limits]`), widened by 10° for the check.
    pub alpha_rad: (f64, f64),
    pub spring_force_max_n: f64,
    pub pretension_max_m: f64,
    pub motor_velocity_max_rad_s: f64,
    pub motor_current_max_a: f64,
    pub temperature_max_c: f64,
    pub insole_channel_max_n: f64,
}

/// How latched faults clear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClearRule {
    /// Only a restart clears.
    Never,
    /// After this long without a new fault, at most `max` times.
    Auto { healthy_ns: u64, max: u32 },
}

/// The supervisor's state.
#[derive(Debug, Clone)]
pub struct Supervisor {
    limits: SensorLimits,
    stale_cycles: u32,
    clear: ClearRule,
    last_seq: u64,
    last_t_ns: u64,
    cycles_without_new: u32,
    latched: u32,
    last_fault_ns: u64,
    auto_clears: u32,
}

impl Supervisor {
    /// From a validated configuration.
    pub fn new(cfg: &Config) -> Self {
        let s = &cfg.safety;
        let r = f64::to_radians;
        let widen = r(10.0);
        Self {
            limits: SensorLimits {
                ankle_rad: (r(s.ankle_angle_min_deg), r(s.ankle_angle_max_deg)),
                knee_rad: (r(s.knee_angle_min_deg), r(s.knee_angle_max_deg)),
                alpha_rad: (
                    r(cfg.limits.alpha_min_deg) - widen,
                    r(cfg.limits.alpha_max_deg) + widen,
                ),
                spring_force_max_n: s.spring_force_max_n,
                pretension_max_m: 0.05,
                motor_velocity_max_rad_s: s.motor_velocity_max_rad_s,
                motor_current_max_a: s.motor_current_max_a,
                temperature_max_c: s.temperature_max_c,
                insole_channel_max_n: s.insole_channel_max_n,
            },
            stale_cycles: s.stale_cycles,
            clear: if s.clear == "auto" {
                ClearRule::Auto {
                    healthy_ns: (s.clear_after_healthy_ms * 1e6) as u64,
                    max: s.max_auto_clears,
                }
            } else {
                ClearRule::Never
            },
            last_seq: 0,
            last_t_ns: 0,
            cycles_without_new: 0,
            latched: 0,
            last_fault_ns: 0,
            auto_clears: 0,
        }
    }

    /// The sensor ranges in use.
    pub fn limits(&self) -> &SensorLimits {
        &self.limits
    }

    /// Whether any frame has been seen.
    pub fn started(&self) -> bool {
        self.last_seq != 0
    }

    /// The latched bits (0 = not in the safe state).
    pub fn latched(&self) -> u32 {
        self.latched
    }

    /// Checks the newest frame `s` at control time `t_ns`; returns the fault bits it raises.
    /// A frame with `seq == 0` means "nothing received yet".
    pub fn check(&mut self, s: &SensorFrame) -> u32 {
        if s.seq == 0 && self.last_seq == 0 {
            return 0;
        }
        let mut bits = 0;
        if s.protocol_version != PROTOCOL_VERSION {
            bits |= fault::PROTOCOL_MISMATCH;
        }
        if s.seq == self.last_seq {
            self.cycles_without_new = self.cycles_without_new.saturating_add(1);
            if self.cycles_without_new >= self.stale_cycles {
                bits |= fault::STALE_SENSOR;
            }
        } else if s.seq < self.last_seq {
            bits |= fault::SEQUENCE_BACKWARDS;
        } else {
            if s.t_sample_ns < self.last_t_ns {
                bits |= fault::TIME_BACKWARDS;
            }
            self.cycles_without_new = 0;
            self.last_seq = s.seq;
            self.last_t_ns = s.t_sample_ns;
        }
        bits |= value_faults(s, &self.limits);
        if s.driver_fault_bits != 0 {
            bits |= fault::DRIVER_FAULT;
        }
        bits
    }

    /// Latches the safety bits of `bits` at time `t_ns` and applies the clear rule; returns the
    /// latched set.
    pub fn latch(&mut self, t_ns: u64, bits: u32) -> u32 {
        let safety = bits & fault::SAFETY_MASK;
        if safety != 0 {
            self.latched |= safety;
            self.last_fault_ns = t_ns;
        } else if self.latched != 0
            && let ClearRule::Auto { healthy_ns, max } = self.clear
            && self.auto_clears < max
            && t_ns.saturating_sub(self.last_fault_ns) >= healthy_ns
        {
            self.latched = 0;
            self.auto_clears += 1;
        }
        self.latched
    }

    /// Latches `bits` regardless of the frame (used for the second SIGTERM).
    pub fn force(&mut self, t_ns: u64, bits: u32) {
        self.latched |= bits;
        self.last_fault_ns = t_ns;
    }
}

fn out(v: f64, (lo, hi): (f64, f64)) -> bool {
    !(v >= lo && v <= hi)
}

/// The first field of `s` that is non-finite or out of range, for logs ("which value").
pub fn first_bad_field(s: &SensorFrame, l: &SensorLimits) -> Option<&'static str> {
    let alpha = s.moment_arm_angle_rad - s.ankle_angle_rad;
    let checks: [(&'static str, f64, (f64, f64)); 9] = [
        ("ankle_angle_rad", s.ankle_angle_rad, l.ankle_rad),
        ("knee_angle_rad", s.knee_angle_rad, l.knee_rad),
        ("moment_arm_angle_rad - ankle_angle_rad", alpha, l.alpha_rad),
        ("spring_force_n", s.spring_force_n, (-0.1 * l.spring_force_max_n, l.spring_force_max_n)),
        ("pretension_m", s.pretension_m, (-0.001, l.pretension_max_m)),
        (
            "motor_velocity_rad_s",
            s.motor_velocity_rad_s,
            (-l.motor_velocity_max_rad_s, l.motor_velocity_max_rad_s),
        ),
        ("motor_current_a", s.motor_current_a, (-l.motor_current_max_a, l.motor_current_max_a)),
        ("motor_temp_c", s.motor_temp_c, (-50.0, l.temperature_max_c)),
        ("driver_temp_c", s.driver_temp_c, (-50.0, l.temperature_max_c)),
    ];
    for (name, v, r) in checks {
        if out(v, r) {
            return Some(name);
        }
    }
    let m = l.insole_channel_max_n;
    if s.insole_prosthesis_n.iter().any(|v| !(v.abs() as f64 <= m)) {
        return Some("insole_prosthesis_n");
    }
    if s.insole_sound_n.iter().any(|v| !(v.abs() as f64 <= m)) {
        return Some("insole_sound_n");
    }
    None
}

/// The non-finite and out-of-range bits of one frame.
pub fn value_faults(s: &SensorFrame, l: &SensorLimits) -> u32 {
    let scalars = [
        s.ankle_angle_rad,
        s.moment_arm_angle_rad,
        s.knee_angle_rad,
        s.spring_force_n,
        s.pretension_m,
        s.motor_velocity_rad_s,
        s.motor_current_a,
        s.motor_temp_c,
        s.driver_temp_c,
    ];
    let mut finite = scalars.iter().all(|v| v.is_finite());
    let mut insole_ok = true;
    for v in s.insole_prosthesis_n.iter().chain(s.insole_sound_n.iter()) {
        finite &= v.is_finite();
        insole_ok &=
            (*v as f64) >= -l.insole_channel_max_n && (*v as f64) <= l.insole_channel_max_n;
    }
    if !finite {
        return fault::NON_FINITE;
    }
    let alpha = s.moment_arm_angle_rad - s.ankle_angle_rad;
    let bad = out(s.ankle_angle_rad, l.ankle_rad)
        || out(s.knee_angle_rad, l.knee_rad)
        || out(alpha, l.alpha_rad)
        || out(s.spring_force_n, (-0.1 * l.spring_force_max_n, l.spring_force_max_n))
        || out(s.pretension_m, (-0.001, l.pretension_max_m))
        || s.motor_velocity_rad_s.abs() > l.motor_velocity_max_rad_s
        || s.motor_current_a.abs() > l.motor_current_max_a
        || s.motor_temp_c > l.temperature_max_c
        || s.driver_temp_c > l.temperature_max_c
        || !insole_ok;
    if bad { fault::OUT_OF_RANGE } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(seq: u64, t: u64) -> SensorFrame {
        SensorFrame {
            seq,
            t_sample_ns: t,
            motor_temp_c: 30.0,
            driver_temp_c: 30.0,
            ..Default::default()
        }
    }

    fn sup() -> Supervisor {
        Supervisor::new(&Config::default_config())
    }

    #[test]
    fn nothing_is_stale_before_the_first_frame() {
        let mut s = sup();
        for _ in 0..100 {
            assert_eq!(s.check(&SensorFrame::default()), 0);
        }
        assert!(!s.started());
    }

    #[test]
    fn a_repeated_sequence_is_stale_after_exactly_stale_cycles() {
        let mut s = sup();
        let n = Config::default_config().safety.stale_cycles;
        let f = frame(1, 1000);
        assert_eq!(s.check(&f), 0);
        for k in 1..n {
            assert_eq!(s.check(&f), 0, "cycle {k} without a new frame is still fresh");
        }
        assert_eq!(s.check(&f), fault::STALE_SENSOR);
        assert_eq!(s.check(&frame(2, 2000)), 0, "a new frame is fresh again");
    }

    #[test]
    fn backwards_sequence_and_time_are_faults() {
        let mut s = sup();
        s.check(&frame(10, 10_000));
        assert_eq!(s.check(&frame(9, 11_000)), fault::SEQUENCE_BACKWARDS);
        assert_eq!(s.check(&frame(11, 9_000)), fault::TIME_BACKWARDS);
    }

    #[test]
    fn nan_anywhere_and_out_of_range_values_are_caught() {
        let mut s = sup();
        let mut f = frame(1, 1);
        f.insole_sound_n[17] = f32::NAN;
        assert_eq!(s.check(&f), fault::NON_FINITE);
        let mut f = frame(2, 2);
        f.knee_angle_rad = 3.0; // 172° > 130°
        assert_eq!(s.check(&f), fault::OUT_OF_RANGE);
        let mut f = frame(3, 3);
        f.driver_fault_bits = ankle_msgs::driver_fault::OVERCURRENT;
        assert_eq!(s.check(&f), fault::DRIVER_FAULT);
    }

    #[test]
    fn latched_faults_stay_under_never_and_clear_under_auto_after_the_healthy_time() {
        let never = Config::from_toml_str("[safety]\nclear = \"never\"\n").unwrap();
        let mut s = Supervisor::new(&never);
        assert_eq!(s.latch(0, fault::STALE_SENSOR), fault::STALE_SENSOR);
        assert_eq!(s.latch(10_000_000_000, 0), fault::STALE_SENSOR, "never clears");
        assert_eq!(s.latch(0, fault::LIMITED), fault::STALE_SENSOR, "LIMITED is not latched");

        let cfg = Config::from_toml_str(
            "[safety]\nclear = \"auto\"\nclear_after_healthy_ms = 100.0\nmax_auto_clears = 1\n",
        )
        .unwrap();
        let mut s = Supervisor::new(&cfg);
        s.latch(0, fault::NON_FINITE);
        assert_eq!(s.latch(99_000_000, 0), fault::NON_FINITE);
        assert_eq!(s.latch(100_000_000, 0), 0, "cleared after 100 ms healthy");
        s.latch(200_000_000, fault::NON_FINITE);
        assert_eq!(s.latch(10_000_000_000, 0), fault::NON_FINITE, "max_auto_clears = 1 used up");
    }
}
