//! Excitation signals for identification experiments on a robot's wheels: what an
//! experiment plays on the motor voltages (`tandem-ros experiment`), as plain functions of
//! time so that a recording, a test and a report agree on what was played.
//!
//! Every signal is a deviation of `amplitude` \[V\] around a holding `level` \[V\]:
//!
//! ```text
//!   u(t) = level                          for t < settle               (settle at the level)
//!   u(t) = level + amplitude · s(t − settle)  for settle <= t < settle + duration
//!   u(t) = level                          afterwards                   (settle again)
//! ```
//!
//! with a shape `s(τ) ∈ [−1, 1]` ([`Waveform`]):
//!
//! * [`Waveform::Step`] — `s = 1`: the classic open-loop step (gain, delay and time constant
//!   read off one transient);
//! * [`Waveform::Prbs`] — a maximal-length pseudo-random binary sequence (an order-`n`
//!   linear-feedback shift register, period `2ⁿ − 1` bits, `2ⁿ⁻¹` ones and `2ⁿ⁻¹ − 1` zeros
//!   per period), `±1` held for a bit period `T_b`; its spectrum is flat to about
//!   `0.44 / T_b` (Ljung, *System Identification*, 2nd ed., §13.3). The default `T_b` is the
//!   expected time constant, so the band covers the corner `1 / (2π T)` several times over and
//!   the longest run (`n T_b`) lets the output settle;
//! * [`Waveform::Multistep`] — the "3-2-1-1" manoeuvre (+1 for 3Δ, −1 for 2Δ, +1 for Δ,
//!   −1 for Δ, `Δ = duration / 7`; Koehler, DFVLR 1977): a short deterministic input rich
//!   from `1/(7Δ)` to `1/Δ`;
//! * [`Waveform::Chirp`] — a linear sweep `s = sin φ(τ)`,
//!   `φ(τ) = 2π (f₀ τ + (f₁ − f₀) τ² / (2 D))`, instantaneous frequency
//!   `f(τ) = φ'(τ)/(2π) = f₀ + (f₁ − f₀) τ / D` \[Hz\]. Defaults: `f₀ = f_c / 10`,
//!   `f₁ = 5 f_c` with `f_c = 1 / (2π T)` the expected corner frequency.
//!
//! A [`Plan`] plays one [`Excitation`] on several wheels: all at once, or one wheel at a
//! time (the others held at the level) so that each wheel's record is free of the others'
//! coupling through the floor.
//!
//! Units: time \[s\], voltage \[V\], frequency \[Hz\].

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The lowest and highest PRBS register order accepted (periods 7 to 65 535 bits).
pub const PRBS_ORDERS: [u32; 2] = [3, 16];

/// Longest experiment accepted \[s\] (an hour of driving a wheel is beyond any use).
pub const MAX_DURATION: f64 = 3600.0;

/// A value outside its accepted range, named as the library names it.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum ExcitationError {
    /// A field outside its accepted range.
    #[error("{field} = {value}: accepted {accepted}")]
    OutOfRange {
        /// The field (`level`, `amplitude`, `duration`, `settle`, `bit_period`, `f0`, `f1`,
        /// `time_constant`, `joints`, `wheel`).
        field: &'static str,
        /// The value given.
        value: f64,
        /// The accepted range, in words.
        accepted: String,
    },
    /// A waveform name that is not one of [`Waveform::NAMES`].
    #[error("unknown signal '{name}' (accepted step, prbs, multistep, chirp)")]
    UnknownWaveform {
        /// The name given (at most 64 characters of it).
        name: String,
    },
}

fn bad(field: &'static str, value: f64, accepted: impl Into<String>) -> ExcitationError {
    ExcitationError::OutOfRange {
        field,
        value,
        accepted: accepted.into(),
    }
}

