//! PI control for wheel-speed loops: gains in parallel form and a digital PI controller.
//!
//! The controller is `u = Kp e + Ki ∫ e dt` (parallel form). Equivalent standard-form
//! values are `Kc = Kp` and `Ti = Kp / Ki` \[s\].
//!
//! This crate is `no_std`, allocates nothing and has no dependencies, so the very same code
//! runs inside tandem's simulations and on a robot's microcontroller.
//!
//! ```
//! use tandem_pi::{AntiWindup, DigitalPi, PiConfig, PiGains};
//! let gains = PiGains::new(0.5, 10.0).unwrap();
//! let cfg = PiConfig::new(gains, 1e-3).unwrap().with_limits(-12.0, 12.0).unwrap();
//! let mut pi = DigitalPi::new(cfg);
//! let u = pi.update(1.0, 0.0); // reference 1 rad/s, measured 0 rad/s
//! assert!((u - 0.5).abs() < 1e-12); // first sample: only the proportional part
//! assert!(matches!(cfg.anti_windup(), AntiWindup::ConditionalIntegration));
//! ```
#![no_std]
#![warn(missing_docs)]
#![deny(clippy::float_cmp)]

use core::fmt;

/// Why a PI configuration was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum PiError {
    /// A parameter was NaN or infinite.
    NotFinite {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
    /// A parameter that must be strictly positive was not.
    NotPositive {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
    /// Output limits with `u_min >= u_max`.
    EmptyLimits {
        /// Lower limit \[V\].
        u_min: f64,
        /// Upper limit \[V\].
        u_max: f64,
    },
}

/// A value in a message, as `tandem_json::Num` writes it (this crate has no dependencies):
/// plain decimal for `1e-4 <= |x| < 1e7` or 0, exponent form otherwise.
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (x, a) = (self.0, self.0.abs());
        if !x.is_finite() || a == 0.0 || (1e-4..1e7).contains(&a) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

impl fmt::Display for PiError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PiError::NotFinite { name, value } => {
                write!(f, "{name} must be a finite number, got {}", Num(*value))
            }
            PiError::NotPositive { name, value } => {
                write!(f, "{name} must be > 0, got {}", Num(*value))
            }
            PiError::EmptyLimits { u_min, u_max } => write!(
                f,
                "output limits must satisfy u_min < u_max, got u_min = {u_min}, u_max = {u_max}"
            ),
        }
    }
}

// `core::error::Error` is stable since Rust 1.81; implementing it lets `?` and anyhow work.
impl core::error::Error for PiError {}

fn finite(name: &'static str, value: f64) -> Result<f64, PiError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PiError::NotFinite { name, value })
    }
}

fn positive(name: &'static str, value: f64) -> Result<f64, PiError> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(PiError::NotPositive { name, value })
    }
}

/// PI gains in parallel form: `C(s) = Kp + Ki / s`.
///
/// With the `serde` feature, (de)serialises as `{ "kp", "ki" }`; reading checks
/// [`PiGains::new`]'s ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(try_from = "GainsFields")
)]
pub struct PiGains {
    kp: f64,
    ki: f64,
}

/// The unchecked fields of [`PiGains`], as read.
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct GainsFields {
    kp: f64,
    ki: f64,
}

#[cfg(feature = "serde")]
impl TryFrom<GainsFields> for PiGains {
    type Error = PiError;
    fn try_from(g: GainsFields) -> Result<Self, PiError> {
        Self::new(g.kp, g.ki)
    }
}

impl PiGains {
    /// Gains `Kp` \[V/(rad/s)\] and `Ki` \[V/rad\]; both must be finite (any sign: the stability
    /// analysis, not this constructor, decides whether they are useful).
    pub fn new(kp: f64, ki: f64) -> Result<Self, PiError> {
        Ok(Self {
            kp: finite("kp", kp)?,
            ki: finite("ki", ki)?,
        })
    }

