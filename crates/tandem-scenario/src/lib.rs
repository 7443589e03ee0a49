//! Scenario files for the formation simulation (TOML, every table `deny_unknown_fields`).
//!
//! The schema is made of the domain types themselves: the trajectory is a
//! [`tandem_robot::PlanarPath`], the desired distance and bearing are
//! [`tandem_robot::Scalar`]s, the formation gains a [`tandem_robot::FormationGains`] and
//! each wheel plant a [`tandem_plant::Fopdt`], so serde checks kinds, fields and ranges and
//! names what it refuses.
//!
//! [`Scenario::parse`] reads a file's text, [`Scenario::parse_with_overrides`] applies
//! `--set KEY=VALUE` edits to the parsed document, [`Scenario::builtin`] is the paper's system
//! ([`DEFAULT_TOML`]), and [`Scenario::validate`] checks every value, designs each wheel's PI
//! and returns a [`ValidScenario`] ready to simulate. Units: SI and radians.
//!
//! ```
//! use tandem_scenario::Scenario;
//!
//! let scn = Scenario::parse_with_overrides(
//!     tandem_scenario::DEFAULT_TOML,
//!     &["simulation.duration=5".into(), "evaluation.settling_time=1".into()],
//! )?;
//! let valid = scn.validate()?;
//! assert_eq!(valid.steps(), 5000);
//! // PI-sigma on the paper's right wheel (eq. (3)): Kp = 0.2384 V/(rad/s).
//! assert!((valid.designs()[0].kp - 0.2384).abs() < 1e-4);
//! # Ok::<(), tandem_scenario::ScenarioError>(())
//! ```
#![warn(missing_docs)]

mod build;
mod overrides;

use serde::{Deserialize, Serialize};
use tandem_plant::Fopdt;
use tandem_robot::shape::Orientation;
use tandem_robot::strict;
use tandem_robot::{InnerLoop, PlanarPath, Scalar};
use thiserror::Error;

pub use build::{ValidRun, ValidScenario, WheelDesign};

/// The built-in default scenario (the paper's two-robot formation).
pub const DEFAULT_TOML: &str = include_str!("default.toml");

/// Largest scenario text accepted \[bytes\]: a scenario is a few kilobytes, waypoint tables
/// included; the bound keeps a device or FIFO from exhausting memory.
pub const MAX_SCENARIO_BYTES: u64 = 4 * 1024 * 1024;

/// Why a scenario cannot be used.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// Invalid TOML, a value of the wrong type or range, or an unknown key, at a place in
    /// the text.
    #[error("line {line}, column {column} (`{snippet}`): {message}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// The line's text, trimmed and shortened.
        snippet: String,
        /// What is wrong (one line).
        message: String,
    },
    /// The document is valid TOML but not a scenario, with no position (after overrides).
    #[error("{0}")]
    Schema(String),
    /// An override `KEY=VALUE` that cannot be applied.
    #[error("--set {spec}: {reason}")]
    Override {
        /// The override as given.
        spec: String,
        /// Why.
        reason: String,
    },
    /// A value outside its physical range; its name is the scenario key.
    #[error(transparent)]
    Robot(#[from] tandem_robot::RobotError),
    /// A wheel's PI could not be designed.
    #[error("{key}: {source}")]
    Tuning {
        /// The robot's wheel key (`robots[0] (r1).right_wheel`).
        key: String,
        /// The tuning error.
        source: tandem_tuning::TuningError,
    },
    /// Anything else, with the key it concerns.
    #[error("{key}: {reason}")]
    Invalid {
        /// The key.
        key: String,
        /// Why.
        reason: String,
    },
    /// The scenario text is larger than [`MAX_SCENARIO_BYTES`].
    #[error("the scenario is larger than the bound of {max} bytes")]
    TooLarge {
        /// The bound \[bytes\].
        max: u64,
    },
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// `[simulation]`.
    pub simulation: Simulation,
    /// `[output]`.
    #[serde(default)]
    pub output: Output,
    /// `[trajectory]`: the desired path of the formation centre.
    pub trajectory: PlanarPath,
    /// `[formation]`.
    pub formation: Formation,
    /// `[evaluation]`.
    #[serde(default)]
    pub evaluation: Evaluation,
    /// `[safety]`: the collision-avoidance filter (off by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<Safety>,
    /// `[[robots]]`: two for a pair, two or more for a shape.
    pub robots: Vec<Robot>,
}

