//! Synthetic records from a known plant: for tutorials, benches and the demo.
//!
//! `y = y0 + k x(t) + noise`, with `x` from [`crate::model::unit_response`]
//! (`tandem_plant`'s delay-line simulator on uniform grids, merged events otherwise), not
//! from the estimator's own recursion. The accuracy tests do not use this generator: they
//! build records by superposing closed-form step responses (`tests/common`).

use tandem_plant::Fopdt;

use crate::data::Dataset;
use crate::model::unit_response;
use crate::IdentError;
use tandem_plant::noise::SplitMix64;

/// Excitation signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// One step of `amplitude` at `step_time`.
    Step,
    /// A staircase of 8 random levels in `[−amplitude, amplitude]` (multi-level input).
    Steps,
    /// Pseudo-random binary sequence `±amplitude`, switching decided every `prbs_period`.
    Prbs,
}

impl std::str::FromStr for Signal {
    type Err = IdentError;
    fn from_str(s: &str) -> Result<Self, IdentError> {
        match s {
            "step" => Ok(Signal::Step),
            "steps" => Ok(Signal::Steps),
            "prbs" => Ok(Signal::Prbs),
            other => Err(IdentError::UnknownSignal {
                name: crate::data::quote(other),
            }),
        }
    }
}

/// What to synthesise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SynthSpec {
    /// The true plant.
    pub plant: Fopdt,
    /// Excitation.
    pub signal: Signal,
    /// Record length \[s\].
    pub duration: f64,
    /// Nominal sample period \[s\].
    pub sample_period: f64,
    /// Input amplitude \[V\] (deviation from `u0`).
    pub amplitude: f64,
    /// Input operating point \[V\].
    pub u0: f64,
    /// Output offset \[rad/s\].
    pub y0: f64,
    /// Standard deviation of white Gaussian output noise \[rad/s\].
    pub noise: f64,
    /// Seed of the noise, the levels and the jitter.
    pub seed: u64,
    /// Sample-time jitter as a fraction of the period, in `[0, 0.45]` (0: uniform grid).
    pub jitter: f64,
    /// Time of the (first) input change \[s\] (default 10 % of the duration).
    pub step_time: Option<f64>,
    /// PRBS decision period \[s\] (default 2 % of the duration).
    pub prbs_period: Option<f64>,
}

impl SynthSpec {
    /// A unit step record with defaults: 1.5 s at 1 kHz, no noise, no offsets.
    #[must_use]
    pub fn step(plant: Fopdt) -> Self {
        Self {
            plant,
            signal: Signal::Step,
            duration: 1.5,
            sample_period: 1e-3,
            amplitude: 1.0,
            u0: 0.0,
            y0: 0.0,
            noise: 0.0,
            seed: 1,
            jitter: 0.0,
            step_time: None,
            prbs_period: None,
        }
    }
}

fn bad(field: &'static str, value: f64, accepted: &'static str) -> IdentError {
    IdentError::SynthParam {
        field,
        value,
        accepted,
    }
}

/// Largest record synthesised \[samples\].
pub const MAX_SYNTH_SAMPLES: usize = 10_000_000;

