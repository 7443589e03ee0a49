//! Synthetic records from a known plant: for tests, tutorials and the demo.
//!
//! `y = y0 + k x(t) + noise`, with `x` from the same exact ZOH model the estimator fits
//! ([`crate::model::unit_response`]), so a noise-free record is fitted exactly.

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
            other => Err(IdentError::BadOption {
                name: "--signal",
                reason: format!("unknown signal '{other}' (accepted step, steps, prbs)"),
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

fn opt(name: &'static str, reason: String) -> IdentError {
    IdentError::BadOption { name, reason }
}

/// Generate the record.
pub fn synthesize(s: &SynthSpec) -> Result<Dataset, IdentError> {
    let fin = |name: &'static str, v: f64| {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(opt(name, format!("must be a finite number, got {v}")))
        }
    };
    for (name, v) in [
        ("--duration", s.duration),
        ("--sample-period", s.sample_period),
    ] {
        if fin(name, v)? <= 0.0 {
            return Err(opt(name, format!("must be > 0 s, got {v}")));
        }
    }
    let n = (s.duration / s.sample_period).floor() as usize + 1;
    if !(10..=10_000_000).contains(&n) {
        return Err(opt(
            "--sample-period",
            format!("duration/sample-period gives {n} samples; accepted 10 to 1e7"),
        ));
    }
    if fin("--amplitude", s.amplitude)? == 0.0 {
        return Err(opt(
            "--amplitude",
            "must be non-zero (an unchanging input identifies nothing)".into(),
        ));
    }
    fin("--u0", s.u0)?;
    fin("--y0", s.y0)?;
    if fin("--noise", s.noise)? < 0.0 {
        return Err(opt(
            "--noise",
            format!("the noise standard deviation must be >= 0, got {}", s.noise),
        ));
    }
    if !(0.0..=0.45).contains(&fin("--jitter", s.jitter)?) {
        return Err(opt(
            "--jitter",
            format!("must be in [0, 0.45] sample periods, got {}", s.jitter),
        ));
    }
    if s.plant.is_unstable() {
        return Err(opt(
            "--T",
            "synthetic open-loop records need a stable plant (T > 0)".into(),
        ));
    }
    let step_time = s.step_time.unwrap_or(0.1 * s.duration);
    fin("--step-time", step_time)?;
    let prbs = s
        .prbs_period
        .unwrap_or(0.02 * s.duration)
        .max(s.sample_period);
    fin("--prbs-period", prbs)?;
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
