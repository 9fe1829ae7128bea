//! Static bench test of a cam spring (Realmuto, Klute & Devasia 2015, §5).
//!
//! # Fixture and equations
//! A materials-testing machine presses a cylinder of radius `R` down by `Δy` on an arm fixed to
//! the foot, rotating the ankle about its joint centre O; a 6-axis load cell gives the reaction
//! forces `F_x` (horizontal) and `F_z` (vertical) (paper Fig 15). `x0`, `y0` are the initial
//! horizontal and vertical distances from O to the cylinder centre. Units: m, N, rad, N·m.
//! * ankle angle (Eqs 33–34): `h = √((y0 − Δy)² + x0²)`, `α = asin(x0/h)`, `β = asin(y0/h)`,
//!   `θ̂ = α + β − π/2` (so θ̂ = 0 at Δy = 0 and grows with Δy). The record is outside the
//!   geometry, and rejected, where `y0/h > 1` or `Δy ≥ y0`.
//! * contact-point distances (Eq 32): `x̄ = x0 − R sin θ̂`, `ȳ = y0 − Δy − R(1 − cos θ̂)`. The text
//!   calls R the cylinder's "diameter"; Eq 32 uses it as a radius, and so does this module.
//! * cam torque (Eq 31): `T̂_c = −ȳ F_x − x̄ F_z` (Eq 31 prints F_y for the vertical force; Fig 15
//!   labels it F_z).
//! * max error against the design (Eq 35): `%E_max = 100 · max|T_p*(θ̂) − T̂_c| / max|T_p*(θ̂)|`,
//!   with `T_p* = −Σ k_i θ̂^i` at the measured angles.
//! * shim correction (Eqs 36–39): with a shim `s̄` under the follower spring and the measured rate
//!   `k̃_c`, `T̃_c(θ; s̄) = −k̃_c (s(θ) + s̄) s′(θ)`, `s`, `s′` from the cam design. Both fits are
//!   linear least squares in `s̄` and are solved in closed form: with `b_i = k̃_c s′_i`,
//!   `s̄ = −Σ (y_i + k̃_c s_i s′_i) b_i / Σ b_i²`, where `y_i = T̂_c[i]` gives `s̄₁` (Eq 37, the
//!   device's preload error) and `y_i = T_p*[i]` gives `s̄₂` (Eq 38, the preload the design needs
//!   with the measured rate); the correcting shim is `s̄* = s̄₂ − s̄₁` (Eq 39).
//!
//! The paper's measured records (Fig 16, %E_max = 33.8 % before and 9.9 % after a 3 mm shim) are
//! not published as data, so the tests check these functions on synthetic records made from known
//! torques and shims, and against hand values, not against the paper's figures.

use crate::cam::{Cam, CamError};
use crate::spring::ParallelSpring;

/// Why a bench analysis failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BenchError {
    /// A fixture dimension or rate is out of range.
    #[error("bench parameter `{field}` = {value} is out of range: {limit}")]
    BadParameter { field: &'static str, value: f64, limit: &'static str },
    /// A record array differs in length from the first one.
    #[error("bench record `{field}` has {got} samples but `{reference}` has {expected}")]
    LengthMismatch { field: &'static str, got: usize, reference: &'static str, expected: usize },
    /// No samples.
    #[error("bench records are empty")]
    Empty,
    /// A sample is NaN or infinite.
    #[error("bench record `{field}`[{index}] is {value}; every sample must be finite")]
    NotFinite { field: &'static str, index: usize, value: f64 },
    /// Δy is beyond what the fixture geometry allows.
    #[error(
        "bench record delta_y[{index}] = {value} m is beyond the fixture geometry (x0 = {x0} m, y0 = {y0} m): Δy must stay below {max} m"
    )]
    BeyondGeometry { index: usize, value: f64, x0: f64, y0: f64, max: f64 },
    /// The design torque is zero at every measured angle, so Eq 35 has no scale.
    #[error("the design torque is zero at every measured angle; %E_max (Eq 35) is undefined")]
    ZeroDesignTorque,
    /// `s′ = 0` at every angle: the shim has no effect on the torque and cannot be fitted.
    #[error("s′ is zero at every measured angle; the shim (Eqs 37–38) is not determined")]
    ShimUndetermined,
    /// The cam cannot be evaluated at a measured angle.
    #[error("cam at the measured angles: {0}")]
    Cam(#[from] CamError),
}