/// `[safety]`: control barrier functions on every pair of bodies ([`tandem_robot::safety`]).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Safety {
    /// Turn the filter on.
    #[serde(default)]
    pub enabled: bool,
    /// Clearance kept beyond the sum of the body radii \[m\] (default 0.05).
    #[serde(default = "default_margin")]
    pub margin: f64,
    /// Barrier decay rate γ \[1/s\] (default 2.0: well below 1/(h + T) of the paper's
    /// wheels, so the margin absorbs the wheel loops' lag).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
}

fn default_margin() -> f64 {
    0.05
}
fn default_gamma() -> f64 {
    2.0
}

/// `[formation] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FormationKind {
    /// The paper's two-robot law, eq. (7): `distance` and `bearing` (the default).
    #[default]
    Pair,
    /// N ≥ 2 robots holding their `offset`s in the formation frame ([`tandem_robot::shape`]).
    Shape,
}

/// `[[robots]] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotKind {
    /// Differential drive, controlled at an off-axle point (the default).
    #[default]
    Differential,
    /// Car-like (bicycle model), controlled at a point ahead of the rear axle.
    Ackermann,
}

/// Formation gains: one number for every coordinate, or a list.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum Gains {
    /// The same gain for every coordinate \[1/s\].
    All(f64),
    /// One per coordinate \[1/s\].
    Each(Vec<f64>),
}

impl Gains {
    /// The numbers given.
    #[must_use]
    pub fn values(&self) -> Vec<f64> {
        match self {
            Self::All(k) => vec![*k],
            Self::Each(v) => v.clone(),
        }
    }
}

/// Anti-windup of every wheel PI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AntiWindupRule {
    /// Conditional integration (clamping), the default.
    #[default]
    Conditional,
    /// Back-calculation with tracking time `Tt = Ti` (Åström & Hägglund 2006, §3.5).
    BackCalculation,
    /// None: the textbook linear PI, which winds up.
    None,
}

/// `[simulation]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// Simulated time \[s\].
    pub duration: f64,
    /// Integration step \[s\].
    pub step: f64,
    /// Control period \[s\] (default: `step`), a whole multiple of `step`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control_period: Option<f64>,
    /// `"pi"` (default) or `"ideal"`.
    #[serde(default = "default_inner")]
    pub inner_loop: InnerLoop,
    /// Seed of the measurement noise (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Wheel PI anti-windup (default conditional integration).
    #[serde(default)]
    pub anti_windup: AntiWindupRule,
}

fn default_inner() -> InnerLoop {
    InnerLoop::Pi
}
fn default_seed() -> u64 {
    1
}
fn default_sample() -> f64 {
    0.01
}
fn default_radius() -> f64 {
    0.13
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Period of the rows of `timeseries.csv` \[s\] (default 0.01), a multiple of the step.
    #[serde(default = "default_sample")]
    pub sample_period: f64,
}

impl Default for Output {
    fn default() -> Self {
        Self {
            sample_period: default_sample(),
        }
    }
}

/// `[formation]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Formation {
    /// `"pair"` (default) or `"shape"`.
    #[serde(default)]
    pub kind: FormationKind,
    /// Pair: desired distance D \[m\], a number or a time function.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<Scalar>,
    /// Pair: desired bearing Φ_C \[rad\], a number or a time function.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bearing: Option<Scalar>,
    /// Diagonal of K \[1/s\], all > 0 (Theorem 1). Pair: exactly four, for
    /// `(x_C, y_C, D, Φ_C)`. Shape: one number, or one per coordinate (`2N`); default 1.0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<Gains>,
    /// Shape: the formation heading, `"path"` (the trajectory's tangent, default) or an
    /// angle \[rad\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<Orientation>,
}

/// `[evaluation]`: the settling time and the optional verdict thresholds.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// Errors are also summarised from this time on \[s\] (default 10 % of the duration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_time: Option<f64>,
    /// Max |e_xc|, |e_yc| after settling \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_position_error: Option<f64>,
    /// Max |e_D| after settling \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_distance_error: Option<f64>,
    /// Max |e_Φ| after settling \[rad\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_bearing_error: Option<f64>,
    /// Max fraction of control periods with a saturated wheel.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_saturation_fraction: Option<f64>,
}

