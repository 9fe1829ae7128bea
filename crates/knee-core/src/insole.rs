//! Pressure insoles: 64 channels → vertical force and centre of pressure, contact detection, and
//! the inverse (channels synthesised from a force and a CoP) for the simulator.
//!
//! The CYBERLEGs Alpha prosthesis reads "the vertical ground reaction force and coordinates of the
//! center of pressure gathered by means of two 64-channel pressure-sensitive insoles" (Flynn et
//! al., §3.3; the sensors are Donati et al. 2013). This module models one such insole.
//!
//! # Frame and units
//! Insole frame: `x` along the foot from the back of the heel (`x = 0`) towards the toe, `y`
//! across the foot (positive to the foot's left), both in metres, in the insole's plane. Channel
//! `i` sits at `(x_i, y_i)` ([`InsoleLayout`]). Forces in N, vertical (normal to the insole),
//! compressive positive.
//!
//! # Equations
//! Channel force from the raw reading `r_i` (ADC counts, volts, or N: whatever the hardware gives)
//! with the per-channel calibration (offset `o_i`, gain `g_i` in N per raw unit):
//! `f_i = g_i (r_i − o_i)`. A reading below its offset is kept negative: it is the noise (or the
//! offset drift) of an unloaded cell, and clipping it at zero would bias the unloaded sum upwards
//! (by about 0.4 σ per cell, 64 cells) and hide a drifting offset instead of letting the
//! state machine's noise floor and range rules ([`crate::state_machine`]) handle it.
//! Vertical force and centre of pressure are the sum and the force-weighted centroid:
//! `F = Σ f_i`, `CoP = Σ f_i (x_i, y_i) / F`; the CoP is undefined (`None`) when `F ≤ 0` (the state
//! machine trusts it only above its noise floor, the contact off threshold).
//!
//! # Synthesis (the inverse, for the simulator)
//! [`Insole::synthesize`] spreads a force `F` at a CoP `c` (along `x`) over the channels with a
//! Gaussian along the foot, `f_i ∝ exp(−(x_i − μ)² / 2σ²)`, shared equally by the cells of a row,
//! and solves for the centre `μ` that puts the centroid exactly at `c`. The centroid is the mean
//! of an exponential tilt of the sensor positions with parameter `μ/σ²`, so it increases strictly
//! with `μ` (its derivative is the tilted variance / σ², > 0): Newton's method on `μ`, safeguarded
//! by a bisection bracket, finds it in a bounded number of steps (typically 4–6). The reachable CoPs are the open span of the rows' `x`.
//!
//! # Contact detection
//! [`ContactDetector`]: hysteresis (contact on at `F ≥ on_n`, off at `F ≤ off_n`, `off_n < on_n`)
//! and a debounce: a change of state is accepted only after its condition has held continuously
//! for `debounce_s` (within [`CLOCK_TOLERANCE_S`]). A lift-off is triggered at `off_n` and
//! then holds while the force stays below `on_n` (the band between is the unloading foot's noise:
//! with an offset of +15 N and σ 5 N an unloaded foot reads above 20 N a third of the time); a
//! contact must stay at or above `on_n`. Except that a force at or above `sure_on_n` is a contact at once (no noise
//! reaches it: the debounce only delays a heel strike whose load is already unambiguous). Each
//! edge also carries a look-back stamp ([`ContactDetector::last_edge_stamp_s`]): a contact's is
//! the first sample of the rise above `off_n` (the noise floor) that led to it, a lift-off's the
//! first sample at or below `off_n`. The stamp is for logs and scoring; the machine reacts at the
//! cycle of the edge. `sure_on_n` defaults to 80 N (10 % of an 80 kg body weight): above the
//! worst unloaded reading of the sensors the scoring models (offset 10 N + drift 5 N + 4σ of 5 N
//! white noise = 35 N) by more than 40 N. Defaults 40 N / 20 N / 10 ms: 40 N is 5 % of the body weight of an 80 kg user
//! (the contact threshold `ankle-core` uses for the gait data), 20 N leaves a 20 N hysteresis band
//! above the noise of an unloaded insole, and 10 ms is a tenth of the shortest double support of
//! normal walking (≈ 0.1 s) and shorter than one frame of Winter's 69.9 Hz data.
//!
//! Every per-sample function here allocates nothing and runs a bounded number of iterations.

use ankle_core::range::Range;
use serde::{Deserialize, Serialize};

/// Channels per insole.
pub const CHANNELS: usize = 64;
/// One insole frame: a reading per channel.
pub type Channels = [f64; CHANNELS];

/// Rows × columns of the default layout.
pub const DEFAULT_ROWS: usize = 16;
/// Columns of the default layout.
pub const DEFAULT_COLUMNS: usize = 4;
/// Length of the default insole, heel to toe, m (a EU size 42 foot; Winter 2009's heel-to-toe
/// marker distance is 0.23 m).
pub const DEFAULT_LENGTH_M: f64 = 0.24;

