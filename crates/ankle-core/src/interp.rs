//! Periodic interpolants over one stride.
//!
//! * [`PeriodicSpline`]: the periodic (closed) cubic spline through samples `(x_i, y_i)`, with
//!   `y(x + P) = y(x)` and continuous value, slope and curvature everywhere including the wrap.
//!   Its second derivatives `M_i` solve the cyclic tridiagonal system
//!   `h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (d_i − d_{i−1})`, with
//!   `h_i = x_{i+1} − x_i` and `d_i = (y_{i+1} − y_i) / h_i` (indices modulo n), solved by the
//!   Thomas algorithm with a Sherman–Morrison correction for the corner terms.
//! * [`PeriodicLinear`]: piecewise-linear periodic interpolation, used for signals with corners or
//!   gaps (ground reaction force, centre of pressure), where a cubic would ring. A NaN sample
//!   (e.g. "no centre of pressure in swing") makes the intervals next to it NaN.
//!
//! Evaluation allocates nothing and takes `O(log n)` (a binary search for the interval), so both
//! can be sampled inside a 1 kHz loop.

/// Why an interpolant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InterpError {
    /// Fewer samples than the interpolant needs.
    #[error("interpolation needs at least {min} samples, got {got}")]
    TooFewSamples { got: usize, min: usize },
    /// `x` and `y` differ in length.
    #[error("interpolation got {x} abscissae but {y} values")]
    LengthMismatch { x: usize, y: usize },
    /// The abscissae are not strictly increasing inside one period.
    #[error(
        "interpolation abscissa {index} ({value}) does not increase strictly within the period {period}"
    )]
    NotIncreasing { index: usize, value: f64, period: f64 },
    /// A non-finite sample where the interpolant needs finite ones.
    #[error("interpolation sample {index} is not finite ({value})")]
    NotFinite { index: usize, value: f64 },
}

fn check_knots(x: &[f64], period: f64, min: usize) -> Result<(), InterpError> {
    if x.len() < min {
        return Err(InterpError::TooFewSamples { got: x.len(), min });
    }
    for (i, &v) in x.iter().enumerate() {
        if !v.is_finite() {
            return Err(InterpError::NotFinite { index: i, value: v });
        }
        if i > 0 && v <= x[i - 1] {
            return Err(InterpError::NotIncreasing { index: i, value: v, period });
        }
    }
    if x[x.len() - 1] >= x[0] + period {
        return Err(InterpError::NotIncreasing {
            index: x.len() - 1,
            value: x[x.len() - 1],
            period,
        });
    }
    Ok(())
}

/// Interval `i` with `x[i] <= u < x[i+1]` (where `x[n] = x[0] + period`), and `u` wrapped into
/// `[x[0], x[0] + period)`.
#[inline]
fn locate(x: &[f64], period: f64, u: f64) -> (usize, f64) {
    let x0 = x[0];
    let mut w = (u - x0).rem_euclid(period) + x0;
    if w >= x0 + period {
        w = x0; // rem_euclid can round up to exactly `period`
    }
    // number of knots <= w, at least 1 because w >= x0
    let i = x.partition_point(|&k| k <= w).saturating_sub(1);
    (i, w)
}

#[inline]
fn knot(x: &[f64], period: f64, j: usize) -> f64 {
    if j == x.len() { x[0] + period } else { x[j] }
}

/// Periodic cubic spline (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    m: Vec<f64>,
    period: f64,
}