/// The shape `s(τ)` played around the level (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Waveform {
    /// `s = 1` for the whole duration.
    Step,
    /// A maximal-length binary sequence of register order `order`, one bit per
    /// `bit_period` \[s\], repeated over the duration.
    Prbs {
        /// Bit period `T_b` \[s\], > 0.
        bit_period: f64,
        /// Register order `n` (period `2ⁿ − 1` bits), in [`PRBS_ORDERS`].
        order: u32,
    },
    /// The 3-2-1-1 manoeuvre over the duration.
    Multistep,
    /// A linear sweep from `f0` to `f1` \[Hz\] over the duration.
    Chirp {
        /// Start frequency \[Hz\], > 0.
        f0: f64,
        /// End frequency \[Hz\], > `f0`.
        f1: f64,
    },
}

impl Waveform {
    /// The waveform names, as [`Waveform::name`] gives them.
    pub const NAMES: [&'static str; 4] = ["step", "prbs", "multistep", "chirp"];

    /// The name as on the command line: `step`, `prbs`, `multistep`, `chirp`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Step => "step",
            Self::Prbs { .. } => "prbs",
            Self::Multistep => "multistep",
            Self::Chirp { .. } => "chirp",
        }
    }

    /// The waveform `name` with its parameters defaulted from the expected time constant
    /// `time_constant` \[s\] of the wheels and the signal's `duration` \[s\]: a PRBS with
    /// `T_b = T` (or `bit_period` when given) and the largest order whose period fits the
    /// duration; a chirp from `f_c / 10` to `5 f_c`, `f_c = 1/(2π T)`.
    pub fn with_defaults(
        name: &str,
        time_constant: f64,
        duration: f64,
        bit_period: Option<f64>,
    ) -> Result<Self, ExcitationError> {
        if !(time_constant.is_finite() && time_constant > 0.0 && time_constant <= 100.0) {
            return Err(bad("time_constant", time_constant, "(0, 100] s"));
        }
        check_duration(duration)?;
        match name {
            "step" => Ok(Self::Step),
            "multistep" => Ok(Self::Multistep),
            "prbs" => {
                let tb = bit_period.unwrap_or(time_constant);
                if !(tb.is_finite() && tb > 0.0) {
                    return Err(bad("bit_period", tb, "a finite time > 0 s"));
                }
                let bits = duration / tb;
                let order = (PRBS_ORDERS[0]..=PRBS_ORDERS[1])
                    .rev()
                    .find(|n| ((1u64 << n) - 1) as f64 <= bits + 1e-9)
                    .ok_or_else(|| {
                        bad(
                            "duration",
                            duration,
                            format!(
                                ">= {} s: one period of the shortest PRBS (7 bits of {tb} s)",
                                7.0 * tb
                            ),
                        )
                    })?;
                Ok(Self::Prbs {
                    bit_period: tb,
                    order,
                })
            }
            "chirp" => {
                let fc = 1.0 / (2.0 * std::f64::consts::PI * time_constant);
                Ok(Self::Chirp {
                    f0: 0.1 * fc,
                    f1: 5.0 * fc,
                })
            }
            _ => Err(ExcitationError::UnknownWaveform {
                name: name.chars().take(64).collect(),
            }),
        }
    }

    fn validate(&self) -> Result<(), ExcitationError> {
        match *self {
            Self::Step | Self::Multistep => Ok(()),
            Self::Prbs { bit_period, order } => {
                if !(bit_period.is_finite() && bit_period > 0.0) {
                    return Err(bad("bit_period", bit_period, "a finite time > 0 s"));
                }
                if !(PRBS_ORDERS[0]..=PRBS_ORDERS[1]).contains(&order) {
                    return Err(bad(
                        "order",
                        f64::from(order),
                        format!("{} to {}", PRBS_ORDERS[0], PRBS_ORDERS[1]),
                    ));
                }
                Ok(())
            }
            Self::Chirp { f0, f1 } => {
                if !(f0.is_finite() && f0 > 0.0) {
                    return Err(bad("f0", f0, "a finite frequency > 0 Hz"));
                }
                if !(f1.is_finite() && f1 > f0 && f1 <= 1e4) {
                    return Err(bad("f1", f1, format!("({f0}, 1e4] Hz (above f0)")));
                }
                Ok(())
            }
        }
    }
}