/// Why a layout was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    /// A coordinate array does not have 64 entries.
    #[error("insole layout `{field}` has {got} entries; exactly {CHANNELS} are required")]
    WrongLength { field: &'static str, got: usize },
    /// A coordinate is NaN, infinite or outside ±1 m.
    #[error(
        "insole layout `{field}[{index}]` = {value} m is implausible for a sensor position (must be finite and within ±{INSOLE_COORDINATE_MAX_M} m of the heel): is it in mm?"
    )]
    BadCoordinate { field: &'static str, index: usize, value: f64 },
    /// All sensors share one `x`: no CoP along the foot can be measured.
    #[error(
        "insole layout has every sensor at x = {x} m; at least two distinct x positions are required"
    )]
    Degenerate { x: f64 },
}

/// Why a calibration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// An array does not have 64 entries.
    #[error("insole calibration `{field}` has {got} entries; exactly {CHANNELS} are required")]
    WrongLength { field: &'static str, got: usize },
    /// An offset is not finite.
    #[error("insole calibration `offset[{index}]` = {value} is not finite")]
    BadOffset { index: usize, value: f64 },
    /// A gain is not finite and positive.
    #[error(
        "insole calibration `gain_n_per_unit[{index}]` = {value} is out of range: must be finite and > 0 N per raw unit"
    )]
    BadGain { index: usize, value: f64 },
}

/// Why a frame could not be read.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ReadError {
    /// A channel reading is NaN or infinite (a dropped or corrupt frame).
    #[error("insole channel {index} reads {value}; a finite reading is required")]
    NotFinite { index: usize, value: f64 },
}

/// Why channels could not be synthesised.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SynthError {
    /// The force is negative or not finite.
    #[error("synthesised insole force_n = {value} N is out of range: must be finite and >= 0")]
    BadForce { value: f64 },
    /// The CoP lies outside the span of the sensor rows.
    #[error(
        "synthesised insole cop_m = {value} m is out of range: must lie within the sensor rows' span [{min}, {max}] m"
    )]
    CopOutOfSpan { value: f64, min: f64, max: f64 },
    /// The spread is not finite and positive.
    #[error(
        "synthesis spread sigma_m = {value} m is out of range: must be finite and in (0.001, 1] m"
    )]
    BadSpread { value: f64 },
}

/// Where the 64 sensors sit, in the insole frame (see the module docs), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsoleLayout {
    x_m: Channels,
    y_m: Channels,
    x_min: f64,
    x_max: f64,
}

impl Default for InsoleLayout {
    /// 16 rows × 4 columns over a 0.24 m foot: row `r` at `x = (r + ½)·0.015 m` (0.0075 … 0.2325
    /// m), columns spread evenly across the foot's width at that row, which tapers from 0.065 m
    /// at the heel to 0.095 m at the metatarsal heads (x ≈ 0.17 m) and 0.075 m at the toe.
    /// Channel `i = 4 r + c`, row 0 at the heel, column 0 on the foot's right.
    fn default() -> Self {
        let mut x = [0.0; CHANNELS];
        let mut y = [0.0; CHANNELS];
        let pitch_mm = DEFAULT_LENGTH_M * 1000.0 / DEFAULT_ROWS as f64;
        for r in 0..DEFAULT_ROWS {
            // In mm first so that the row centres are the nearest doubles to 7.5 + 15 r mm.
            let xr = (r as f64 + 0.5) * pitch_mm / 1000.0;
            let width = if xr < 0.17 {
                0.065 + (0.095 - 0.065) * xr / 0.17
            } else {
                0.095 - (0.095 - 0.075) * (xr - 0.17) / (DEFAULT_LENGTH_M - 0.17)
            };
            for c in 0..DEFAULT_COLUMNS {
                let i = r * DEFAULT_COLUMNS + c;
                x[i] = xr;
                y[i] = width * ((c as f64 + 0.5) / DEFAULT_COLUMNS as f64 - 0.5);
            }
        }
        Self::new(&x, &y).expect("default layout is valid (tested)")
    }
}

/// Largest |x| or |y| of an insole sensor, m: the longest adult foot is ≈ 0.33 m, so a
/// position beyond 0.5 m from the heel is a unit mistake (millimetres), not an insole.
pub const INSOLE_COORDINATE_MAX_M: f64 = 0.5;

impl InsoleLayout {
    /// A layout from 64 `x` and 64 `y` positions, m.
    pub fn new(x_m: &[f64], y_m: &[f64]) -> Result<Self, LayoutError> {
        let x =
            to_channels(x_m).ok_or(LayoutError::WrongLength { field: "x_m", got: x_m.len() })?;
        let y =
            to_channels(y_m).ok_or(LayoutError::WrongLength { field: "y_m", got: y_m.len() })?;
        for (field, a) in [("x_m", &x), ("y_m", &y)] {
            for (index, &value) in a.iter().enumerate() {
                if !(value.is_finite() && value.abs() <= INSOLE_COORDINATE_MAX_M) {
                    return Err(LayoutError::BadCoordinate { field, index, value });
                }
            }
        }
        let x_min = x.iter().copied().fold(f64::INFINITY, f64::min);
        let x_max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if x_max - x_min < 1e-6 {
            return Err(LayoutError::Degenerate { x: x_min });
        }
        Ok(Self { x_m: x, y_m: y, x_min, x_max })
    }
    /// Sensor positions along the foot, m.
    pub fn x_m(&self) -> &Channels {
        &self.x_m
    }
    /// Sensor positions across the foot, m.
    pub fn y_m(&self) -> &Channels {
        &self.y_m
    }
    /// The span of sensor `x` positions `[min, max]`, m: the CoPs the insole can report.
    pub fn cop_range_m(&self) -> (f64, f64) {
        (self.x_min, self.x_max)
    }
}