impl PeriodicSpline {
    /// Builds the spline through `(x_i, y_i)`; `x` strictly increasing with
    /// `x_{n-1} < x_0 + period`, at least 3 samples, all finite.
    pub fn new(x: &[f64], y: &[f64], period: f64) -> Result<Self, InterpError> {
        if x.len() != y.len() {
            return Err(InterpError::LengthMismatch { x: x.len(), y: y.len() });
        }
        check_knots(x, period, 3)?;
        if let Some((i, &v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(InterpError::NotFinite { index: i, value: v });
        }
        let n = x.len();
        let h: Vec<f64> = (0..n).map(|i| knot(x, period, i + 1) - x[i]).collect();
        let d: Vec<f64> = (0..n).map(|i| (y[(i + 1) % n] - y[i]) / h[i]).collect();
        // Cyclic tridiagonal: a_i M_{i-1} + b_i M_i + c_i M_{i+1} = r_i.
        let a: Vec<f64> = (0..n).map(|i| h[(i + n - 1) % n]).collect();
        let b: Vec<f64> = (0..n).map(|i| 2.0 * (h[(i + n - 1) % n] + h[i])).collect();
        let c: Vec<f64> = h.clone();
        let r: Vec<f64> = (0..n).map(|i| 6.0 * (d[i] - d[(i + n - 1) % n])).collect();
        let m = solve_cyclic_tridiagonal(&a, &b, &c, &r);
        Ok(Self { x: x.to_vec(), y: y.to_vec(), m, period })
    }

    /// The period.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The knots.
    pub fn knots(&self) -> &[f64] {
        &self.x
    }

    /// Value and first derivative at `u` (any real; wrapped into the period).
    #[inline]
    pub fn eval_with_slope(&self, u: f64) -> (f64, f64) {
        let (i, w) = locate(&self.x, self.period, u);
        let n = self.x.len();
        let j = (i + 1) % n;
        let xi = self.x[i];
        let xj = knot(&self.x, self.period, i + 1);
        let h = xj - xi;
        let (mi, mj) = (self.m[i], self.m[j]);
        let (yi, yj) = (self.y[i], self.y[j]);
        let a = xj - w;
        let b = w - xi;
        let ci = yi - mi * h * h / 6.0;
        let cj = yj - mj * h * h / 6.0;
        let v = mi * a * a * a / (6.0 * h) + mj * b * b * b / (6.0 * h) + (ci * a + cj * b) / h;
        let s = -mi * a * a / (2.0 * h) + mj * b * b / (2.0 * h) + (cj - ci) / h;
        (v, s)
    }

    /// Value at `u`.
    #[inline]
    pub fn eval(&self, u: f64) -> f64 {
        self.eval_with_slope(u).0
    }
}

/// Periodic piecewise-linear interpolation (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodicLinear {
    x: Vec<f64>,
    y: Vec<f64>,
    period: f64,
}

impl PeriodicLinear {
    /// Builds the interpolant; `y` may hold NaN (propagated to the neighbouring intervals).
    pub fn new(x: &[f64], y: &[f64], period: f64) -> Result<Self, InterpError> {
        if x.len() != y.len() {
            return Err(InterpError::LengthMismatch { x: x.len(), y: y.len() });
        }
        check_knots(x, period, 2)?;
        Ok(Self { x: x.to_vec(), y: y.to_vec(), period })
    }

    /// Value at `u` (any real; wrapped into the period).
    #[inline]
    pub fn eval(&self, u: f64) -> f64 {
        let (i, w) = locate(&self.x, self.period, u);
        let n = self.x.len();
        let xi = self.x[i];
        let xj = knot(&self.x, self.period, i + 1);
        let t = (w - xi) / (xj - xi);
        let (yi, yj) = (self.y[i], self.y[(i + 1) % n]);
        if t == 0.0 { yi } else { yi + t * (yj - yi) }
    }
}

/// Solves the cyclic tridiagonal system `a_i x_{i-1} + b_i x_i + c_i x_{i+1} = r_i` (indices mod
/// n, n >= 3) for a diagonally dominant matrix (as the spline's is), by Sherman–Morrison.
fn solve_cyclic_tridiagonal(a: &[f64], b: &[f64], c: &[f64], r: &[f64]) -> Vec<f64> {
    let n = b.len();
    let gamma = -b[0];
    let mut bb = b.to_vec();
    bb[0] = b[0] - gamma;
    bb[n - 1] = b[n - 1] - a[0] * c[n - 1] / gamma;
    let x = solve_tridiagonal(a, &bb, c, r);
    let mut u = vec![0.0; n];
    u[0] = gamma;
    u[n - 1] = c[n - 1];
    let z = solve_tridiagonal(a, &bb, c, &u);
    let fact = (x[0] + a[0] * x[n - 1] / gamma) / (1.0 + z[0] + a[0] * z[n - 1] / gamma);
    x.iter().zip(&z).map(|(xi, zi)| xi - fact * zi).collect()
}