/// The PI rule of a robot's wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WheelTuning {
    /// PI-sigma, maximum exponential decay (the default).
    #[default]
    Sigma,
    /// Lambda tuning, eq. (4), with the robot's `lambda` (default 3T).
    Lambda,
    /// Haalman, eq. (5).
    Haalman,
    /// SIMC with the robot's `tau_c` (default h).
    Simc,
    /// AMIGO.
    Amigo,
    /// `right_gains` and `left_gains` given by hand.
    Manual,
}

impl WheelTuning {
    /// The name used in files and JSON.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Sigma => "sigma",
            Self::Lambda => "lambda",
            Self::Haalman => "haalman",
            Self::Simc => "simc",
            Self::Amigo => "amigo",
            Self::Manual => "manual",
        }
    }
}

/// `[[robots]]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Name.
    pub name: String,
    /// `"differential"` (default) or `"ackermann"`.
    #[serde(default)]
    pub kind: RobotKind,
    /// `[x, y, heading]`: point P \[m\] and heading \[rad\], exactly three numbers.
    #[serde(deserialize_with = "strict::array")]
    pub pose: [f64; 3],
    /// Shape formations: `[x, y]` in the formation frame (x forward, y left) \[m\].
    #[serde(
        default,
        deserialize_with = "strict::option_array",
        skip_serializing_if = "Option::is_none"
    )]
    pub offset: Option<[f64; 2]>,
    /// r \[m\]: the wheels' (differential) or the rear wheel's (ackermann) radius.
    pub wheel_radius: f64,
    /// Differential: l \[m\] (2l = wheel separation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_track: Option<f64>,
    /// a \[m\], non-zero: P ahead of the wheel axle (differential) or rear axle (ackermann).
    pub point_offset: f64,
    /// Ackermann: wheelbase L \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheelbase: Option<f64>,
    /// Ackermann: steering angle limit \[rad\], in (0, π/2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steering_angle: Option<f64>,
    /// Ackermann: steering rate limit \[rad/s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steering_rate: Option<f64>,
    /// Ackermann: traction plant, voltage → rear-wheel speed \[(rad/s)/V, s, s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive: Option<Fopdt>,
    /// Ackermann: steering servo plant, voltage → steering angle \[rad/V, s, s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steering: Option<Fopdt>,
    /// \[V\].
    pub voltage_limit: f64,
    /// Body radius for the collision check \[m\] (default 0.13).
    #[serde(default = "default_radius")]
    pub radius: f64,
    /// Wheel PI tuning (default sigma).
    #[serde(default)]
    pub tuning: WheelTuning,
    /// λ \[s\] for `tuning = "lambda"` (default 3T of each wheel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// τc \[s\] for `tuning = "simc"` (default h of each wheel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_c: Option<f64>,
    /// `[Kp, Ki]` of the right wheel for `tuning = "manual"` \[V/(rad/s), V/rad\].
    #[serde(
        default,
        deserialize_with = "strict::option_array",
        skip_serializing_if = "Option::is_none"
    )]
    pub right_gains: Option<[f64; 2]>,
    /// `[Kp, Ki]` of the left wheel for `tuning = "manual"`.
    #[serde(
        default,
        deserialize_with = "strict::option_array",
        skip_serializing_if = "Option::is_none"
    )]
    pub left_gains: Option<[f64; 2]>,
    /// Differential: right wheel plant (design).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_wheel: Option<Fopdt>,
    /// Differential: left wheel plant (design).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_wheel: Option<Fopdt>,
    /// Simulated right wheel, when it differs from the design plant (plant mismatch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_wheel_actual: Option<Fopdt>,
    /// Simulated left wheel, when it differs from the design plant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_wheel_actual: Option<Fopdt>,
    /// White noise on each measured wheel speed \[rad/s\] (default 0).
    #[serde(default)]
    pub speed_noise: f64,
}

