//! The knee's two locks as explicit state machines, each driven by a small servo with a latency.
//!
//! Flynn et al. §2.2.1 and §2.2.3, Figs 8 and 10:
//! * **WA ratchet** ([`WaRatchet`]): a ratchet and pawl that "lock\[s\] at any angle, effectively
//!   determining the rest position of the WA spring". Locked, it blocks flexion of the WA linkage
//!   (the knee can flex only by compressing the stiff WA spring) and lets extension through: "the
//!   locking mechanism … automatically follow\[s\] the knee during extension", so while locked the
//!   rest angle follows the knee, `rest ← min(rest, θ_k)`. Unlocked, the linkage rotates out of the
//!   way and the WA spring carries no load.
//! * **ET pawl** ([`EtPawl`]): a single-toothed ratchet on the knee axis, locked to the thigh by the
//!   ET pawl, pulls the energy-transfer cable to the heel. "Once the knee flexes past a certain
//!   point, the cable automatically unlocks because the attachment of the cable travels through the
//!   knee joint center and the cable tension pulls the ratchet in the opposite direction": the pawl
//!   releases itself when `θ_k ≥ release_knee_rad`. When it engages it records the knee and ankle
//!   angles (the cable is then just taut; its stretch is measured from there, see
//!   [`crate::springs::EtCable`]). After a self-release the return spring brings the ratchet back
//!   to neutral and the pawl re-seats only on a fresh lock command (the servo must first be
//!   commanded to unlock), so the lock cannot chatter about the release angle.
//!
//! # Servo latency
//! Each lock's pawl is moved by a servo ([`Servo`]): a command that changes the target reaches the
//! pawl `latency_s` later. A new command before the pending one has arrived replaces it and starts
//! the delay again (a servo that reverses mid-travel). The lock models report the **actual** state,
//! which lags the command. Default latency 20 ms (inferred: a hobby servo turns a few tens of
//! degrees in 20–50 ms; the paper gives no figure).
//!
//! Time is an argument (`t_s`, s, non-decreasing); angles in rad (knee flexion, ankle
//! dorsiflexion positive). `step` allocates nothing.

use serde::{Deserialize, Serialize};

/// Default servo latency, s.
pub const DEFAULT_SERVO_LATENCY_S: f64 = 0.020;

/// Why a lock setting was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LockConfigError {
    /// The latency is negative, non-finite or above 1 s.
    #[error("servo latency_s = {value} s is out of range: must be in [0, 1] s")]
    BadLatency { value: f64 },
    /// The release angle is outside (0, π) rad.
    #[error("ET release_knee_rad = {value} rad is out of range: must be in (0, 3.1416) rad")]
    BadReleaseAngle { value: f64 },
}

/// A pawl servo with a pure delay (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    latency_s: f64,
    /// Where the pawl is (true = lock position).
    at_lock: bool,
    /// The latest command and the time it reaches the pawl.
    target: bool,
    arrives_s: f64,
}

impl Servo {
    /// A servo at the unlock position.
    pub fn new(latency_s: f64) -> Result<Self, LockConfigError> {
        if !(0.0..=1.0).contains(&latency_s) {
            return Err(LockConfigError::BadLatency { value: latency_s });
        }
        Ok(Self { latency_s, at_lock: false, target: false, arrives_s: f64::NEG_INFINITY })
    }
    /// The latency, s.
    pub fn latency_s(&self) -> f64 {
        self.latency_s
    }
    /// Feeds the command at `t_s`; returns whether the pawl is at its lock position.
    pub fn step(&mut self, t_s: f64, lock: bool) -> bool {
        if lock != self.target {
            self.target = lock;
            self.arrives_s = t_s + self.latency_s;
        }
        if t_s >= self.arrives_s {
            self.at_lock = self.target;
        }
        self.at_lock
    }
}

/// The WA ratchet's actual state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum WaState {
    /// The linkage is free; the WA spring carries no load.
    Unlocked,
    /// The ratchet holds the linkage; the WA spring's rest angle is `rest_rad`.
    Locked {
        /// Rest angle of the WA spring, rad (knee flexion).
        rest_rad: f64,
    },
}

/// The WA ratchet and pawl (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaRatchet {
    servo: Servo,
    state: WaState,
}