fn to_channels(v: &[f64]) -> Option<Channels> {
    <Channels>::try_from(v).ok()
}

/// Per-channel calibration `f_i = g_i (r_i − o_i)` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsoleCalibration {
    offset: Channels,
    gain_n_per_unit: Channels,
}

impl Default for InsoleCalibration {
    /// Identity: offset 0, gain 1 N per raw unit (raw channels already in N).
    fn default() -> Self {
        Self { offset: [0.0; CHANNELS], gain_n_per_unit: [1.0; CHANNELS] }
    }
}

impl InsoleCalibration {
    /// A calibration from 64 offsets (raw units) and 64 gains (N per raw unit).
    pub fn new(offset: &[f64], gain_n_per_unit: &[f64]) -> Result<Self, CalibrationError> {
        let o = to_channels(offset)
            .ok_or(CalibrationError::WrongLength { field: "offset", got: offset.len() })?;
        let g = to_channels(gain_n_per_unit).ok_or(CalibrationError::WrongLength {
            field: "gain_n_per_unit",
            got: gain_n_per_unit.len(),
        })?;
        for (index, &value) in o.iter().enumerate() {
            if !value.is_finite() {
                return Err(CalibrationError::BadOffset { index, value });
            }
        }
        for (index, &value) in g.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(CalibrationError::BadGain { index, value });
            }
        }
        Ok(Self { offset: o, gain_n_per_unit: g })
    }
    /// Offsets, raw units.
    pub fn offset(&self) -> &Channels {
        &self.offset
    }
    /// Gains, N per raw unit.
    pub fn gain_n_per_unit(&self) -> &Channels {
        &self.gain_n_per_unit
    }
    /// This calibration with new offsets (raw units; the gains kept), e.g. from a
    /// [`TareAccumulator`]. Refused when an offset is not finite.
    pub fn with_offset(&self, offset: &Channels) -> Result<Self, CalibrationError> {
        Self::new(offset, &self.gain_n_per_unit)
    }
}

/// Averages unloaded insole frames into per-channel offsets: the tare at donning. The mean of
/// each channel's raw reading over frames taken while the foot is off the ground,
/// `o_i = (1/n) Σ_k r_i(k)`, is the reading of an unloaded cell, so with it as the offset an
/// unloaded foot reads `f_i = g_i (r_i − o_i)` ≈ 0 on average (the noise stays, zero-mean).
/// Fixed size (64 sums and a count): the 1 kHz loop feeds it without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TareAccumulator {
    sum: Channels,
    samples: u64,
}

impl Default for TareAccumulator {
    fn default() -> Self {
        Self { sum: [0.0; CHANNELS], samples: 0 }
    }
}

impl TareAccumulator {
    /// Adds one frame of raw readings; a frame with a non-finite reading is skipped (returns
    /// false), so a dropped frame cannot poison the mean.
    pub fn add(&mut self, raw: &Channels) -> bool {
        if raw.iter().any(|r| !r.is_finite()) {
            return false;
        }
        for (s, r) in self.sum.iter_mut().zip(raw.iter()) {
            *s += r;
        }
        self.samples += 1;
        true
    }
    /// Frames added.
    pub fn samples(&self) -> u64 {
        self.samples
    }
    /// The per-channel mean, raw units (`None` before the first frame).
    pub fn mean(&self) -> Option<Channels> {
        if self.samples == 0 {
            return None;
        }
        let n = self.samples as f64;
        Some(self.sum.map(|s| s / n))
    }
}

/// Centre of pressure in the insole frame, m.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Cop {
    /// Along the foot from the heel, m.
    pub x_m: f64,
    /// Across the foot, m.
    pub y_m: f64,
}

/// The load on one foot.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootLoad {
    /// Vertical force, N (negative readings of an unloaded insole are kept).
    pub force_n: f64,
    /// Centre of pressure; `None` when the force is not positive.
    pub cop: Option<Cop>,
}

/// One insole: a layout and its calibration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Insole {
    /// Sensor positions.
    pub layout: InsoleLayout,
    /// Per-channel calibration.
    pub calibration: InsoleCalibration,
}

/// Default Gaussian spread of [`Insole::synthesize`] along the foot, m.
pub const DEFAULT_SPREAD_M: f64 = 0.03;

impl Insole {
    /// An insole from its parts.
    pub fn new(layout: InsoleLayout, calibration: InsoleCalibration) -> Self {
        Self { layout, calibration }
    }