impl Scenario {
    /// Parse a scenario's TOML text. Errors give the line and column, on one line.
    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        if text.len() as u64 > MAX_SCENARIO_BYTES {
            return Err(ScenarioError::TooLarge {
                max: MAX_SCENARIO_BYTES,
            });
        }
        toml::from_str(text).map_err(|e| syntax_error(text, &e))
    }

    /// Parse a scenario's TOML text, then apply overrides `key=value` to the parsed
    /// document in place (see [`overrides`](Scenario::parse_with_overrides)); `key` is a dotted
    /// path (`simulation.duration`, `robots.1.tuning`, `formation.gains`), `value` one TOML
    /// value (`20.0`, `[2.0, 2.0, 1.0, 1.0]`, `"ideal"`), or a bare word taken as a string.
    /// Every override must name an existing key, so a typo is an error. The file must be a
    /// valid scenario on its own, so errors in it keep their line and column.
    pub fn parse_with_overrides(text: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        let scenario = Self::parse(text)?;
        if overrides.is_empty() {
            return Ok(scenario);
        }
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| syntax_error(text, &e))?;
        for o in overrides {
            overrides::apply(&mut doc, o)?;
        }
        toml::Value::Table(doc)
            .try_into()
            .map_err(|e: toml::de::Error| {
                ScenarioError::Schema(format!(
                    "after --set {}: {}",
                    overrides.join(" --set "),
                    one_line(e.message())
                ))
            })
    }

    /// The built-in default scenario.
    pub fn builtin() -> Result<Self, ScenarioError> {
        Self::parse(DEFAULT_TOML)
    }
}

/// A TOML error as one line with its position.
fn syntax_error(text: &str, e: &toml::de::Error) -> ScenarioError {
    let message = one_line(e.message());
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            let text_line = text.lines().nth(line - 1).unwrap_or("");
            let text_line = text_line.split('#').next().unwrap_or("").trim();
            let snippet = if text_line.chars().count() > 60 {
                format!("{}...", text_line.chars().take(60).collect::<String>())
            } else {
                text_line.to_string()
            };
            ScenarioError::Syntax {
                line,
                column,
                snippet,
                message,
            }
        }
        None => ScenarioError::Schema(message),
    }
}