impl WaRatchet {
    /// An unlocked ratchet.
    pub fn new(latency_s: f64) -> Result<Self, LockConfigError> {
        Ok(Self { servo: Servo::new(latency_s)?, state: WaState::Unlocked })
    }
    /// The actual state.
    pub fn state(&self) -> WaState {
        self.state
    }
    /// Advances to `t_s` with the lock command and the knee angle; returns the actual state.
    pub fn step(&mut self, t_s: f64, lock_cmd: bool, knee_rad: f64) -> WaState {
        let engaged = self.servo.step(t_s, lock_cmd);
        self.state = match (engaged, self.state) {
            (false, _) => WaState::Unlocked,
            // A non-finite angle cannot set a rest angle: engage on the next finite one.
            (true, WaState::Unlocked) if knee_rad.is_finite() => {
                WaState::Locked { rest_rad: knee_rad }
            }
            (true, WaState::Unlocked) => WaState::Unlocked,
            (true, WaState::Locked { rest_rad }) => {
                WaState::Locked { rest_rad: rest_rad.min(knee_rad) }
            }
        };
        self.state
    }
}

/// The ET pawl's actual state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum EtState {
    /// The ratchet turns with the shank; the cable is not pulled.
    Unlocked,
    /// The ratchet is held to the thigh; the cable was just taut at these angles.
    Locked {
        /// Knee angle at engagement, rad.
        knee_rad: f64,
        /// Ankle angle at engagement, rad.
        ankle_rad: f64,
    },
}

/// What [`EtPawl::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EtStep {
    /// The actual state after the step.
    pub state: EtState,
    /// The pawl released itself this step (the knee passed the release angle).
    pub self_released: bool,
}

/// The ET pawl (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EtPawl {
    servo: Servo,
    release_knee_rad: f64,
    state: EtState,
    /// Set by a self-release; cleared when the servo reaches its unlock position.
    awaiting_reset: bool,
}

impl EtPawl {
    /// An unlocked pawl that releases itself at knee flexion `release_knee_rad`.
    pub fn new(latency_s: f64, release_knee_rad: f64) -> Result<Self, LockConfigError> {
        if !(release_knee_rad > 0.0 && release_knee_rad < std::f64::consts::PI) {
            return Err(LockConfigError::BadReleaseAngle { value: release_knee_rad });
        }
        Ok(Self {
            servo: Servo::new(latency_s)?,
            release_knee_rad,
            state: EtState::Unlocked,
            awaiting_reset: false,
        })
    }
    /// The actual state.
    pub fn state(&self) -> EtState {
        self.state
    }
    /// The self-release knee angle, rad.
    pub fn release_knee_rad(&self) -> f64 {
        self.release_knee_rad
    }
    /// Advances to `t_s` with the lock command and the joint angles.
    pub fn step(&mut self, t_s: f64, lock_cmd: bool, knee_rad: f64, ankle_rad: f64) -> EtStep {
        let engaged = self.servo.step(t_s, lock_cmd);
        if !engaged {
            self.awaiting_reset = false;
        }
        let past_release = !(knee_rad < self.release_knee_rad);
        let mut self_released = false;
        self.state = match self.state {
            EtState::Locked { .. } if !engaged => EtState::Unlocked,
            EtState::Locked { .. } if past_release => {
                self_released = true;
                self.awaiting_reset = true;
                EtState::Unlocked
            }
            s @ EtState::Locked { .. } => s,
            EtState::Unlocked
                if engaged && !past_release && !self.awaiting_reset && ankle_rad.is_finite() =>
            {
                EtState::Locked { knee_rad, ankle_rad }
            }
            EtState::Unlocked => EtState::Unlocked,
        };
        EtStep { state: self.state, self_released }
    }
}

/// The actual state of both locks: the lock input of the knee torque (Eq. 5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LockState {
    /// WA ratchet.
    pub wa: WaState,
    /// ET pawl.
    pub et: EtState,
}

impl Default for LockState {
    fn default() -> Self {
        Self { wa: WaState::Unlocked, et: EtState::Unlocked }
    }
}

