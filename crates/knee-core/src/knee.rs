//! The total knee torque (Flynn et al. Eq. 5) and the ankle torque of the ET cable.
//!
//! `T_k(WA_Lock, ET_Lock, θ_k) = T_WA(WA_Lock, θ_k) + T_BL(θ_k) + T_ET(ET_Lock, θ_k)` (Eq. 5),
//! where, with the elements of [`crate::springs`] and the lock states of [`crate::locks`]:
//! * `T_WA = k_WA r_WA² max(θ_k − θ_r, 0)` when the WA ratchet is locked with rest angle `θ_r`,
//!   else 0;
//! * `T_BL = F_BL(θ_k) dL/dθ_k` always;
//! * `T_ET = F h_k(θ_k)` with `F = k_c max(ℓ(θ_k, θ_a) − ℓ(θ_lock), 0)` when the ET pawl is
//!   locked and the knee is short of the release angle, else 0.
//!
//! The ET term depends on the ankle angle too (the cable couples the joints, §2.2.3): Eq. 5
//! writes only `θ_k` because the paper's quasi-static analysis takes the ankle from the gait
//! data. The same tension gives the ankle torque `T_a,ET = −F h_a(θ_a)` (plantarflexing), "which is
//! equal to the reduction of torque of the ankle actuator".
//!
//! Units N·m (extension-promoting positive at the knee, dorsiflexion-positive at the ankle), N, J.
//! [`Knee::torque`] allocates nothing.

use crate::locks::{
    DEFAULT_SERVO_LATENCY_S, EtState, KneeLocks, LockConfigError, LockState, WaState,
};
use crate::springs::{BaselineSpring, CableState, EtCable, SpringError, WaSpring};
use serde::{Deserialize, Serialize};

/// The knee's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KneeConfig {
    /// Baseline spring (default: [`BaselineSpring::default`], 10 N/mm).
    pub baseline: BaselineSpring,
    /// Weight-acceptance spring (default: 160 N·m/rad).
    pub wa: WaSpring,
    /// Energy-transfer cable (default: [`EtCable::default`]).
    pub et: EtCable,
    /// Lock servos' latency, s (default: `0.020` s).
    #[serde(default = "default_latency")]
    pub servo_latency_s: f64,
}

fn default_latency() -> f64 {
    DEFAULT_SERVO_LATENCY_S
}

impl Default for KneeConfig {
    fn default() -> Self {
        Self {
            baseline: BaselineSpring::default(),
            wa: WaSpring::default(),
            et: EtCable::default(),
            servo_latency_s: DEFAULT_SERVO_LATENCY_S,
        }
    }
}

/// Why a knee configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KneeConfigError {
    /// A spring parameter is out of range.
    #[error("knee config: {0}")]
    Spring(#[from] SpringError),
    /// A lock parameter is out of range.
    #[error("knee config: {0}")]
    Lock(#[from] LockConfigError),
}

/// Eq. 5 term by term, and what the cable does at the ankle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KneeTorque {
    /// `T_k`, N·m (extension-promoting positive).
    pub total_nm: f64,
    /// `T_WA`, N·m.
    pub wa_nm: f64,
    /// `T_BL`, N·m.
    pub bl_nm: f64,
    /// `T_ET`, N·m.
    pub et_nm: f64,
    /// Ankle torque of the ET cable, N·m (dorsiflexion-positive; ≤ 0).
    pub ankle_et_nm: f64,
    /// Cable tension, N.
    pub cable_force_n: f64,
    /// Energy in the WA spring, J.
    pub wa_energy_j: f64,
    /// Energy in the BL spring, J.
    pub bl_energy_j: f64,
    /// Energy in the cable, J.
    pub cable_energy_j: f64,
}

/// The passive knee: validated parameters (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Knee {
    config: KneeConfig,
}