fn check_duration(d: f64) -> Result<(), ExcitationError> {
    if d.is_finite() && d > 0.0 && d <= MAX_DURATION {
        Ok(())
    } else {
        Err(bad("duration", d, format!("(0, {MAX_DURATION}] s")))
    }
}

/// Feedback taps of maximal-length Fibonacci registers of order 3 to 16 (primitive
/// polynomials `xⁿ + … + 1`, the tap sets of Xilinx XAPP052, Table 3); index `n − 3`.
const TAPS: [&[u32]; 14] = [
    &[3, 2],
    &[4, 3],
    &[5, 3],
    &[6, 5],
    &[7, 6],
    &[8, 6, 5, 4],
    &[9, 5],
    &[10, 7],
    &[11, 9],
    &[12, 6, 4, 1],
    &[13, 4, 3, 1],
    &[14, 5, 3, 1],
    &[15, 14],
    &[16, 15, 13, 4],
];

/// A maximal-length sequence generator: an order-`n` linear-feedback shift register.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mls {
    order: u32,
    state: u32,
}

impl Mls {
    /// The register of `order` (in [`PRBS_ORDERS`]) started at all ones.
    pub fn new(order: u32) -> Result<Self, ExcitationError> {
        if !(PRBS_ORDERS[0]..=PRBS_ORDERS[1]).contains(&order) {
            return Err(bad(
                "order",
                f64::from(order),
                format!("{} to {}", PRBS_ORDERS[0], PRBS_ORDERS[1]),
            ));
        }
        Ok(Self {
            order,
            state: (1u32 << order) - 1,
        })
    }

    /// The period `2ⁿ − 1` \[bits\].
    #[must_use]
    pub fn period(&self) -> u64 {
        (1u64 << self.order) - 1
    }

    /// The next bit as `+1` (a one) or `−1` (a zero).
    pub fn next_sign(&mut self) -> f64 {
        let n = self.order;
        let taps = TAPS[(n - PRBS_ORDERS[0]) as usize];
        let fb = taps
            .iter()
            .fold(0u32, |acc, &t| acc ^ (self.state >> (n - t)))
            & 1;
        let out = self.state & 1;
        self.state = (self.state >> 1) | (fb << (n - 1));
        if out == 1 {
            1.0
        } else {
            -1.0
        }
    }

    /// Bit `i` of the sequence (from the start), `±1`; `O(i mod period)`.
    #[must_use]
    pub fn sign_at(order: u32, i: u64) -> f64 {
        match Self::new(order) {
            Ok(mut m) => {
                let i = i % m.period();
                for _ in 0..i {
                    m.next_sign();
                }
                m.next_sign()
            }
            Err(_) => 0.0,
        }
    }
}

/// One excitation: a waveform around a level, between two settling intervals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Excitation {
    /// The shape.
    pub waveform: Waveform,
    /// Holding level \[V\] (the operating point; 0 for a test from rest).
    pub level: f64,
    /// Amplitude \[V\] of the deviation around the level (may be negative).
    pub amplitude: f64,
    /// Time the waveform plays \[s\], in (0, [`MAX_DURATION`]].
    pub duration: f64,
    /// Time at the level before and after the waveform \[s\], in [0, [`MAX_DURATION`]].
    pub settle: f64,
}

impl Excitation {
    /// Check every field's range.
    pub fn validate(&self) -> Result<(), ExcitationError> {
        if !(self.level.is_finite() && self.level.abs() <= 1e4) {
            return Err(bad(
                "level",
                self.level,
                "a finite voltage, |level| <= 1e4 V",
            ));
        }
        if !(self.amplitude.is_finite() && self.amplitude != 0.0 && self.amplitude.abs() <= 1e4) {
            return Err(bad(
                "amplitude",
                self.amplitude,
                "a finite, non-zero voltage, |amplitude| <= 1e4 V",
            ));
        }
        check_duration(self.duration)?;
        if !(self.settle.is_finite() && self.settle >= 0.0 && self.settle <= MAX_DURATION) {
            return Err(bad("settle", self.settle, format!("[0, {MAX_DURATION}] s")));
        }
        self.waveform.validate()
    }