/// Thomas algorithm; `a[0]` and `c[n-1]` are ignored.
fn solve_tridiagonal(a: &[f64], b: &[f64], c: &[f64], r: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut cp = vec![0.0; n];
    let mut dp = vec![0.0; n];
    cp[0] = c[0] / b[0];
    dp[0] = r[0] / b[0];
    for i in 1..n {
        let m = b[i] - a[i] * cp[i - 1];
        cp[i] = c[i] / m;
        dp[i] = (r[i] - a[i] * dp[i - 1]) / m;
    }
    let mut x = vec![0.0; n];
    x[n - 1] = dp[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = dp[i] - cp[i] * x[i + 1];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn spline_passes_through_its_samples_and_wraps() {
        let x: Vec<f64> = (0..20).map(|i| i as f64 * 0.3 + 0.05 * (i as f64).sin()).collect();
        let y: Vec<f64> = x.iter().map(|v| (v * 1.7).cos()).collect();
        let s = PeriodicSpline::new(&x, &y, 6.0).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            assert!((s.eval(*xi) - yi).abs() < 1e-12);
            assert!((s.eval(*xi + 6.0) - yi).abs() < 1e-12);
            assert!((s.eval(*xi - 12.0) - yi).abs() < 1e-12);
        }
    }

    #[test]
    fn spline_of_a_sine_converges_at_fourth_order_and_its_slope_is_the_cosine() {
        // Periodic cubic splines converge as h^4 for values and h^3 for slopes.
        let err = |n: usize| {
            let x: Vec<f64> = (0..n).map(|i| 2.0 * PI * i as f64 / n as f64).collect();
            let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
            let s = PeriodicSpline::new(&x, &y, 2.0 * PI).unwrap();
            let mut ev: f64 = 0.0;
            let mut es: f64 = 0.0;
            for k in 0..1000 {
                let u = 2.0 * PI * (k as f64 + 0.37) / 1000.0;
                let (v, d) = s.eval_with_slope(u);
                ev = ev.max((v - u.sin()).abs());
                es = es.max((d - u.cos()).abs());
            }
            (ev, es)
        };
        let (e1, s1) = err(25);
        let (e2, s2) = err(50);
        assert!(e1 / e2 > 14.0 && e1 / e2 < 18.0, "value order ratio {}", e1 / e2);
        assert!(s1 / s2 > 6.5, "slope order ratio {}", s1 / s2);
        assert!(e2 < 1e-5 && s2 < 1e-3);
    }

    #[test]
    fn spline_slope_is_continuous_across_the_wrap() {
        let x = [0.0, 1.0, 2.5, 3.0, 4.2];
        let y = [0.0, 1.0, -1.0, 0.5, 2.0];
        let s = PeriodicSpline::new(&x, &y, 5.0).unwrap();
        let (v0, d0) = s.eval_with_slope(5.0 - 1e-9);
        let (v1, d1) = s.eval_with_slope(0.0);
        assert!((v0 - v1).abs() < 1e-8 && (d0 - d1).abs() < 1e-6);
    }

    #[test]
    fn spline_rejects_bad_knots() {
        assert!(matches!(
            PeriodicSpline::new(&[0.0, 1.0], &[0.0, 1.0], 3.0),
            Err(InterpError::TooFewSamples { got: 2, min: 3 })
        ));
        assert!(matches!(
            PeriodicSpline::new(&[0.0, 1.0, 1.0], &[0.0, 1.0, 2.0], 3.0),
            Err(InterpError::NotIncreasing { index: 2, .. })
        ));
        assert!(matches!(
            PeriodicSpline::new(&[0.0, 1.0, 3.0], &[0.0, 1.0, 2.0], 3.0),
            Err(InterpError::NotIncreasing { index: 2, .. })
        ));
        assert!(matches!(
            PeriodicSpline::new(&[0.0, 1.0, 2.0], &[0.0, f64::NAN, 2.0], 3.0),
            Err(InterpError::NotFinite { index: 1, .. })
        ));
    }

    #[test]
    fn linear_interpolates_and_propagates_nan_only_next_to_a_gap() {
        let l =
            PeriodicLinear::new(&[0.0, 1.0, 2.0, 3.0], &[0.0, 2.0, f64::NAN, 4.0], 4.0).unwrap();
        assert_eq!(l.eval(0.5), 1.0);
        assert!(l.eval(1.5).is_nan());
        assert_eq!(l.eval(3.5), 2.0); // 4 -> 0 across the wrap
        assert_eq!(l.eval(-0.5), 2.0);
    }
}