impl Knee {
    /// A knee from validated parameters.
    pub fn new(config: KneeConfig) -> Result<Self, KneeConfigError> {
        config.baseline.validate()?;
        config.wa.validate()?;
        config.et.validate()?;
        // The servo and the pawl check their own ranges.
        KneeLocks::new(config.servo_latency_s, config.et.release_knee_rad)?;
        Ok(Self { config })
    }
    /// The parameters.
    pub fn config(&self) -> &KneeConfig {
        &self.config
    }
    /// Fresh, unlocked lock models with this knee's latency and release angle.
    pub fn locks(&self) -> KneeLocks {
        KneeLocks::new(self.config.servo_latency_s, self.config.et.release_knee_rad)
            .expect("validated in Knee::new")
    }
    /// The cable for the ET state at `(knee_rad, ankle_rad)`.
    pub fn cable(&self, knee_rad: f64, ankle_rad: f64, et: EtState) -> CableState {
        match et {
            EtState::Unlocked => CableState::default(),
            EtState::Locked { knee_rad: lk, ankle_rad: la } => {
                self.config.et.state(knee_rad, ankle_rad, lk, la)
            }
        }
    }
    /// Eq. 5 at one state.
    pub fn torque(&self, knee_rad: f64, ankle_rad: f64, locks: &LockState) -> KneeTorque {
        let c = &self.config;
        let (wa_nm, wa_energy_j) = match locks.wa {
            WaState::Unlocked => (0.0, 0.0),
            WaState::Locked { rest_rad } => {
                (c.wa.torque_nm(knee_rad, rest_rad), c.wa.energy_j(knee_rad, rest_rad))
            }
        };
        let bl_nm = c.baseline.torque_nm(knee_rad);
        let cable = self.cable(knee_rad, ankle_rad, locks.et);
        KneeTorque {
            total_nm: wa_nm + bl_nm + cable.knee_torque_nm,
            wa_nm,
            bl_nm,
            et_nm: cable.knee_torque_nm,
            ankle_et_nm: cable.ankle_torque_nm,
            cable_force_n: cable.force_n,
            wa_energy_j,
            bl_energy_j: c.baseline.energy_j(knee_rad),
            cable_energy_j: cable.energy_j,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq5_with_both_locks_open_is_the_baseline_spring_alone() {
        let k = Knee::default();
        let t = k.torque(0.3, 0.1, &LockState::default());
        let bl = BaselineSpring::default().torque_nm(0.3);
        assert_eq!((t.total_nm, t.wa_nm, t.et_nm, t.ankle_et_nm), (bl, 0.0, 0.0, 0.0));
    }

    #[test]
    fn eq5_with_wa_locked_adds_160nm_per_rad_beyond_the_rest_angle() {
        // By hand: k_WA r² = 40000 · 0.0632² = 159.77 N·m/rad; 0.2 rad past rest → 31.95 N·m.
        let k = Knee::default();
        let locks = LockState { wa: WaState::Locked { rest_rad: 0.1 }, et: EtState::Unlocked };
        let t = k.torque(0.3, 0.0, &locks);
        assert!((t.wa_nm - 40_000.0 * 0.0632 * 0.0632 * 0.2).abs() < 1e-9);
        assert!((t.total_nm - (t.wa_nm + BaselineSpring::default().torque_nm(0.3))).abs() < 1e-12);
        // At or below the rest angle the WA spring is unloaded.
        assert_eq!(k.torque(0.05, 0.0, &locks).wa_nm, 0.0);
    }

    #[test]
    fn eq5_with_et_locked_matches_a_hand_computed_cable_state() {
        // Locked at θ_k = 0.15, θ_a = 0.15; now θ_k = 0.45, θ_a = 0.05. By hand with ψ = 60°,
        // β₀ = 120°, r_k = 0.05, r_a = 0.0355:
        // ℓ = 0.05 cos(ψ − θ_k) − 0.0355 cos(β₀ + θ_a)
        let (psi, b0) = (60f64.to_radians(), 120f64.to_radians());
        let l = |k: f64, a: f64| 0.05 * (psi - k).cos() - 0.0355 * (b0 + a).cos();
        let stretch = l(0.45, 0.05) - l(0.15, 0.15);
        assert!(stretch > 0.0);
        let f = 200_000.0 * stretch;
        let knee = Knee::default();
        let locks = LockState {
            wa: WaState::Unlocked,
            et: EtState::Locked { knee_rad: 0.15, ankle_rad: 0.15 },
        };
        let t = knee.torque(0.45, 0.05, &locks);
        assert!((t.cable_force_n - f).abs() < 1e-9 * f);
        assert!((t.et_nm - f * 0.05 * (psi - 0.45).sin()).abs() < 1e-9);
        assert!((t.ankle_et_nm + f * 0.0355 * (b0 + 0.05).sin()).abs() < 1e-9);
        assert!((t.total_nm - t.bl_nm - t.et_nm).abs() < 1e-12);
    }

    #[test]
    fn a_toml_config_takes_defaults_for_missing_keys_and_rejects_unknown_ones() {
        let c: KneeConfig =
            toml::from_str("servo_latency_s = 0.03\n[baseline]\nstiffness_n_per_m = 5000.0\n")
                .unwrap();
        assert_eq!(c.baseline, BaselineSpring::trial_5n_per_mm());
        assert_eq!(
            (c.servo_latency_s, c.wa, c.et),
            (0.03, WaSpring::default(), EtCable::default())
        );
        let back: KneeConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        let e = toml::from_str::<KneeConfig>("[et]\nrelease_deg = 40\n").unwrap_err().to_string();
        assert!(e.contains("unknown field `release_deg`"), "{e}");
        let t: crate::state_machine::Tunables =
            toml::from_str("cop_threshold_m = 0.15\n[contact]\non_n = 50.0\n").unwrap();
        assert_eq!((t.cop_threshold_m, t.contact.on_n, t.contact.off_n), (0.15, 50.0, 20.0));
    }

    #[test]
    fn a_bad_config_is_refused_with_the_field() {
        let c = KneeConfig { servo_latency_s: 2.0, ..Default::default() };
        assert!(KneeConfig::default().servo_latency_s == 0.020);
        assert!(Knee::new(c).unwrap_err().to_string().contains("latency_s = 2"));
        let mut c = KneeConfig::default();
        c.et.heel_lever_m = 0.0;
        assert!(Knee::new(c).unwrap_err().to_string().contains("et.heel_lever_m = 0"));
    }
}