    /// Settle, play, settle \[s\].
    #[must_use]
    pub fn total(&self) -> f64 {
        2.0 * self.settle + self.duration
    }

    /// The largest `|u|` the excitation commands \[V\]: `|level| + |amplitude|`.
    #[must_use]
    pub fn peak(&self) -> f64 {
        self.level.abs() + self.amplitude.abs()
    }

    /// The shape `s(τ)` at `τ` \[s\] into the waveform (0 outside `[0, duration)`).
    #[must_use]
    pub fn shape(&self, tau: f64) -> f64 {
        if !(tau >= 0.0 && tau < self.duration) {
            return 0.0;
        }
        match self.waveform {
            Waveform::Step => 1.0,
            Waveform::Prbs { bit_period, order } => {
                Mls::sign_at(order, (tau / bit_period).floor() as u64)
            }
            Waveform::Multistep => {
                let u = 7.0 * tau / self.duration;
                if u < 3.0 {
                    1.0
                } else if u < 5.0 {
                    -1.0
                } else if u < 6.0 {
                    1.0
                } else {
                    -1.0
                }
            }
            Waveform::Chirp { .. } => self.phase(tau).sin(),
        }
    }

    /// The chirp's phase `φ(τ)` \[rad\] (0 for the other waveforms).
    #[must_use]
    pub fn phase(&self, tau: f64) -> f64 {
        match self.waveform {
            Waveform::Chirp { f0, f1 } => {
                2.0 * std::f64::consts::PI
                    * (f0 * tau + (f1 - f0) * tau * tau / (2.0 * self.duration))
            }
            _ => 0.0,
        }
    }

    /// The chirp's instantaneous frequency `f(τ) = f₀ + (f₁ − f₀) τ / D` \[Hz\] (0 for the
    /// other waveforms).
    #[must_use]
    pub fn instantaneous_frequency(&self, tau: f64) -> f64 {
        match self.waveform {
            Waveform::Chirp { f0, f1 } => f0 + (f1 - f0) * tau / self.duration,
            _ => 0.0,
        }
    }

    /// The command `u(t)` \[V\] at `t` \[s\] from the start (see the module documentation).
    #[must_use]
    pub fn value(&self, t: f64) -> f64 {
        self.level + self.amplitude * self.shape(t - self.settle)
    }
}

/// Which wheels play the excitation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wheels {
    /// Every wheel at once, the same signal.
    All,
    /// One wheel after the other, in joint order; the others hold the level.
    OneAtATime,
}

/// An [`Excitation`] played on `joints` wheels (see [`Wheels`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// The signal each wheel plays.
    pub excitation: Excitation,
    /// How many wheels (joints), 1 to 16.
    pub joints: usize,
    /// All at once or one at a time.
    pub wheels: Wheels,
}

impl Plan {
    /// Check the excitation and the joint count.
    pub fn validate(&self) -> Result<(), ExcitationError> {
        self.excitation.validate()?;
        if !(1..=16).contains(&self.joints) {
            return Err(bad("joints", self.joints as f64, "1 to 16 wheel joints"));
        }
        if self.total() > MAX_DURATION {
            return Err(bad(
                "duration",
                self.total(),
                format!("a whole plan of at most {MAX_DURATION} s"),
            ));
        }
        Ok(())
    }

    /// The plan's length \[s\]: one excitation, or one per wheel back to back.
    #[must_use]
    pub fn total(&self) -> f64 {
        match self.wheels {
            Wheels::All => self.excitation.total(),
            Wheels::OneAtATime => self.joints as f64 * self.excitation.total(),
        }
    }

    /// When wheel `j`'s excitation starts \[s\] (its first settling interval).
    #[must_use]
    pub fn start_of(&self, j: usize) -> f64 {
        match self.wheels {
            Wheels::All => 0.0,
            Wheels::OneAtATime => j as f64 * self.excitation.total(),
        }
    }