    /// From standard form `C(s) = Kc (1 + 1/(Ti s))`: `Kp = Kc`, `Ki = Kc / Ti`; `Ti > 0` \[s\].
    pub fn from_standard(kc: f64, ti: f64) -> Result<Self, PiError> {
        let kc = finite("kc", kc)?;
        let ti = positive("ti", ti)?;
        Self::new(kc, kc / ti)
    }

    /// Proportional gain `Kp`.
    #[must_use]
    pub fn kp(&self) -> f64 {
        self.kp
    }

    /// Integral gain `Ki` \[1/s times the units of Kp\].
    #[must_use]
    pub fn ki(&self) -> f64 {
        self.ki
    }

    /// Controller gain of the standard form, `Kc = Kp`.
    #[must_use]
    pub fn kc(&self) -> f64 {
        self.kp
    }

    /// Integral time `Ti = Kp / Ki` \[s\]; `None` when `Ki = 0` (pure P control).
    #[must_use]
    pub fn ti(&self) -> Option<f64> {
        if self.ki == 0.0 {
            None
        } else {
            Some(self.kp / self.ki)
        }
    }

    /// The gains multiplied by `c` (used by tuning-rule scaling laws).
    #[must_use]
    pub fn scaled(&self, c: f64) -> Self {
        Self {
            kp: self.kp * c,
            ki: self.ki * c,
        }
    }
}

/// How the integrator is kept from winding up while the output saturates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AntiWindup {
    /// Integrate always (the textbook linear PI; winds up under saturation).
    None,
    /// Conditional integration (clamping): skip the integration step when the output is
    /// saturated and the error would drive it further into saturation.
    /// Åström & Hägglund, *Advanced PID Control* (2006), §3.5.
    ConditionalIntegration,
    /// Back-calculation: `I += Ts (Ki e + (u_applied − u_unsat) / Tt)` with tracking time
    /// constant `Tt` \[s\]. Åström & Hägglund (2006), §3.5, recommend `Tt` of the order of `Ti`.
    BackCalculation {
        /// Tracking time constant `Tt` \[s\], > 0.
        tracking_time: f64,
    },
}

/// Configuration of a [`DigitalPi`]: gains, sample period, output limits, anti-windup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiConfig {
    gains: PiGains,
    sample_period: f64,
    u_min: f64,
    u_max: f64,
    anti_windup: AntiWindup,
}

impl PiConfig {
    /// Unlimited output, conditional-integration anti-windup (inactive until limits are set).
    /// `sample_period` \[s\] must be finite and > 0.
    pub fn new(gains: PiGains, sample_period: f64) -> Result<Self, PiError> {
        Ok(Self {
            gains,
            sample_period: positive("sample_period", sample_period)?,
            u_min: f64::NEG_INFINITY,
            u_max: f64::INFINITY,
            anti_windup: AntiWindup::ConditionalIntegration,
        })
    }

    /// Symmetric or asymmetric output limits \[V\]; `u_min < u_max`, both finite.
    pub fn with_limits(mut self, u_min: f64, u_max: f64) -> Result<Self, PiError> {
        finite("u_min", u_min)?;
        finite("u_max", u_max)?;
        if u_min >= u_max {
            return Err(PiError::EmptyLimits { u_min, u_max });
        }
        self.u_min = u_min;
        self.u_max = u_max;
        Ok(self)
    }

    /// Choose the anti-windup scheme (a back-calculation `Tt` must be finite and > 0).
    pub fn with_anti_windup(mut self, aw: AntiWindup) -> Result<Self, PiError> {
        if let AntiWindup::BackCalculation { tracking_time } = aw {
            positive("tracking_time", tracking_time)?;
        }
        self.anti_windup = aw;
        Ok(self)
    }