    /// Vertical force and CoP from one raw frame (module docs). Allocation-free.
    pub fn force_and_cop(&self, raw: &Channels) -> Result<FootLoad, ReadError> {
        let (mut f, mut fx, mut fy) = (0.0, 0.0, 0.0);
        for (i, &r) in raw.iter().enumerate() {
            if !r.is_finite() {
                return Err(ReadError::NotFinite { index: i, value: r });
            }
            let fi = self.calibration.gain_n_per_unit[i] * (r - self.calibration.offset[i]);
            f += fi;
            fx += fi * self.layout.x_m[i];
            fy += fi * self.layout.y_m[i];
        }
        let cop = (f > 0.0).then(|| Cop { x_m: fx / f, y_m: fy / f });
        Ok(FootLoad { force_n: f, cop })
    }

    /// Raw channels that read back as `force_n` at `cop_m` along the foot (module docs), with the
    /// default spread. Writes `out`; allocation-free, at most 128 bracketing and 200 safeguarded
    /// Newton steps.
    pub fn synthesize(
        &self,
        force_n: f64,
        cop_m: f64,
        out: &mut Channels,
    ) -> Result<(), SynthError> {
        self.synthesize_with_spread(force_n, cop_m, DEFAULT_SPREAD_M, out)
    }

    /// [`Insole::synthesize`] with a chosen Gaussian spread `sigma_m` along the foot.
    pub fn synthesize_with_spread(
        &self,
        force_n: f64,
        cop_m: f64,
        sigma_m: f64,
        out: &mut Channels,
    ) -> Result<(), SynthError> {
        if !(force_n.is_finite() && force_n >= 0.0) {
            return Err(SynthError::BadForce { value: force_n });
        }
        if !(sigma_m.is_finite() && sigma_m > 0.001 && sigma_m <= 1.0) {
            return Err(SynthError::BadSpread { value: sigma_m });
        }
        let cal = &self.calibration;
        if force_n == 0.0 {
            *out = cal.offset;
            return Ok(());
        }
        let (lo, hi) = self.layout.cop_range_m();
        if !(cop_m >= lo && cop_m <= hi) {
            return Err(SynthError::CopOutOfSpan { value: cop_m, min: lo, max: hi });
        }
        let x = &self.layout.x_m;
        let mut w = [0.0; CHANNELS];
        if cop_m <= lo || cop_m >= hi {
            // The limit of the tilt: only the end row carries load.
            let edge = if cop_m <= lo { lo } else { hi };
            for i in 0..CHANNELS {
                w[i] = if (x[i] - edge).abs() < 1e-12 { 1.0 } else { 0.0 };
            }
        } else {
            let s2 = 2.0 * sigma_m * sigma_m;
            // Centroid and its slope dc/dμ = Var/σ² of the tilted weights at centre μ.
            let centroid = |mu: f64, w: &mut Channels| -> (f64, f64) {
                // exp(−(x−μ)²/2σ²) scaled by its largest value, so nothing overflows.
                let emax = x
                    .iter()
                    .map(|&xi| -(xi - mu) * (xi - mu) / s2)
                    .fold(f64::NEG_INFINITY, f64::max);
                let (mut s, mut sx, mut sxx) = (0.0, 0.0, 0.0);
                for i in 0..CHANNELS {
                    w[i] = (-(x[i] - mu) * (x[i] - mu) / s2 - emax).exp();
                    s += w[i];
                    sx += w[i] * x[i];
                    sxx += w[i] * x[i] * x[i];
                }
                let c = sx / s;
                (c, (sxx / s - c * c).max(0.0) / (sigma_m * sigma_m))
            };
            // Bracket the centre: the centroid tends to the end rows only as μ → ∓∞ (how fast
            // depends on σ), so widen the bracket by doubling until it holds the target.
            let span = hi - lo;
            let (mut a, mut b) = (lo - span, hi + span);
            for _ in 0..64 {
                if centroid(a, &mut w).0 <= cop_m {
                    break;
                }
                a = lo - 2.0 * (lo - a);
            }
            for _ in 0..64 {
                if centroid(b, &mut w).0 >= cop_m {
                    break;
                }
                b = hi + 2.0 * (b - hi);
            }
            // Newton on μ, kept inside the bracket (a bisection step whenever Newton leaves it).
            let mut mu = cop_m;
            for _ in 0..200 {
                let (c, slope) = centroid(mu, &mut w);
                let err = c - cop_m;
                if err.abs() <= 1e-14 || b - a < 1e-15 {
                    break;
                }
                if err < 0.0 {
                    a = mu;
                } else {
                    b = mu;
                }
                let newton = mu - err / slope;
                mu = if slope > 0.0 && newton > a && newton < b { newton } else { 0.5 * (a + b) };
            }
            centroid(mu, &mut w);
        }
        let total: f64 = w.iter().sum();
        for i in 0..CHANNELS {
            let fi = force_n * w[i] / total;
            out[i] = cal.offset[i] + fi / cal.gain_n_per_unit[i];
        }
        Ok(())
    }
}

/// The range of a contact threshold, N: above zero (a zero threshold sees contact in the noise),
/// at most 2500 N, the body weight of the heaviest user the daemon accepts (250 kg · 9.81 m/s² =
/// 2452 N): a threshold above the whole body weight never sees a contact.
pub const CONTACT_THRESHOLD_N: Range = Range::open_closed(0.0, 2500.0);
/// The range of the contact debounce, s: at most 0.5 s, shorter than a stance phase (≈ 0.6 s of
/// a 1 s stride), else the detector would report a contact after it has ended.
pub const CONTACT_DEBOUNCE_S: Range = Range::closed(0.0, 0.5);