/// Newlines folded, and at most 300 characters.
fn one_line(s: &str) -> String {
    let s = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if s.chars().count() > 300 {
        format!("{}...", s.chars().take(300).collect::<String>())
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn default_parses_and_builds() {
        let s = Scenario::builtin().unwrap();
        let valid = s.validate().unwrap();
        let designs = valid.designs();
        assert_eq!(designs.len(), 4);
        assert_eq!(valid.steps(), 200_000);
        // PI-sigma of seed-right, as in `tandem tune`.
        assert_abs_diff_eq!(designs[0].kp, 0.2384, epsilon = 1e-4);
    }

    fn err(text: &str) -> String {
        match Scenario::parse(text).and_then(|s| s.validate().map(|_| ())) {
            Ok(()) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn bad_scenarios_name_the_problem() {
        let e = err("[simulation\nduration = 1");
        assert!(e.contains("line 1"), "{e}");
        let e = err(&DEFAULT_TOML.replace("seed = 1 ", "seed = 1\nfoo = 2 "));
        assert!(e.contains("unknown field `foo`"), "{e}");
        let e = err(&DEFAULT_TOML.replacen("point_offset = 0.1", "point_offset = 0.0", 1));
        assert!(e.contains("point_offset"), "{e}");
        let e = err(&DEFAULT_TOML.replace(
            "gains = [1.0, 1.0, 1.0, 1.0]",
            "gains = [1.0, -1.0, 1.0, 1.0]",
        ));
        assert!(e.contains("gains[1]") && e.contains("Theorem 1"), "{e}");
        let e = err(&DEFAULT_TOML.replace("pose = [0.05, 0.3, 0.0]", "pose = [-0.1, -0.35, 0.0]"));
        assert!(e.contains("same point"), "{e}");
        let e = err(&DEFAULT_TOML.replace("step = 0.001 ", "step = -0.001 "));
        assert!(e.contains("simulation.step"), "{e}");
        let e = err(&DEFAULT_TOML.replace("duration = 200.0", "duration = nan"));
        assert!(e.contains("simulation.duration"), "{e}");
        let e = err(&DEFAULT_TOML.replacen("wheel_radius = 0.035", "wheel_radius = 0.0", 1));
        assert!(e.contains("wheel_radius"), "{e}");
        let e = err(&DEFAULT_TOML.replacen("radius = 0.13", "radius = -1", 1));
        assert!(e.contains("radius"), "{e}");
        let e = err(&DEFAULT_TOML.replace("control_period = 0.001", "control_period = 0.0015"));
        assert!(
            e.contains("control_period") && e.contains("multiple"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("tuning = \"sigma\"", "tuning = \"pid\"", 1));
        assert!(
            e.contains("unknown variant `pid`") && e.contains("`manual`"),
            "{e}"
        );
        let three = format!(
            "{DEFAULT_TOML}\n{}",
            &DEFAULT_TOML[DEFAULT_TOML.rfind("[[robots]]").unwrap()..]
        )
        .replace(
            "name = \"r2\"\npose = [0.05, 0.3, 0.0]",
            "name = \"r3\"\npose = [1.0, 1.0, 0.0]",
        );
        let e = err(&three);
        assert!(
            e.contains("exactly two robots") && e.contains("got 3"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replace("duration = 200.0", "duration = 1e5"));
        assert!(
            e.contains("sample_period") && e.contains("exceed the bound"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("h = 0.084", "h = -0.084", 1));
        assert!(e.contains("right_wheel"), "{e}");
    }

    #[test]
    fn regression_issue7_array_lengths_are_exact() {
        let e = err(&DEFAULT_TOML.replace(
            "gains = [1.0, 1.0, 1.0, 1.0]",
            "gains = [1.0, 1.0, 1.0, 1.0, 9.0]",
        ));
        assert!(e.contains("4 numbers, got 5"), "{e}");
        let manual = DEFAULT_TOML.replacen(
            "tuning = \"sigma\"",
            "tuning = \"manual\"\nright_gains = [0.2, 4.0, 1.0]\nleft_gains = [0.15, 3.5]",
            1,
        );
        let e = err(&manual);
        assert!(
            e.contains("2 numbers, got 3") && e.starts_with("line 4"),
            "{e}"
        );
        let e = err(&DEFAULT_TOML.replacen("pose = [-0.1, -0.35, 0.0]", "pose = [-0.1, -0.35]", 1));
        assert!(e.contains("3 numbers, got 2"), "{e}");
    }

    #[test]
    fn regression_issue7_sample_period_longer_than_duration_refused() {
        let e = err(&DEFAULT_TOML.replace("sample_period = 0.01", "sample_period = 300.0"));
        assert!(
            e.contains("output.sample_period") && e.contains("<= duration"),
            "{e}"
        );
    }

    #[test]
    fn regression_issue7_huge_pose_named() {
        let e =
            err(&DEFAULT_TOML.replacen("pose = [-0.1, -0.35, 0.0]", "pose = [1e300, 0.0, 0.0]", 1));
        assert!(e.contains("robots[0] (r1).pose[0]"), "{e}");
    }

    #[test]
    fn regression_issue7_sample_period_advice_is_accepted() {
        let text = DEFAULT_TOML
            .replace("duration = 200.0", "duration = 20000.0")
            .replace("sample_period = 0.01", "sample_period = 0.001");
        let e = err(&text);
        let advice: f64 = e
            .rsplit("at least ")
            .next()
            .and_then(|s| s.trim_end_matches(" s").parse().ok())
            .unwrap_or_else(|| panic!("no advice in: {e}"));
        let ok = text.replace(
            "sample_period = 0.001",
            &format!("sample_period = {advice}"),
        );
        Scenario::parse(&ok).unwrap().validate().unwrap();
        let step_below = advice - 0.001;
        let bad = text.replace(
            "sample_period = 0.001",
            &format!("sample_period = {step_below}"),
        );
        assert!(err(&bad).contains("exceed the bound"));
    }

    #[test]
    fn regression_issue7_errors_are_one_line() {
        for text in [
            "[simulation\nduration = 1".to_string(),
            DEFAULT_TOML.replace("seed = 1 ", "seed = 1\nfoo = 2 "),
            DEFAULT_TOML.replace("kind = \"sine\"", "kind = \"spiral\""),
            DEFAULT_TOML.replacen("h = 0.084", "h = -0.084", 1),
        ] {
            let e = err(&text);
            assert!(!e.contains('\n') && e.starts_with("line "), "{e}");
        }
        let e = err(&DEFAULT_TOML.replace("kind = \"sine\"", "kind = \"spiral\""));
        assert!(e.contains("spiral") && e.contains("lemniscate"), "{e}");
    }

    #[test]
    fn regression_issue7_set_errors_name_the_override() {
        let e = Scenario::parse_with_overrides(
            DEFAULT_TOML,
            &["simulation.inner_loop=perfect".to_string()],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--set simulation.inner_loop=perfect") && e.contains("perfect"),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
        // An error in the file itself keeps its position, with or without overrides.
        let bad = DEFAULT_TOML.replace("seed = 1 ", "seed = 1\nfoo = 2 ");
        let e = Scenario::parse_with_overrides(&bad, &["simulation.duration=20".to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("line 12, column 1") && e.contains("foo"),
            "{e}"
        );
    }

    #[test]
    fn manual_gains_and_rule_parameters() {
        let manual = DEFAULT_TOML.replacen(
            "tuning = \"sigma\"",
            "tuning = \"manual\"\nright_gains = [0.2, 4.0]\nleft_gains = [0.15, 3.5]",
            1,
        );
        let v = Scenario::parse(&manual).unwrap().validate().unwrap();
        let d = v.designs();
        assert_eq!(d[0].method, "manual");
        assert_abs_diff_eq!(d[0].kp, 0.2, epsilon = 1e-15);
        assert_abs_diff_eq!(d[1].ki, 3.5, epsilon = 1e-15);
        let unstable = manual.replace("right_gains = [0.2, 4.0]", "right_gains = [2.0, 40.0]");
        let e = err(&unstable);
        assert!(e.contains("right_gains") && e.contains("stabilise"), "{e}");
        let missing = DEFAULT_TOML.replacen("tuning = \"sigma\"", "tuning = \"manual\"", 1);
        assert!(err(&missing).contains("right_gains"));
        let lam = DEFAULT_TOML.replacen(
            "tuning = \"sigma\"",
            "tuning = \"lambda\"\nlambda = 0.05",
            1,
        );
        let v = Scenario::parse(&lam).unwrap().validate().unwrap();
        let d = v.designs();
        // Kc = T / (k (h + λ)) with λ = 0.05 on seed-right.
        let kc = 0.056 / (1.0646 * (0.084 + 0.05));
        approx::assert_relative_eq!(d[0].kp, kc, max_relative = 1e-12);
        let stray =
            DEFAULT_TOML.replacen("tuning = \"sigma\"", "tuning = \"sigma\"\ntau_c = 0.1", 1);
        assert!(err(&stray).contains("tau_c"));
    }

    #[test]
    fn overrides_set_existing_keys_only() {
        let sets = [
            "simulation.duration=20".to_string(),
            "simulation.inner_loop=ideal".to_string(),
            "robots.1.tuning=\"lambda\"".to_string(),
            "formation.gains=[2.0, 2.0, 1.0, 1.0]".to_string(),
        ];
        let s = Scenario::parse_with_overrides(DEFAULT_TOML, &sets).unwrap();
        assert_abs_diff_eq!(s.simulation.duration, 20.0, epsilon = 1e-12);
        assert_eq!(s.simulation.inner_loop, InnerLoop::Ideal);
        assert_eq!(s.robots[1].tuning, WheelTuning::Lambda);
        assert_eq!(
            s.formation.gains,
            Some(Gains::Each(vec![2.0, 2.0, 1.0, 1.0]))
        );
        for (bad, want) in [
            ("simulation.durration=3", "durration"),
            ("robots.5.tuning=sigma", "'5'"),
            ("nonsense", "KEY=VALUE"),
            ("simulation.duration=\"long\"", "duration"),
        ] {
            let e = Scenario::parse_with_overrides(DEFAULT_TOML, &[bad.to_string()])
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{bad}: {e}");
        }
    }

    #[test]
    fn scalar_functions_and_every_trajectory_kind() {
        for traj in [
            "kind = \"line\"\nvelocity = [0.1, 0.0]",
            "kind = \"circle\"\nradius = 2.0\nomega = 0.05",
            "kind = \"lemniscate\"\nscale = 2.0\nomega = 0.05",
            "kind = \"waypoints\"\npoints = [[0, 0, 0], [50, 3, 1], [100, 5, 0]]",
        ] {
            let text = DEFAULT_TOML.replace(
                "kind = \"sine\"\nspeed = 0.1\namplitude = 0.5\nomega = 0.1",
                traj,
            );
            let text = text.replace(
                "distance = 0.5  ",
                "distance = { kind = \"sine\", offset = 0.5, amplitude = 0.1, omega = 0.2 }  ",
            );
            Scenario::parse(&text).unwrap().validate().unwrap();
        }
        let e = err(&DEFAULT_TOML.replace("omega = 0.1\n", "omega = 0.1\nradius = 3\n"));
        assert!(e.contains("radius"), "{e}");
    }
}