    /// The gains.
    #[must_use]
    pub fn gains(&self) -> PiGains {
        self.gains
    }
    /// Sample period `Ts` \[s\].
    #[must_use]
    pub fn sample_period(&self) -> f64 {
        self.sample_period
    }
    /// Output limits `(u_min, u_max)` \[V\] (infinite when unlimited).
    #[must_use]
    pub fn limits(&self) -> (f64, f64) {
        (self.u_min, self.u_max)
    }
    /// The anti-windup scheme.
    #[must_use]
    pub fn anti_windup(&self) -> AntiWindup {
        self.anti_windup
    }
}

/// Digital PI controller, sampled every `Ts` with a zero-order-hold output:
///
/// `u[n] = Kp e[n] + I[n]`, `I[n+1] = I[n] + Ki Ts e[n]` (forward-Euler integral, so the
/// output at a sample depends only on the integral of past errors — no algebraic loop).
///
/// Use [`DigitalPi::update`] for the common case. When a caller must decide the applied output
/// itself (e.g. scaling both wheels of a robot together to keep its curvature), call
/// [`DigitalPi::compute`] for the unsaturated output and then [`DigitalPi::commit`] with the
/// value actually applied, so the anti-windup sees the true actuator output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DigitalPi {
    cfg: PiConfig,
    ki_ts: f64,
    integral: f64,
}