/// How far short of `debounce_s` a hold may be and still count as reaching it, s: half a cycle of
/// the 1 kHz loop, so the loop still waits exactly `debounce_s` (its 9 ms hold is short by more),
/// while a sensor clocked near 100 Hz whose steps jitter (9.99 ms instead of 10 ms: the real trial
/// in `data/gait/trials/`) is not made to wait a whole extra sample.
pub const CLOCK_TOLERANCE_S: f64 = 0.5e-3;

/// Why contact-detector settings were refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ContactError {
    /// A threshold is outside [`CONTACT_THRESHOLD_N`] (or not finite).
    #[error("contact `{field}` = {value} N is out of range: {}", CONTACT_THRESHOLD_N.text("N"))]
    BadThreshold { field: &'static str, value: f64 },
    /// The off threshold is not below the on threshold.
    #[error("contact off_n = {off_n} N must be below on_n = {on_n} N (hysteresis)")]
    NoHysteresis { on_n: f64, off_n: f64 },
    /// The immediate-contact level is below the on threshold.
    #[error("contact sure_on_n = {sure_on_n} N must be at least on_n = {on_n} N")]
    SureBelowOn { on_n: f64, sure_on_n: f64 },
    /// The debounce time is outside [`CONTACT_DEBOUNCE_S`] (or not finite).
    #[error("contact debounce_s = {value} s is out of range: {}", CONTACT_DEBOUNCE_S.text("s"))]
    BadDebounce { value: f64 },
}

/// Hysteresis and debounce settings of a [`ContactDetector`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSettings {
    /// Contact begins when the force reaches this, N (default: `40.0` N).
    pub on_n: f64,
    /// Contact ends when the force falls to this, N (default: `20.0` N).
    pub off_n: f64,
    /// A change is accepted after its condition held this long, s (default: `0.010` s).
    pub debounce_s: f64,
    /// A force at or above this is a contact at once, without the debounce, N (default: `80.0`
    /// N; module docs). At least `on_n`.
    pub sure_on_n: f64,
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self { on_n: 40.0, off_n: 20.0, debounce_s: 0.010, sure_on_n: 80.0 }
    }
}

impl ContactSettings {
    /// Checks the ranges (module docs).
    pub fn validate(&self) -> Result<(), ContactError> {
        for (field, value) in
            [("on_n", self.on_n), ("off_n", self.off_n), ("sure_on_n", self.sure_on_n)]
        {
            if !CONTACT_THRESHOLD_N.contains(value) {
                return Err(ContactError::BadThreshold { field, value });
            }
        }
        if !(self.off_n < self.on_n) {
            return Err(ContactError::NoHysteresis { on_n: self.on_n, off_n: self.off_n });
        }
        if !CONTACT_DEBOUNCE_S.contains(self.debounce_s) {
            return Err(ContactError::BadDebounce { value: self.debounce_s });
        }
        if self.sure_on_n < self.on_n {
            return Err(ContactError::SureBelowOn { on_n: self.on_n, sure_on_n: self.sure_on_n });
        }
        Ok(())
    }
}

/// A change of contact reported by [`ContactDetector::step`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactEdge {
    /// Contact began (heel strike).
    On,
    /// Contact ended (toe-off).
    Off,
}

/// Debounced hysteresis contact detection on one foot's force (module docs). Starts without
/// contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    settings: ContactSettings,
    contact: bool,
    /// Time at which the condition for a change began to hold continuously.
    pending_since: Option<f64>,
    /// First sample of the current run above `off_n` (the look-back of a contact's stamp).
    rise_since: Option<f64>,
    /// The look-back stamp of the last accepted edge, s (NaN before the first).
    edge_stamp_s: f64,
}