    /// Every wheel's command \[V\] at `t` \[s\], in joint order (the level outside the plan).
    #[must_use]
    pub fn commands(&self, t: f64) -> Vec<f64> {
        (0..self.joints)
            .map(|j| match self.wheels {
                Wheels::All => self.excitation.value(t),
                Wheels::OneAtATime => {
                    let t0 = self.start_of(j);
                    let tot = self.excitation.total();
                    if t >= t0 && t < t0 + tot {
                        self.excitation.value(t - t0)
                    } else {
                        self.excitation.level
                    }
                }
            })
            .collect()
    }
}

#[cfg(test)]
// Exact by construction: levels, sums and products of small binary fractions.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn exc(waveform: Waveform) -> Excitation {
        Excitation {
            waveform,
            level: 2.0,
            amplitude: 3.0,
            duration: 7.0,
            settle: 0.5,
        }
    }

    #[test]
    fn prbs_is_a_maximal_length_sequence_of_every_order() {
        for n in PRBS_ORDERS[0]..=PRBS_ORDERS[1] {
            let mut m = Mls::new(n).unwrap();
            let start = m.clone();
            let p = m.period();
            let (mut ones, mut zeros) = (0u64, 0u64);
            for i in 0..p {
                if m.next_sign() > 0.0 {
                    ones += 1;
                } else {
                    zeros += 1;
                }
                // The register does not come back before the full period.
                if i + 1 < p {
                    assert_ne!(m, start, "order {n} repeats after {} bits", i + 1);
                }
            }
            assert_eq!(m, start, "order {n}: period is not 2^n - 1");
            // Balanced: one more one than zeros.
            assert_eq!(ones, 1 << (n - 1), "order {n}");
            assert_eq!(zeros, (1 << (n - 1)) - 1, "order {n}");
        }
        assert!(Mls::new(2).is_err() && Mls::new(17).is_err());
    }

    #[test]
    fn prbs_autocorrelation_is_two_valued() {
        // An m-sequence's periodic autocorrelation is N at lag 0 and −1 at every other lag.
        let n = 7;
        let mut m = Mls::new(n).unwrap();
        let p = m.period() as usize;
        let s: Vec<f64> = (0..p).map(|_| m.next_sign()).collect();
        for lag in 0..p {
            let r: f64 = (0..p).map(|i| s[i] * s[(i + lag) % p]).sum();
            let want = if lag == 0 { p as f64 } else { -1.0 };
            assert!((r - want).abs() < 1e-9, "lag {lag}: {r}");
        }
    }

    #[test]
    fn prbs_defaults_fit_the_duration_and_hold_bits() {
        let w = Waveform::with_defaults("prbs", 0.05, 7.0, None).unwrap();
        // 7 s / 0.05 s = 140 bits: order 7 (127 bits) is the largest that fits.
        assert_eq!(
            w,
            Waveform::Prbs {
                bit_period: 0.05,
                order: 7
            }
        );
        let e = Excitation {
            waveform: w,
            ..exc(Waveform::Step)
        };
        // Constant within a bit, ±amplitude around the level.
        for k in 0..100 {
            let t0 = e.settle + k as f64 * 0.05;
            let a = e.value(t0 + 0.001);
            let b = e.value(t0 + 0.049);
            assert_eq!(a, b);
            assert!(a == 5.0 || a == -1.0, "{a}");
        }
        // Too short for 7 bits.
        let err = Waveform::with_defaults("prbs", 0.05, 0.3, None).unwrap_err();
        assert!(err.to_string().contains("duration"), "{err}");
        assert!(Waveform::with_defaults("sine", 0.05, 1.0, None).is_err());
    }

    #[test]
    fn chirp_frequency_is_the_derivative_of_its_phase() {
        let w = Waveform::with_defaults("chirp", 0.05, 7.0, None).unwrap();
        let e = exc(w);
        let fc = 1.0 / (2.0 * std::f64::consts::PI * 0.05);
        assert!((e.instantaneous_frequency(0.0) - fc / 10.0).abs() < 1e-12);
        assert!((e.instantaneous_frequency(7.0) - 5.0 * fc).abs() < 1e-9);
        let dt = 1e-6;
        for k in 1..70 {
            let tau = k as f64 * 0.1;
            // Central difference of the phase, over 2π: the instantaneous frequency.
            let fd =
                (e.phase(tau + dt) - e.phase(tau - dt)) / (2.0 * dt) / (2.0 * std::f64::consts::PI);
            let f = e.instantaneous_frequency(tau);
            assert!((fd - f).abs() < 1e-5 * f.max(1.0), "tau {tau}: {fd} vs {f}");
            // Bounded by the amplitude around the level.
            let u = e.value(e.settle + tau);
            assert!((u - e.level).abs() <= e.amplitude.abs() + 1e-12);
        }
    }

    #[test]
    fn step_and_multistep_levels_and_settling() {
        let s = exc(Waveform::Step);
        assert_eq!(s.value(0.0), 2.0);
        assert_eq!(s.value(0.49), 2.0);
        assert_eq!(s.value(0.5), 5.0);
        assert_eq!(s.value(7.49), 5.0);
        assert_eq!(s.value(7.5), 2.0);
        assert_eq!(s.total(), 8.0);
        assert_eq!(s.peak(), 5.0);
        let m = exc(Waveform::Multistep);
        // Δ = 1 s: +1 for 3 s, −1 for 2 s, +1 for 1 s, −1 for 1 s.
        let want = [5.0, 5.0, 5.0, -1.0, -1.0, 5.0, -1.0];
        for (i, w) in want.iter().enumerate() {
            assert_eq!(m.value(0.5 + i as f64 + 0.5), *w, "second {i}");
        }
    }

    #[test]
    fn one_wheel_at_a_time_holds_the_others_at_the_level() {
        let p = Plan {
            excitation: exc(Waveform::Step),
            joints: 2,
            wheels: Wheels::OneAtATime,
        };
        p.validate().unwrap();
        assert_eq!(p.total(), 16.0);
        assert_eq!(p.commands(1.0), vec![5.0, 2.0]);
        assert_eq!(p.commands(9.0), vec![2.0, 5.0]);
        assert_eq!(p.commands(16.5), vec![2.0, 2.0]);
        let all = Plan {
            wheels: Wheels::All,
            ..p
        };
        assert_eq!(all.total(), 8.0);
        assert_eq!(all.commands(1.0), vec![5.0, 5.0]);
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: [(Excitation, &str); 5] = [
            (
                Excitation {
                    amplitude: 0.0,
                    ..exc(Waveform::Step)
                },
                "amplitude",
            ),
            (
                Excitation {
                    level: f64::NAN,
                    ..exc(Waveform::Step)
                },
                "level",
            ),
            (
                Excitation {
                    duration: -1.0,
                    ..exc(Waveform::Step)
                },
                "duration",
            ),
            (
                Excitation {
                    settle: f64::INFINITY,
                    ..exc(Waveform::Step)
                },
                "settle",
            ),
            (exc(Waveform::Chirp { f0: 2.0, f1: 1.0 }), "f1"),
        ];
        for (e, field) in cases {
            let err = e.validate().unwrap_err();
            assert!(
                matches!(&err, ExcitationError::OutOfRange { field: f, .. } if *f == field),
                "{err}"
            );
        }
        let p = Plan {
            excitation: exc(Waveform::Step),
            joints: 0,
            wheels: Wheels::All,
        };
        assert!(p.validate().unwrap_err().to_string().contains("joints"));
    }

    #[test]
    fn plans_serialise_with_their_names() {
        let p = Plan {
            excitation: exc(Waveform::Prbs {
                bit_period: 0.05,
                order: 7,
            }),
            joints: 2,
            wheels: Wheels::OneAtATime,
        };
        let j = serde_json::to_value(p).unwrap();
        assert_eq!(j["excitation"]["waveform"]["kind"], "prbs");
        assert_eq!(j["wheels"], "one_at_a_time");
        let back: Plan = serde_json::from_value(j).unwrap();
        assert_eq!(back, p);
    }
}