impl DigitalPi {
    /// A controller at rest (zero integral).
    #[must_use]
    pub fn new(cfg: PiConfig) -> Self {
        Self {
            ki_ts: cfg.gains.ki * cfg.sample_period,
            cfg,
            integral: 0.0,
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PiConfig {
        &self.cfg
    }

    /// Current integral state `I[n]` (in output units).
    #[must_use]
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Unsaturated output `Kp e + I` for error `e`; does not change the state.
    #[inline]
    #[must_use]
    pub fn compute(&self, error: f64) -> f64 {
        self.cfg.gains.kp * error + self.integral
    }

    /// Clamp `u` to the configured output limits.
    #[inline]
    #[must_use]
    pub fn saturate(&self, u: f64) -> f64 {
        u.clamp(self.cfg.u_min, self.cfg.u_max)
    }

    /// Advance the integral one sample, given the error `e[n]`, the unsaturated output
    /// `u_unsat` from [`compute`](Self::compute) and the output `u_applied` actually sent
    /// to the actuator.
    #[inline]
    pub fn commit(&mut self, error: f64, u_unsat: f64, u_applied: f64) {
        let step = self.ki_ts * error;
        match self.cfg.anti_windup {
            AntiWindup::None => self.integral += step,
            AntiWindup::ConditionalIntegration => {
                // Skip the step when the actuator is limited (applied differs from unsaturated)
                // and integrating would push further into the limit.
                let pushes_in =
                    (u_unsat > u_applied && step > 0.0) || (u_unsat < u_applied && step < 0.0);
                if !pushes_in {
                    self.integral += step;
                }
            }
            AntiWindup::BackCalculation { tracking_time } => {
                self.integral +=
                    step + self.cfg.sample_period * (u_applied - u_unsat) / tracking_time;
            }
        }
    }

    /// One sample: error `reference − measurement`, saturated output, state advanced.
    #[inline]
    pub fn update(&mut self, reference: f64, measurement: f64) -> f64 {
        let e = reference - measurement;
        let u = self.compute(e);
        let u_sat = self.saturate(u);
        self.commit(e, u, u_sat);
        u_sat
    }

    /// Reset the integral to zero.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// Bumpless reset: set the integral so that, for the current error, the next output equals
    /// `u_current` (e.g. when switching from manual to automatic, or after a gain change).
    /// The integral is clamped so the output starts inside the limits.
    pub fn reset_bumpless(&mut self, u_current: f64, error: f64) {
        let u = self.saturate(u_current);
        self.integral = u - self.cfg.gains.kp * error;
    }

    /// Change gains without a bump in the output for the current error `error`.
    pub fn set_gains_bumpless(&mut self, gains: PiGains, error: f64) {
        let u = self.compute(error);
        self.cfg.gains = gains;
        self.ki_ts = gains.ki * self.cfg.sample_period;
        self.reset_bumpless(u, error);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pi(kp: f64, ki: f64, ts: f64) -> DigitalPi {
        DigitalPi::new(PiConfig::new(PiGains::new(kp, ki).unwrap(), ts).unwrap())
    }

    #[test]
    fn integral_of_constant_error_is_ki_t() {
        // Independent route: the exact integral of a constant error e over n samples is Ki e n Ts.
        let mut c = pi(2.0, 5.0, 0.01);
        let mut u = 0.0;
        for _ in 0..101 {
            u = c.update(1.0, 0.5);
        }
        // After 100 integration steps I = 5 * 0.5 * 1.0 = 2.5; plus Kp e = 1.0.
        assert!((u - 3.5).abs() < 1e-12, "{u}");
    }

    #[test]
    fn standard_form_round_trip() {
        let g = PiGains::from_standard(0.8, 0.05).unwrap();
        assert!((g.ki() - 16.0).abs() < 1e-12);
        assert!((g.ti().unwrap() - 0.05).abs() < 1e-15);
        assert!(PiGains::new(1.0, 0.0).unwrap().ti().is_none());
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(matches!(
            PiGains::new(f64::NAN, 1.0),
            Err(PiError::NotFinite { name: "kp", .. })
        ));
        let g = PiGains::new(1.0, 1.0).unwrap();
        assert!(matches!(
            PiConfig::new(g, 0.0),
            Err(PiError::NotPositive {
                name: "sample_period",
                ..
            })
        ));
        let c = PiConfig::new(g, 0.1).unwrap();
        assert!(matches!(
            c.with_limits(1.0, 1.0),
            Err(PiError::EmptyLimits { .. })
        ));
        assert!(c
            .with_anti_windup(AntiWindup::BackCalculation {
                tracking_time: -1.0
            })
            .is_err());
    }

    #[test]
    fn conditional_integration_stops_windup() {
        let cfg = PiConfig::new(PiGains::new(1.0, 10.0).unwrap(), 0.01)
            .unwrap()
            .with_limits(-1.0, 1.0)
            .unwrap();
        let mut c = DigitalPi::new(cfg);
        for _ in 0..1000 {
            let u = c.update(5.0, 0.0);
            assert!(u <= 1.0);
        }
        // Without anti-windup the integral would be 10 * 5 * 10 = 500.
        assert!(c.integral() < 1.0, "integral {}", c.integral());
        // Error reverses: output leaves saturation immediately.
        let u = c.update(-1.0, 0.0);
        assert!(u < 1.0);
    }

    #[test]
    fn back_calculation_tracks_the_limit() {
        let cfg = PiConfig::new(PiGains::new(1.0, 10.0).unwrap(), 0.001)
            .unwrap()
            .with_limits(-1.0, 1.0)
            .unwrap()
            .with_anti_windup(AntiWindup::BackCalculation { tracking_time: 0.1 })
            .unwrap();
        let mut c = DigitalPi::new(cfg);
        for _ in 0..20000 {
            c.update(2.0, 0.0);
        }
        // Equilibrium of I' = Ki e + (u_sat - u)/Tt with u = Kp e + I: I = u_sat - Kp e + Ki e Tt.
        let expect = 1.0 - 2.0 + 10.0 * 2.0 * 0.1;
        assert!((c.integral() - expect).abs() < 1e-6, "{}", c.integral());
    }

    #[test]
    fn bumpless_reset_and_gain_change() {
        let mut c = pi(2.0, 1.0, 0.01);
        c.reset_bumpless(3.0, 0.5);
        assert!((c.compute(0.5) - 3.0).abs() < 1e-12);
        c.set_gains_bumpless(PiGains::new(4.0, 2.0).unwrap(), 0.5);
        assert!((c.compute(0.5) - 3.0).abs() < 1e-12);
        c.reset();
        assert!(c.integral().abs() < 1e-300);
    }
}