impl ContactDetector {
    /// A detector with validated settings.
    pub fn new(settings: ContactSettings) -> Result<Self, ContactError> {
        settings.validate()?;
        Ok(Self {
            settings,
            contact: false,
            pending_since: None,
            rise_since: None,
            edge_stamp_s: f64::NAN,
        })
    }
    /// Replaces the settings (validated); the contact state is kept.
    pub fn set_settings(&mut self, settings: ContactSettings) -> Result<(), ContactError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }
    /// The settings in use.
    pub fn settings(&self) -> ContactSettings {
        self.settings
    }
    /// The debounced contact state.
    pub fn contact(&self) -> bool {
        self.contact
    }
    /// Forgets a pending change (after a dropout or a clock fault).
    pub fn reset_pending(&mut self) {
        self.pending_since = None;
        self.rise_since = None;
    }
    /// The look-back stamp of the last accepted edge, s (module docs; NaN before the first).
    pub fn last_edge_stamp_s(&self) -> f64 {
        self.edge_stamp_s
    }
    /// Feeds the force `force_n` (N) measured at `t_s`; returns the accepted change, if any.
    pub fn step(&mut self, t_s: f64, force_n: f64) -> Option<ContactEdge> {
        if force_n > self.settings.off_n {
            self.rise_since.get_or_insert(t_s);
        } else {
            self.rise_since = None;
        }
        // A lift-off is triggered by a reading at or below `off_n` and then holds while the foot
        // stays below `on_n` (readings inside the hysteresis band are the unloading foot's noise;
        // only a reload to `on_n` cancels it). A contact needs every reading at or above `on_n`
        // (swing noise must not add up to a heel strike).
        let wants_change = if self.contact {
            force_n <= self.settings.off_n
                || (self.pending_since.is_some() && force_n < self.settings.on_n)
        } else {
            force_n >= self.settings.on_n
        };
        if !wants_change {
            self.pending_since = None;
            return None;
        }
        let since = *self.pending_since.get_or_insert(t_s);
        let sure = !self.contact && force_n >= self.settings.sure_on_n;
        if sure || t_s - since >= self.settings.debounce_s - CLOCK_TOLERANCE_S {
            self.contact = !self.contact;
            self.pending_since = None;
            self.edge_stamp_s = if self.contact { self.rise_since.unwrap_or(since) } else { since };
            return Some(if self.contact { ContactEdge::On } else { ContactEdge::Off });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tare_is_the_per_channel_mean_and_zeroes_an_unloaded_foot() {
        let mut acc = TareAccumulator::default();
        assert_eq!(acc.mean(), None);
        // Channel i reads i/10 + 0.5 on the first frame and i/10 − 0.5 on the second: mean i/10.
        let a: Channels = std::array::from_fn(|i| i as f64 / 10.0 + 0.5);
        let b: Channels = std::array::from_fn(|i| i as f64 / 10.0 - 0.5);
        assert!(acc.add(&a) && acc.add(&b));
        let mut nan = a;
        nan[7] = f64::NAN;
        assert!(!acc.add(&nan), "a frame with a NaN is skipped");
        assert_eq!(acc.samples(), 2);
        let o = acc.mean().unwrap();
        for (i, v) in o.iter().enumerate() {
            assert!((v - i as f64 / 10.0).abs() < 1e-12, "channel {i}: {v}");
        }
        // Σ i/10 over 64 channels = 201.6 N unloaded before the tare, 0 after.
        let before = Insole::default();
        let mid: Channels = std::array::from_fn(|i| i as f64 / 10.0);
        assert!((before.force_and_cop(&mid).unwrap().force_n - 201.6).abs() < 1e-9);
        let cal = InsoleCalibration::default().with_offset(&o).unwrap();
        let after = Insole::new(InsoleLayout::default(), cal);
        assert!(after.force_and_cop(&mid).unwrap().force_n.abs() < 1e-9);
        assert_eq!(cal.gain_n_per_unit(), &[1.0; CHANNELS]);
        let mut bad = o;
        bad[3] = f64::INFINITY;
        assert!(matches!(cal.with_offset(&bad), Err(CalibrationError::BadOffset { index: 3, .. })));
    }

    #[test]
    fn a_layout_in_millimetres_is_refused_with_the_hint() {
        let d = InsoleLayout::default();
        let x_mm: Vec<f64> = d.x_m().iter().map(|x| x * 1000.0).collect();
        let e = InsoleLayout::new(&x_mm, d.y_m()).unwrap_err().to_string();
        // Channel 0 sits 7.5 mm from the heel (the default's first row, written by hand).
        assert!(e.contains("`x_m[0]` = 7.5 m is implausible"), "{e}");
        assert!(e.contains("within ±0.5 m") && e.ends_with("is it in mm?"), "{e}");
        // The edge itself is a position.
        let mut x = d.x_m().to_vec();
        x[63] = INSOLE_COORDINATE_MAX_M;
        assert!(InsoleLayout::new(&x, d.y_m()).is_ok());
        x[63] = 0.500_001;
        assert!(InsoleLayout::new(&x, d.y_m()).is_err());
    }

    #[test]
    fn default_layout_spans_a_realistic_foot() {
        let l = InsoleLayout::default();
        let (lo, hi) = l.cop_range_m();
        assert!((lo - 0.0075).abs() < 1e-12 && (hi - 0.2325).abs() < 1e-12);
        // Widest row ≈ 0.095 m minus one column pitch (cell centres): |y| ≤ 0.0475·0.75.
        assert!(l.y_m().iter().all(|y| y.abs() < 0.036));
    }

    #[test]
    fn a_single_loaded_cell_puts_the_cop_on_it() {
        let ins = Insole::default();
        let mut raw = [0.0; CHANNELS];
        raw[37] = 250.0;
        let r = ins.force_and_cop(&raw).unwrap();
        assert_eq!(r.force_n, 250.0);
        let c = r.cop.unwrap();
        assert_eq!((c.x_m, c.y_m), (ins.layout.x_m()[37], ins.layout.y_m()[37]));
    }

    #[test]
    fn two_cells_give_the_lever_rule_cop() {
        // 100 N on row 0 (x = 0.0075) and 300 N on row 15 (x = 0.2325): CoP = (100·0.0075 +
        // 300·0.2325)/400 = 0.1762 5 m by hand.
        let ins = Insole::default();
        let mut raw = [0.0; CHANNELS];
        raw[1] = 100.0;
        raw[61] = 300.0;
        let r = ins.force_and_cop(&raw).unwrap();
        assert!((r.force_n - 400.0).abs() < 1e-12);
        assert!((r.cop.unwrap().x_m - 0.17625).abs() < 1e-12);
    }

    #[test]
    fn calibration_subtracts_offset_scales_and_keeps_negative_cells() {
        let cal = InsoleCalibration::new(&[10.0; 64], &[0.5; 64]).unwrap();
        let ins = Insole::new(InsoleLayout::default(), cal);
        let mut raw = [10.0; CHANNELS];
        raw[0] = 210.0; // 0.5·200 = 100 N
        raw[5] = 4.0; // below offset: 0.5·(4 − 10) = −3 N, kept (noise of an unloaded cell)
        let r = ins.force_and_cop(&raw).unwrap();
        assert!((r.force_n - 97.0).abs() < 1e-12, "{}", r.force_n);
        assert_eq!(Insole::default().force_and_cop(&[0.0; 64]).unwrap().cop, None);
        // An unloaded insole reading a little below its offsets: a negative force, no CoP.
        let r = ins.force_and_cop(&[9.0; CHANNELS]).unwrap();
        assert!((r.force_n + 32.0).abs() < 1e-12 && r.cop.is_none(), "{r:?}");
    }

    #[test]
    fn synthesis_round_trips_force_and_cop_across_the_span() {
        let cal = InsoleCalibration::new(&[3.0; 64], &[0.25; 64]).unwrap();
        let ins = Insole::new(InsoleLayout::default(), cal);
        let mut raw = [0.0; CHANNELS];
        for k in 0..=100 {
            let c = 0.0075 + 0.225 * k as f64 / 100.0;
            let f = 5.0 + 10.0 * k as f64;
            ins.synthesize(f, c, &mut raw).unwrap();
            let r = ins.force_and_cop(&raw).unwrap();
            assert!((r.force_n - f).abs() < 1e-9 * f, "{k}");
            assert!((r.cop.unwrap().x_m - c).abs() < 1e-9, "{k}: {:?} vs {c}", r.cop);
            assert!(r.cop.unwrap().y_m.abs() < 1e-12);
        }
    }

    #[test]
    fn synthesis_reaches_a_cop_next_to_the_end_row_with_a_wide_spread() {
        // Found by the Python property test: σ = 0.0625 m, CoP 3 µm from the heel row.
        let ins = Insole::default();
        let mut raw = [0.0; CHANNELS];
        let c = 0.0075 + 1e-5 * 0.225;
        ins.synthesize_with_spread(1.0, c, 0.0625, &mut raw).unwrap();
        assert!((ins.force_and_cop(&raw).unwrap().cop.unwrap().x_m - c).abs() < 1e-12);
    }

    #[test]
    fn synthesis_refuses_a_cop_off_the_insole_and_a_negative_force() {
        let ins = Insole::default();
        let mut raw = [0.0; CHANNELS];
        let e = ins.synthesize(100.0, -0.001, &mut raw).unwrap_err().to_string();
        assert!(e.contains("cop_m = -0.001") && e.contains("[0.0075, 0.2325]"), "{e}");
        assert!(
            ins.synthesize(-1.0, 0.1, &mut raw).unwrap_err().to_string().contains("force_n = -1")
        );
        assert!(ins.synthesize(f64::NAN, 0.1, &mut raw).is_err());
    }

    #[test]
    fn bad_layout_and_calibration_are_named() {
        let e = InsoleLayout::new(&[0.0; 3], &[0.0; 64]).unwrap_err().to_string();
        assert!(e.contains("`x_m` has 3 entries"), "{e}");
        let mut x = *InsoleLayout::default().x_m();
        x[9] = f64::NAN;
        let e = InsoleLayout::new(&x, &[0.0; 64]).unwrap_err().to_string();
        assert!(e.contains("`x_m[9]` = NaN"), "{e}");
        assert!(InsoleLayout::new(&[0.1; 64], &[0.0; 64]).is_err());
        let mut g = [1.0; 64];
        g[63] = 0.0;
        let e = InsoleCalibration::new(&[0.0; 64], &g).unwrap_err().to_string();
        assert!(e.contains("`gain_n_per_unit[63]` = 0"), "{e}");
        let mut raw = [0.0; 64];
        raw[4] = f64::INFINITY;
        let e = Insole::default().force_and_cop(&raw).unwrap_err().to_string();
        assert!(e.contains("channel 4 reads inf"), "{e}");
    }

    #[test]
    fn contact_needs_the_threshold_held_for_the_debounce_time() {
        let mut d = ContactDetector::new(ContactSettings::default()).unwrap();
        // 1 kHz: 50 N from t = 0; contact accepted at t = 10 ms, not before.
        for k in 0..10 {
            assert_eq!(d.step(k as f64 * 1e-3, 50.0), None, "{k}");
        }
        assert_eq!(d.step(0.010, 50.0), Some(ContactEdge::On));
        // A 5 ms dip below the off threshold is ignored; inside the hysteresis band nothing changes.
        for k in 0..5 {
            assert_eq!(d.step(0.011 + k as f64 * 1e-3, 10.0), None);
        }
        assert_eq!(d.step(0.016, 30.0), None);
        assert!(d.contact());
        // A reload to on_n (40 N) cancels the pending lift-off begun at 0.011 s: 0 N from 0.020
        // s needs its own 10 ms.
        assert_eq!(d.step(0.017, 50.0), None);
        for k in 0..=10 {
            let e = d.step(0.020 + k as f64 * 1e-3, 0.0);
            assert_eq!(e, if k == 10 { Some(ContactEdge::Off) } else { None }, "{k}");
        }
    }

    #[test]
    fn a_lift_off_survives_a_bounce_in_the_band_and_a_jittered_100_hz_clock() {
        // The real trial's right toe-off near 2.88 s ("post"), 100 Hz with 9.99 ms steps: 9 N
        // (triggered at 2.890), 22 N (in the 20–40 N band: held), 9 N at 2.89999: held 9.99 ms,
        // within 0.5 ms of the 10 ms debounce: lift-off, stamped 2.890. (A band reading may also
        // confirm: see the next case.)
        let mut d = ContactDetector::new(ContactSettings::default()).unwrap();
        assert_eq!(d.step(2.80, 300.0), Some(ContactEdge::On));
        assert_eq!(d.step(2.880, 26.0), None);
        assert_eq!(d.step(2.890, 9.0), None);
        assert_eq!(d.step(2.895, 22.0), None);
        assert_eq!(d.step(2.89999, 9.0), Some(ContactEdge::Off));
        assert_eq!(d.last_edge_stamp_s(), 2.890);
        // At 1 kHz the hold is still the full 10 ms: 9 ms is not enough.
        let mut d = ContactDetector::new(ContactSettings::default()).unwrap();
        d.step(0.0, 300.0);
        for k in 1..=10 {
            assert_eq!(d.step(k as f64 * 1e-3, 0.0), None, "{k}");
        }
        assert_eq!(d.step(0.011, 0.0), Some(ContactEdge::Off));
        // Triggered at 15 N, then 30 N (band) for 10 ms: unloaded, lift-off. Without the trigger,
        // 30 N is no lift-off at all (hysteresis).
        let mut d = ContactDetector::new(ContactSettings::default()).unwrap();
        d.step(0.0, 300.0);
        for k in 1..=20 {
            assert_eq!(d.step(k as f64 * 1e-3, 30.0), None, "{k}");
        }
        assert_eq!(d.step(0.021, 15.0), None);
        for k in 22..31 {
            assert_eq!(d.step(k as f64 * 1e-3, 30.0), None, "{k}");
        }
        assert_eq!(d.step(0.031, 30.0), Some(ContactEdge::Off));
    }

    #[test]
    fn contact_settings_without_hysteresis_are_refused() {
        let s = ContactSettings { on_n: 20.0, off_n: 20.0, debounce_s: 0.0, sure_on_n: 80.0 };
        assert!(
            ContactDetector::new(s)
                .unwrap_err()
                .to_string()
                .contains("off_n = 20 N must be below on_n = 20 N")
        );
        let s = ContactSettings { debounce_s: -1.0, ..Default::default() };
        assert!(s.validate().unwrap_err().to_string().contains("debounce_s = -1"));
        let s = ContactSettings { sure_on_n: 39.0, ..Default::default() };
        assert!(
            s.validate().unwrap_err().to_string().contains("sure_on_n = 39 N must be at least")
        );
    }

    #[test]
    fn a_sure_load_is_a_contact_at_once_and_edges_carry_their_look_back_stamps() {
        // 100 Hz: 5, 30, 60, 120 N. 30 N is above off (20 N): the rise starts at 0.01 s. 60 N ≥
        // on (40 N) pends at 0.02 s; 120 N ≥ sure_on (80 N) is a contact at 0.03 s, not 0.03 s +
        // debounce. Stamp: the rise's first sample, 0.01 s.
        let mut d = ContactDetector::new(ContactSettings::default()).unwrap();
        assert!(d.last_edge_stamp_s().is_nan());
        for (k, f) in [5.0, 30.0, 60.0].into_iter().enumerate() {
            assert_eq!(d.step(k as f64 * 0.01, f), None);
        }
        assert_eq!(d.step(0.03, 120.0), Some(ContactEdge::On));
        assert_eq!(d.last_edge_stamp_s(), 0.01);
        // Lift-off: 15 N (≤ off) at 0.05 s pends; −5 N at 0.06 s confirms; stamp 0.05 s.
        assert_eq!(d.step(0.04, 300.0), None);
        assert_eq!(d.step(0.05, 15.0), None);
        assert_eq!(d.step(0.06, -5.0), Some(ContactEdge::Off));
        assert_eq!(d.last_edge_stamp_s(), 0.05);
        // Between on and sure_on the debounce still applies: 50 N pends, no contact yet.
        assert_eq!(d.step(0.07, 50.0), None);
        assert!(!d.contact());
    }
}