/// Both locks stepped together.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeLocks {
    /// WA ratchet.
    pub wa: WaRatchet,
    /// ET pawl.
    pub et: EtPawl,
}

impl KneeLocks {
    /// Both locks unlocked, with one servo latency for both.
    pub fn new(latency_s: f64, release_knee_rad: f64) -> Result<Self, LockConfigError> {
        Ok(Self { wa: WaRatchet::new(latency_s)?, et: EtPawl::new(latency_s, release_knee_rad)? })
    }
    /// Advances both locks; returns the actual state and whether the ET pawl self-released.
    pub fn step(
        &mut self,
        t_s: f64,
        wa_cmd: bool,
        et_cmd: bool,
        knee_rad: f64,
        ankle_rad: f64,
    ) -> (LockState, bool) {
        let wa = self.wa.step(t_s, wa_cmd, knee_rad);
        let et = self.et.step(t_s, et_cmd, knee_rad, ankle_rad);
        (LockState { wa, et: et.state }, et.self_released)
    }
    /// The actual state.
    pub fn state(&self) -> LockState {
        LockState { wa: self.wa.state(), et: self.et.state() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servo_delivers_a_command_after_its_latency_and_restarts_on_reversal() {
        let mut s = Servo::new(0.02).unwrap();
        assert!(!s.step(0.0, true));
        assert!(!s.step(0.019, true));
        assert!(s.step(0.020, true));
        // Unlock at 0.03, relock at 0.04 before the unlock arrived (0.05): the pawl stays locked.
        assert!(s.step(0.030, false));
        assert!(s.step(0.040, true));
        assert!(s.step(0.060, true));
        assert!(Servo::new(-0.1).unwrap_err().to_string().contains("latency_s = -0.1"));
    }

    #[test]
    fn ratchet_locks_at_the_current_angle_after_the_latency() {
        let mut r = WaRatchet::new(0.02).unwrap();
        assert_eq!(r.step(0.0, true, 0.10), WaState::Unlocked);
        assert_eq!(r.step(0.02, true, 0.12), WaState::Locked { rest_rad: 0.12 });
    }

    #[test]
    fn ratchet_follows_extension_and_blocks_flexion() {
        let mut r = WaRatchet::new(0.0).unwrap();
        r.step(0.0, true, 0.30);
        // Extension 0.30 → 0.05: the pawl follows, rest = knee angle.
        for (k, th) in [0.25, 0.15, 0.05].iter().enumerate() {
            assert_eq!(
                r.step(0.001 * (k + 1) as f64, true, *th),
                WaState::Locked { rest_rad: *th }
            );
        }
        // Flexion back to 0.20: the rest stays at the most extended angle, 0.05.
        assert_eq!(r.step(0.01, true, 0.20), WaState::Locked { rest_rad: 0.05 });
        assert_eq!(r.step(0.02, false, 0.20), WaState::Unlocked);
    }

    #[test]
    fn et_pawl_releases_itself_past_the_release_angle_and_needs_a_fresh_command() {
        let mut p = EtPawl::new(0.0, 0.7).unwrap();
        let s = p.step(0.0, true, 0.1, 0.15);
        assert_eq!(s.state, EtState::Locked { knee_rad: 0.1, ankle_rad: 0.15 });
        assert!(!p.step(0.1, true, 0.69, -0.1).self_released);
        let s = p.step(0.2, true, 0.70, -0.2);
        assert!(s.self_released && s.state == EtState::Unlocked);
        // Knee back below the release angle with the lock still commanded: no re-engagement.
        assert_eq!(p.step(0.3, true, 0.2, 0.0).state, EtState::Unlocked);
        p.step(0.4, false, 0.2, 0.0);
        assert_eq!(
            p.step(0.5, true, 0.2, 0.0).state,
            EtState::Locked { knee_rad: 0.2, ankle_rad: 0.0 }
        );
    }

    #[test]
    fn et_pawl_cannot_engage_past_the_release_angle() {
        let mut p = EtPawl::new(0.0, 0.7).unwrap();
        assert_eq!(p.step(0.0, true, 0.8, 0.0).state, EtState::Unlocked);
        assert!(EtPawl::new(0.0, 0.0).unwrap_err().to_string().contains("release_knee_rad = 0"));
    }
}