/// The static-test fixture (Fig 15b), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixture {
    /// Initial horizontal distance from the ankle joint centre to the cylinder centre, m (> 0).
    pub x0_m: f64,
    /// Initial vertical distance from the ankle joint centre to the cylinder centre, m (> 0).
    pub y0_m: f64,
    /// Cylinder radius R, m (≥ 0).
    pub cylinder_radius_m: f64,
}

impl Fixture {
    fn validate(&self) -> Result<(), BenchError> {
        for (field, v) in [("x0_m", self.x0_m), ("y0_m", self.y0_m)] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(BenchError::BadParameter {
                    field,
                    value: v,
                    limit: "must be positive and finite",
                });
            }
        }
        let r = self.cylinder_radius_m;
        if !(r >= 0.0 && r.is_finite()) {
            return Err(BenchError::BadParameter {
                field: "cylinder_radius_m",
                value: r,
                limit: "must be ≥ 0 and finite",
            });
        }
        Ok(())
    }

    /// Largest Δy the geometry allows (m): where `y0/h` reaches 1, or `y0` if that never happens.
    pub fn max_delta_y_m(&self) -> f64 {
        let (x0, y0) = (self.x0_m, self.y0_m);
        if x0 < y0 { y0 - (y0 * y0 - x0 * x0).sqrt() } else { y0 }
    }

    /// Ankle angle θ̂ (rad) for an imposed displacement Δy (m), Eqs 33–34; `None` beyond the
    /// geometry.
    pub fn angle_rad(&self, delta_y_m: f64) -> Option<f64> {
        let inside = if self.x0_m < self.y0_m {
            delta_y_m <= self.max_delta_y_m()
        } else {
            delta_y_m < self.y0_m
        };
        if !inside {
            return None;
        }
        let h = ((self.y0_m - delta_y_m).powi(2) + self.x0_m * self.x0_m).sqrt();
        let (sa, sb) = ((self.x0_m / h).min(1.0), (self.y0_m / h).min(1.0));
        Some(sa.asin() + sb.asin() - std::f64::consts::FRAC_PI_2)
    }

    /// Cam torque T̂_c (N·m) from the forces at angle θ̂ and displacement Δy (Eqs 31–32).
    pub fn torque_nm(&self, theta_rad: f64, delta_y_m: f64, force_x_n: f64, force_z_n: f64) -> f64 {
        let r = self.cylinder_radius_m;
        let xb = self.x0_m - r * theta_rad.sin();
        let yb = self.y0_m - delta_y_m - r * (1.0 - theta_rad.cos());
        -yb * force_x_n - xb * force_z_n
    }
}

/// The measured elastic response against the design.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BenchAnalysis {
    /// θ̂ per record, rad (Eq 33).
    pub theta_rad: Vec<f64>,
    /// T̂_c per record, N·m (Eq 31).
    pub torque_nm: Vec<f64>,
    /// T_p*(θ̂) per record, N·m.
    pub design_torque_nm: Vec<f64>,
    /// %E_max (Eq 35), percent.
    pub max_error_pct: f64,
}

fn finite(field: &'static str, v: &[f64]) -> Result<(), BenchError> {
    if let Some((index, &value)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(BenchError::NotFinite { field, index, value });
    }
    Ok(())
}