/// Generate the record. Errors name the [`SynthSpec`] field (`duration`, `sample_period`,
/// `amplitude`, `u0`, `y0`, `noise`, `jitter`, `step_time`, `prbs_period`, `T`).
pub fn synthesize(s: &SynthSpec) -> Result<Dataset, IdentError> {
    let fin = |field: &'static str, v: f64| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bad(field, v, "must be a finite number"))
        }
    };
    if fin("duration", s.duration)? <= 0.0 {
        return Err(bad("duration", s.duration, "must be > 0 s"));
    }
    if fin("sample_period", s.sample_period)? <= 0.0 {
        return Err(bad("sample_period", s.sample_period, "must be > 0 s"));
    }
    let ratio = s.duration / s.sample_period;
    if !(9.0..MAX_SYNTH_SAMPLES as f64).contains(&ratio) {
        return Err(bad(
            "sample_period",
            s.sample_period,
            "duration / sample_period must give 10 to 1e7 samples",
        ));
    }
    let n = ratio.floor() as usize + 1;
    if fin("amplitude", s.amplitude)? == 0.0 {
        return Err(bad(
            "amplitude",
            s.amplitude,
            "must be non-zero (an unchanging input identifies nothing)",
        ));
    }
    fin("u0", s.u0)?;
    fin("y0", s.y0)?;
    if fin("noise", s.noise)? < 0.0 {
        return Err(bad(
            "noise",
            s.noise,
            "the noise standard deviation must be >= 0",
        ));
    }
    if !(0.0..=0.45).contains(&fin("jitter", s.jitter)?) {
        return Err(bad(
            "jitter",
            s.jitter,
            "must be in [0, 0.45] sample periods",
        ));
    }
    if s.plant.is_unstable() {
        return Err(bad(
            "T",
            s.plant.t(),
            "synthetic open-loop records need a stable plant (T > 0)",
        ));
    }
    let step_time = s.step_time.unwrap_or(0.1 * s.duration);
    if !(0.0..s.duration).contains(&fin("step_time", step_time)?) {
        return Err(bad(
            "step_time",
            step_time,
            "must be in [0, duration) so that the input changes",
        ));
    }
    let prbs = match s.prbs_period {
        Some(p) if fin("prbs_period", p)? >= s.sample_period => p,
        Some(p) => {
            return Err(bad(
                "prbs_period",
                p,
                "must be >= the sample period (one decision per sample at most)",
            ))
        }
        None => (0.02 * s.duration).max(s.sample_period),
    };
    let mut rng = SplitMix64::new(s.seed);
    let t: Vec<f64> = (0..n)
        .map(|i| {
            let j = if i == 0 {
                0.0
            } else {
                s.jitter * (2.0 * rng.uniform() - 1.0)
            };
            (i as f64 + j) * s.sample_period
        })
        .collect();
    let levels: Vec<f64> = (0..8)
        .map(|i| {
            if i == 0 {
                0.0
            } else {
                s.amplitude * (2.0 * rng.uniform() - 1.0)
            }
        })
        .collect();
    let mut bits = SplitMix64::new(s.seed ^ 0x5EED);
    let mut prbs_state = 1.0;
    let mut next_decision = step_time;
    let du: Vec<f64> = t
        .iter()
        .map(|&ti| match s.signal {
            Signal::Step => {
                if ti >= step_time {
                    s.amplitude
                } else {
                    0.0
                }
            }
            Signal::Steps => {
                let seg = ((ti - step_time) / ((s.duration - step_time) / 7.0)).floor();
                if ti < step_time {
                    0.0
                } else {
                    levels[(seg as usize + 1).min(7)]
                }
            }
            Signal::Prbs => {
                if ti < step_time {
                    0.0
                } else {
                    while ti >= next_decision {
                        if bits.uniform() < 0.5 {
                            prbs_state = -prbs_state;
                        }
                        next_decision += prbs;
                    }
                    prbs_state * s.amplitude
                }
            }
        })
        .collect();
    let mut x = Vec::new();
    unit_response(&t, &du, s.plant.h(), s.plant.t(), &mut x);
    let y: Vec<f64> = x
        .iter()
        .map(|xi| s.y0 + s.plant.k() * xi + s.noise * rng.normal())
        .collect();
    let u: Vec<f64> = du.iter().map(|d| s.u0 + d).collect();
    Dataset::new(t, u, y, "synthetic")
}

/// The record as CSV with columns `time,input,output`.
#[must_use]
pub fn to_csv(d: &Dataset) -> String {
    let mut s = String::with_capacity(d.len() * 48);
    s.push_str("time,input,output\n");
    for i in 0..d.len() {
        s.push_str(&format!(
            "{:.9},{:.9e},{:.9e}\n",
            d.t()[i],
            d.u()[i],
            d.y()[i]
        ));
    }
    s
}