fn same_len(
    reference: &'static str,
    n: usize,
    fields: &[(&'static str, &[f64])],
) -> Result<(), BenchError> {
    if n == 0 {
        return Err(BenchError::Empty);
    }
    for &(field, v) in fields {
        if v.len() != n {
            return Err(BenchError::LengthMismatch { field, got: v.len(), reference, expected: n });
        }
    }
    Ok(())
}

/// Angle, torque and %E_max from the records (Eqs 31–35) against `design`.
pub fn bench_analysis(
    delta_y_m: &[f64],
    force_x_n: &[f64],
    force_z_n: &[f64],
    fixture: Fixture,
    design: &ParallelSpring,
) -> Result<BenchAnalysis, BenchError> {
    fixture.validate()?;
    let n = delta_y_m.len();
    same_len("delta_y", n, &[("force_x", force_x_n), ("force_z", force_z_n)])?;
    finite("delta_y", delta_y_m)?;
    finite("force_x", force_x_n)?;
    finite("force_z", force_z_n)?;
    let mut theta = Vec::with_capacity(n);
    let mut torque = Vec::with_capacity(n);
    let mut design_t = Vec::with_capacity(n);
    let (mut err, mut scale) = (0.0_f64, 0.0_f64);
    for i in 0..n {
        let dy = delta_y_m[i];
        let th = fixture.angle_rad(dy).ok_or(BenchError::BeyondGeometry {
            index: i,
            value: dy,
            x0: fixture.x0_m,
            y0: fixture.y0_m,
            max: fixture.max_delta_y_m(),
        })?;
        let t = fixture.torque_nm(th, dy, force_x_n[i], force_z_n[i]);
        let td = design.torque_nm(th);
        err = err.max((td - t).abs());
        scale = scale.max(td.abs());
        theta.push(th);
        torque.push(t);
        design_t.push(td);
    }
    if !(scale > 0.0) {
        return Err(BenchError::ZeroDesignTorque);
    }
    Ok(BenchAnalysis {
        theta_rad: theta,
        torque_nm: torque,
        design_torque_nm: design_t,
        max_error_pct: 100.0 * err / scale,
    })
}

/// The shims of Eqs 37–39, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShimCorrection {
    /// s̄₁: the device's inherent preload error (Eq 37).
    pub measured_shim_m: f64,
    /// s̄₂: the preload that makes the measured rate reproduce the design (Eq 38).
    pub design_shim_m: f64,
    /// s̄* = s̄₂ − s̄₁: the shim to add (Eq 39).
    pub correction_m: f64,
}

/// Least-squares shims (Eqs 36–39) from measured angles and torques, the cam design (its `s`, `s′`
/// and its spring as `T_p*`) and the measured follower rate `k̃_c` (N/m).
pub fn shim_correction(
    theta_rad: &[f64],
    measured_torque_nm: &[f64],
    cam: &Cam,
    measured_rate_n_per_m: f64,
) -> Result<ShimCorrection, BenchError> {
    let n = theta_rad.len();
    same_len("theta", n, &[("measured_torque", measured_torque_nm)])?;
    finite("theta", theta_rad)?;
    finite("measured_torque", measured_torque_nm)?;
    let k = measured_rate_n_per_m;
    if !(k > 0.0 && k.is_finite()) {
        return Err(BenchError::BadParameter {
            field: "measured_rate_n_per_m",
            value: k,
            limit: "must be positive and finite",
        });
    }
    let (mut bb, mut ab1, mut ab2) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let f = cam.follower(theta_rad[i])?;
        let b = k * f.ds_m_per_rad;
        let base = k * f.s_m * f.ds_m_per_rad;
        bb += b * b;
        ab1 += (measured_torque_nm[i] + base) * b;
        ab2 += (cam.spring().torque_nm(theta_rad[i]) + base) * b;
    }
    if !(bb > 0.0) {
        return Err(BenchError::ShimUndetermined);
    }
    let (s1, s2) = (-ab1 / bb, -ab2 / bb);
    Ok(ShimCorrection { measured_shim_m: s1, design_shim_m: s2, correction_m: s2 - s1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: [f64; 4] = [41.0, 301.0, 617.0, 439.0];
    const FIX: Fixture = Fixture { x0_m: 0.05, y0_m: 0.10, cylinder_radius_m: 0.01 };

    #[test]
    fn angle_is_zero_at_rest_and_matches_a_hand_value() {
        assert!(FIX.angle_rad(0.0).unwrap().abs() < 1e-15);
        // Hand: h = √(0.095² + 0.05²) = 0.1073546; asin(0.465746) + asin(0.931493) − π/2 = 0.112177.
        let h = (0.095f64.powi(2) + 0.05f64.powi(2)).sqrt();
        let want = (0.05 / h).asin() + (0.10 / h).asin() - std::f64::consts::FRAC_PI_2;
        assert!((FIX.angle_rad(0.005).unwrap() - want).abs() < 1e-15);
        assert!((want - 0.112_177).abs() < 1e-6);
        // Monotone in Δy up to the geometric limit.
        let mut last = f64::MIN;
        for i in 0..100 {
            let th = FIX.angle_rad(i as f64 * FIX.max_delta_y_m() / 100.0).unwrap();
            assert!(th > last);
            last = th;
        }
    }

    #[test]
    fn torque_is_the_moment_of_the_forces_about_the_joint() {
        // Hand: θ = 0, Δy = 0 → x̄ = x0, ȳ = y0: T = −y0 F_x − x0 F_z.
        assert!(
            (FIX.torque_nm(0.0, 0.0, 10.0, -200.0) - (-0.10 * 10.0 + 0.05 * 200.0)).abs() < 1e-12
        );
    }

    fn records(scale: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        // Records whose torque is scale × design, with F_x = 0 and F_z chosen to give it.
        let spring = ParallelSpring::new(&K).unwrap();
        let (mut dy, mut fx, mut fz, mut th) = (vec![], vec![], vec![], vec![]);
        for i in 0..60 {
            let d = -0.004 + 0.012 * i as f64 / 59.0;
            let t = FIX.angle_rad(d).unwrap();
            let xb = FIX.x0_m - FIX.cylinder_radius_m * t.sin();
            dy.push(d);
            fx.push(0.0);
            fz.push(-scale * spring.torque_nm(t) / xb);
            th.push(t);
        }
        (dy, fx, fz, th)
    }

    #[test]
    fn synthetic_records_give_back_their_torque_and_error() {
        let spring = ParallelSpring::new(&K).unwrap();
        let (dy, fx, fz, _) = records(0.9);
        let r = bench_analysis(&dy, &fx, &fz, FIX, &spring).unwrap();
        for (t, d) in r.torque_nm.iter().zip(&r.design_torque_nm) {
            assert!((t - 0.9 * d).abs() < 1e-9 * (1.0 + d.abs()));
        }
        assert!((r.max_error_pct - 10.0).abs() < 1e-9);
    }

    #[test]
    fn malformed_records_are_clear_errors() {
        let s = ParallelSpring::new(&K).unwrap();
        let e = bench_analysis(&[0.0, 0.001], &[0.0], &[0.0, 0.0], FIX, &s).unwrap_err();
        assert_eq!(e.to_string(), "bench record `force_x` has 1 samples but `delta_y` has 2");
        let e = bench_analysis(&[0.0, f64::NAN], &[0.0; 2], &[0.0; 2], FIX, &s).unwrap_err();
        assert_eq!(e.to_string(), "bench record `delta_y`[1] is NaN; every sample must be finite");
        let e = bench_analysis(&[0.0, 0.02], &[0.0; 2], &[0.0; 2], FIX, &s).unwrap_err();
        assert!(matches!(e, BenchError::BeyondGeometry { index: 1, .. }), "{e}");
        assert!(e.to_string().contains("Δy must stay below 0.0133"), "{e}");
        let bad = Fixture { x0_m: -1.0, ..FIX };
        assert!(
            bench_analysis(&[0.0], &[0.0], &[0.0], bad, &s)
                .unwrap_err()
                .to_string()
                .contains("`x0_m` = -1")
        );
        assert_eq!(bench_analysis(&[], &[], &[], FIX, &s).unwrap_err(), BenchError::Empty);
    }

    #[test]
    fn shim_fits_recover_a_known_preload_error() {
        let cam = Cam::new(&K, 817e3, 1.25e-5, 0.025, 0.0095, 0.00875).unwrap();
        let (_, _, _, th) = records(1.0);
        let k_meas = 722e3;
        let true_shim = -2.0e-3;
        let meas: Vec<f64> = th
            .iter()
            .map(|&t| {
                let f = cam.follower(t).unwrap();
                -k_meas * (f.s_m + true_shim) * f.ds_m_per_rad
            })
            .collect();
        let c = shim_correction(&th, &meas, &cam, k_meas).unwrap();
        assert!((c.measured_shim_m - true_shim).abs() < 1e-12);
        // s̄₂ by brute force over a 1 µm grid (independent of the closed form).
        let cost = |sb: f64| -> f64 {
            th.iter()
                .map(|&t| {
                    let f = cam.follower(t).unwrap();
                    (cam.spring().torque_nm(t) + k_meas * (f.s_m + sb) * f.ds_m_per_rad).powi(2)
                })
                .sum()
        };
        let best = (0..10_000).map(|i| i as f64 * 1e-6 - 5e-3).fold((0.0, f64::MAX), |b, s| {
            let v = cost(s);
            if v < b.1 { (s, v) } else { b }
        });
        assert!((c.design_shim_m - best.0).abs() <= 1e-6, "{} vs {}", c.design_shim_m, best.0);
        // With the nominal rate the design needs no shim.
        assert!(c.design_shim_m > 0.0);
        assert!((c.correction_m - (c.design_shim_m - true_shim)).abs() < 1e-15);
        let nominal = shim_correction(&th, &meas, &cam, 817e3).unwrap();
        assert!(nominal.design_shim_m.abs() < 1e-12);
    }
}
