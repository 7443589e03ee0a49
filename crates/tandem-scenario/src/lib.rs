//! Scenario files for the formation simulation (TOML, every table `deny_unknown_fields`).
//!
//! [`Scenario::parse`] reads a file's text, [`Scenario::builtin`] is the paper's system
//! ([`DEFAULT_TOML`], printed by `tandem scenario`), and [`Scenario::build`] validates every
//! value, designs each wheel's PI on its plant and returns the
//! [`tandem_robot::CascadeConfig`] to simulate. Units: SI and radians.
#![warn(missing_docs)]

use serde::{Deserialize, Serialize};
use tandem_pi::AntiWindup;
use tandem_plant::Fopdt;
use tandem_robot::cascade::{RobotSetup, Thresholds, WheelSetup};
use tandem_robot::{
    CascadeConfig, DiffDrive, FormationGains, InnerLoop, PlanarPath, Scalar, Spline,
};
use tandem_tuning::closed_loop::is_sigma_stable;
use tandem_tuning::rules::{tune, Method};
use thiserror::Error;

/// The built-in default scenario (the paper's two-robot formation).
pub const DEFAULT_TOML: &str = include_str!("default.toml");

/// Why a scenario cannot be used.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// Invalid TOML or a value of the wrong type, or an unknown key (the message gives the
    /// line and column, and for unknown keys their name and the accepted ones).
    #[error("{0}")]
    Toml(String),
    /// A value outside its physical range.
    #[error(transparent)]
    Robot(#[from] tandem_robot::RobotError),
    /// A wheel's PI could not be designed.
    #[error("{robot}.{wheel}: {source}")]
    Tuning {
        /// Robot name.
        robot: String,
        /// `right_wheel` or `left_wheel`.
        wheel: &'static str,
        /// The tuning error.
        source: tandem_tuning::TuningError,
    },
    /// A plant with invalid parameters.
    #[error("{field}: {source}")]
    Plant {
        /// Where it appears.
        field: String,
        /// What is wrong.
        source: tandem_plant::PlantError,
    },
    /// Anything else, with the key it concerns.
    #[error("{key}: {reason}")]
    Invalid {
        /// The key.
        key: String,
        /// Why.
        reason: String,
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
    pub trajectory: Trajectory,
    /// `[formation]`.
    pub formation: Formation,
    /// `[evaluation]`.
    #[serde(default)]
    pub evaluation: Evaluation,
    /// `[[robots]]`: exactly two.
    pub robots: Vec<Robot>,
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
    pub inner_loop: String,
    /// Seed of the measurement noise (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Wheel PI anti-windup: `"conditional"` (default), `"back-calculation"` (tracking time
    /// `Ti`) or `"none"`.
    #[serde(default = "default_aw")]
    pub anti_windup: String,
}

fn default_inner() -> String {
    "pi".into()
}
fn default_seed() -> u64 {
    1
}
fn default_aw() -> String {
    "conditional".into()
}
fn default_sample() -> f64 {
    0.01
}
fn default_radius() -> f64 {
    0.13
}
fn default_tuning() -> String {
    "sigma".into()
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

/// `[trajectory]`, selected by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Trajectory {
    /// `x = x0 + speed t`, `y = y0 + amplitude sin(omega t)` (the paper).
    Sine {
        /// m/s.
        speed: f64,
        /// m.
        amplitude: f64,
        /// rad/s.
        omega: f64,
        /// `[x0, y0]` m (default origin).
        #[serde(default)]
        start: [f64; 2],
    },
    /// `c = start + velocity t`.
    Line {
        /// m.
        #[serde(default)]
        start: [f64; 2],
        /// m/s.
        velocity: [f64; 2],
    },
    /// `c = center + radius (cos(omega t + phase), sin(omega t + phase))`.
    Circle {
        /// m.
        #[serde(default)]
        center: [f64; 2],
        /// m.
        radius: f64,
        /// rad/s.
        omega: f64,
        /// rad.
        #[serde(default)]
        phase: f64,
    },
    /// Lemniscate of Gerono: `c = center + scale (sin(omega t), sin(omega t) cos(omega t))`.
    Lemniscate {
        /// m.
        #[serde(default)]
        center: [f64; 2],
        /// m.
        scale: f64,
        /// rad/s.
        omega: f64,
    },
    /// `points = [[t, x, y], ...]`, joined by natural cubic splines.
    Waypoints {
        /// `[t (s), x (m), y (m)]` rows, times strictly increasing.
        points: Vec<[f64; 3]>,
    },
}

/// A desired `D` or `Φ_C`: a number, or a time function table.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ScalarSpec {
    /// A constant.
    Value(f64),
    /// A time function.
    Function(ScalarFunction),
}

impl<'de> Deserialize<'de> for ScalarSpec {
    /// A number, or a table read as [`ScalarFunction`] so its own error (a missing or unknown
    /// field, an unknown `kind`) reaches the user instead of "did not match any variant".
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = toml::Value::deserialize(d)?;
        match v {
            toml::Value::Float(x) => Ok(Self::Value(x)),
            toml::Value::Integer(i) => Ok(Self::Value(i as f64)),
            toml::Value::Table(_) => ScalarFunction::deserialize(v)
                .map(Self::Function)
                .map_err(|e| D::Error::custom(e.message())),
            other => Err(D::Error::custom(format!(
                "expected a number or a time-function table {{ kind = \"constant\" | \"line\" | \
                 \"sine\" | \"waypoints\", ... }}, got {}",
                other.type_str()
            ))),
        }
    }
}

/// A scalar time function, selected by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ScalarFunction {
    /// `value`.
    Constant {
        /// The value.
        value: f64,
    },
    /// `start + rate t`.
    Line {
        /// Value at 0.
        start: f64,
        /// Per second.
        rate: f64,
    },
    /// `offset + amplitude sin(omega t + phase)`.
    Sine {
        /// Mean.
        offset: f64,
        /// Amplitude.
        amplitude: f64,
        /// rad/s.
        omega: f64,
        /// rad.
        #[serde(default)]
        phase: f64,
    },
    /// `points = [[t, value], ...]` joined by a natural cubic spline.
    Waypoints {
        /// `[t (s), value]` rows.
        points: Vec<[f64; 2]>,
    },
}

/// `[formation]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Formation {
    /// Desired distance D \[m\].
    pub distance: ScalarSpec,
    /// Desired bearing Φ_C \[rad\].
    pub bearing: ScalarSpec,
    /// Diagonal of K for `(x_C, y_C, D, Φ_C)` \[1/s\], all > 0 (Theorem 1).
    pub gains: [f64; 4],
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

/// A wheel plant `{ k, h, T }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Plant {
    /// Static gain \[(rad/s)/V\].
    pub k: f64,
    /// Dead time \[s\].
    pub h: f64,
    /// Time constant \[s\].
    #[serde(rename = "T")]
    pub t: f64,
}

/// `[[robots]]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Name.
    pub name: String,
    /// `[x, y, heading]`: point P \[m\] and heading \[rad\].
    pub pose: [f64; 3],
    /// r \[m\].
    pub wheel_radius: f64,
    /// l \[m\] (2l = wheel separation).
    pub half_track: f64,
    /// a \[m\], non-zero.
    pub point_offset: f64,
    /// \[V\].
    pub voltage_limit: f64,
    /// Body radius for the collision check \[m\] (default 0.13).
    #[serde(default = "default_radius")]
    pub radius: f64,
    /// Wheel PI tuning: sigma (default), lambda, haalman, simc, amigo, or manual (then
    /// `right_gains` and `left_gains` are required).
    #[serde(default = "default_tuning")]
    pub tuning: String,
    /// λ \[s\] for `tuning = "lambda"` (default 3T of each wheel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// τc \[s\] for `tuning = "simc"` (default h of each wheel).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_c: Option<f64>,
    /// `[Kp, Ki]` of the right wheel for `tuning = "manual"` \[V/(rad/s), V/rad\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_gains: Option<[f64; 2]>,
    /// `[Kp, Ki]` of the left wheel for `tuning = "manual"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_gains: Option<[f64; 2]>,
    /// Right wheel plant (design).
    pub right_wheel: Plant,
    /// Left wheel plant (design).
    pub left_wheel: Plant,
    /// Simulated right wheel, when it differs from the design plant (plant mismatch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_wheel_actual: Option<Plant>,
    /// Simulated left wheel, when it differs from the design plant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_wheel_actual: Option<Plant>,
    /// White noise on each measured wheel speed \[rad/s\] (default 0).
    #[serde(default)]
    pub speed_noise: f64,
}

/// A wheel's PI design, as reported next to a simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WheelDesign {
    /// Robot name.
    pub robot: String,
    /// `right` or `left`.
    pub wheel: &'static str,
    /// Design plant.
    pub plant: Plant,
    /// Tuning method.
    pub method: &'static str,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// PI-sigma decay rate σ\* \[1/s\], for the sigma method.
    pub sigma_star: Option<f64>,
}

impl Scenario {
    /// Parse a scenario's TOML text.
    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(|e| ScenarioError::Toml(e.to_string().trim().to_string()))
    }

    /// Parse a scenario's TOML text after applying overrides `key=value`, where `key` is a
    /// dotted path (`simulation.duration`, `robots.1.tuning`, `formation.gains`) and `value`
    /// a TOML value (`20.0`, `[2.0, 2.0, 1.0, 1.0]`, `"ideal"`; a bare word is taken as a
    /// string). Every override must name an existing key, so a typo is an error.
    pub fn parse_with_overrides(text: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        if overrides.is_empty() {
            return Self::parse(text);
        }
        let mut doc: toml::Table = toml::from_str(text)
            .map_err(|e| ScenarioError::Toml(e.to_string().trim().to_string()))?;
        for o in overrides {
            apply_override(&mut doc, o)?;
        }
        let text = toml::to_string(&doc).map_err(|e| ScenarioError::Toml(e.to_string()))?;
        Self::parse(&text).map_err(|e| ScenarioError::Invalid {
            key: "--set".into(),
            reason: format!("after the overrides: {e}"),
        })
    }

    /// The built-in default scenario.
    pub fn builtin() -> Result<Self, ScenarioError> {
        Self::parse(DEFAULT_TOML)
    }

    /// Validate, design every wheel PI, and build the simulation input.
    pub fn build(&self) -> Result<(CascadeConfig, Vec<WheelDesign>), ScenarioError> {
        let inv = |key: &str, reason: String| ScenarioError::Invalid {
            key: key.to_string(),
            reason,
        };
        let s = &self.simulation;
        let inner_loop = match s.inner_loop.as_str() {
            "pi" => InnerLoop::Pi,
            "ideal" => InnerLoop::Ideal,
            other => {
                return Err(inv(
                    "simulation.inner_loop",
                    format!("unknown value '{other}': accepted \"pi\" or \"ideal\""),
                ))
            }
        };
        if self.robots.len() != 2 {
            return Err(inv(
                "robots",
                format!(
                    "the formation law of eq. (7) is for exactly two robots, got {}",
                    self.robots.len()
                ),
            ));
        }
        let aw_name = s.anti_windup.as_str();
        if !["conditional", "none", "back-calculation"].contains(&aw_name) {
            return Err(inv(
                "simulation.anti_windup",
                format!(
                    "unknown value '{aw_name}': accepted \"conditional\", \
                     \"back-calculation\" or \"none\""
                ),
            ));
        }
        let mut designs = Vec::new();
        let mut setups = Vec::new();
        for (i, r) in self.robots.iter().enumerate() {
            let key = format!("robots[{i}] ({})", r.name);
            let drive = DiffDrive::new(r.wheel_radius, r.half_track, r.point_offset)
                .map_err(|e| prefix(&key, e))?;
            let rule = match r.tuning.as_str() {
                "manual" => None,
                name => Some(match Method::parse_rule(name) {
                    Ok(Method::Lambda { .. }) => Method::Lambda { lambda: r.lambda },
                    Ok(Method::Simc { .. }) => Method::Simc { tau_c: r.tau_c },
                    Ok(m) => m,
                    Err(_) => {
                        return Err(inv(
                            &format!("{key}.tuning"),
                            format!(
                                "unknown method '{name}': accepted sigma, lambda, haalman, \
                                 simc, amigo, manual"
                            ),
                        ))
                    }
                }),
            };
            for (k, v, used) in [
                ("lambda", r.lambda.is_some(), r.tuning == "lambda"),
                ("tau_c", r.tau_c.is_some(), r.tuning == "simc"),
                ("right_gains", r.right_gains.is_some(), rule.is_none()),
                ("left_gains", r.left_gains.is_some(), rule.is_none()),
            ] {
                if v && !used {
                    return Err(inv(
                        &format!("{key}.{k}"),
                        format!("is not used by tuning = \"{}\"", r.tuning),
                    ));
                }
            }
            let mut wheel = |name: &'static str,
                             design: &Plant,
                             actual: &Option<Plant>|
             -> Result<WheelSetup, ScenarioError> {
                let field = format!("{key}.{name}_wheel");
                let dp = fopdt(design, &field)?;
                let ap = match actual {
                    Some(p) => fopdt(p, &format!("{key}.{name}_wheel_actual"))?,
                    None => dp,
                };
                let method = match (
                    &rule,
                    if name == "right" {
                        r.right_gains
                    } else {
                        r.left_gains
                    },
                ) {
                    (Some(m), _) => *m,
                    (None, Some([kp, ki])) => Method::Manual { kp, ki },
                    (None, None) => {
                        return Err(inv(
                            &format!("{key}.{name}_gains"),
                            "= [Kp, Ki] is required with tuning = \"manual\"".into(),
                        ))
                    }
                };
                let tuning_err = |source| ScenarioError::Tuning {
                    robot: key.clone(),
                    wheel: if name == "right" {
                        "right_wheel"
                    } else {
                        "left_wheel"
                    },
                    source,
                };
                let d = tune(&dp, &method).map_err(tuning_err)?;
                if rule.is_none() {
                    let stable = is_sigma_stable(&dp, &d.gains, 0.0).map_err(tuning_err)?;
                    if !stable {
                        return Err(inv(
                            &format!("{key}.{name}_gains"),
                            format!(
                                "Kp = {}, Ki = {} do not stabilise the {name} wheel's design \
                                 plant (a closed-loop root has Re s >= 0; `tandem region` shows \
                                 the stable gains)",
                                d.gains.kp(),
                                d.gains.ki()
                            ),
                        ));
                    }
                }
                designs.push(WheelDesign {
                    robot: r.name.clone(),
                    wheel: name,
                    plant: *design,
                    method: d.method,
                    kp: d.gains.kp(),
                    ki: d.gains.ki(),
                    sigma_star: d.sigma.map(|sd| sd.sigma_star),
                });
                let anti_windup = match (aw_name, d.gains.ti()) {
                    ("none", _) => AntiWindup::None,
                    // Tracking time Tt = Ti, as Åström & Hägglund (2006, §3.5) suggest.
                    ("back-calculation", Some(ti)) => {
                        AntiWindup::BackCalculation { tracking_time: ti }
                    }
                    _ => AntiWindup::ConditionalIntegration,
                };
                Ok(WheelSetup {
                    design: dp,
                    actual: ap,
                    gains: d.gains,
                    anti_windup,
                })
            };
            let right = wheel("right", &r.right_wheel, &r.right_wheel_actual)?;
            let left = wheel("left", &r.left_wheel, &r.left_wheel_actual)?;
            setups.push(RobotSetup {
                name: r.name.clone(),
                point: [r.pose[0], r.pose[1]],
                heading: r.pose[2],
                drive,
                voltage_limit: r.voltage_limit,
                radius: r.radius,
                right,
                left,
                speed_noise: r.speed_noise,
            });
        }
        let robots: [RobotSetup; 2] = setups
            .try_into()
            .map_err(|_| inv("robots", "exactly two robots are needed".into()))?;
        let gains = FormationGains::new(self.formation.gains)?;
        let ev = &self.evaluation;
        let cfg = CascadeConfig {
            duration: s.duration,
            step: s.step,
            control_period: s.control_period.unwrap_or(s.step),
            sample_period: self.output.sample_period,
            inner_loop,
            trajectory: self.trajectory.to_path()?,
            distance: self.formation.distance.to_scalar("formation.distance")?,
            bearing: self.formation.bearing.to_scalar("formation.bearing")?,
            gains,
            robots,
            settling_time: ev.settling_time.unwrap_or(0.1 * s.duration),
            seed: s.seed,
            thresholds: Thresholds {
                max_position_error: ev.max_position_error,
                max_distance_error: ev.max_distance_error,
                max_bearing_error: ev.max_bearing_error,
                max_saturation_fraction: ev.max_saturation_fraction,
            },
        };
        cfg.validate()?;
        Ok((cfg, designs))
    }
}

/// Set one `key=value` in a parsed document.
fn apply_override(doc: &mut toml::Table, spec: &str) -> Result<(), ScenarioError> {
    let bad = |reason: String| ScenarioError::Invalid {
        key: format!("--set {spec}"),
        reason,
    };
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=VALUE, e.g. simulation.duration=20".into()))?;
    let key = key.trim();
    let raw = raw.trim();
    // A TOML value, or a bare word as a string.
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let Some((last, path)) = parts.split_last() else {
        return Err(bad("empty key".into()));
    };
    let mut cur: &mut toml::Value = doc
        .get_mut(path.first().copied().unwrap_or(last))
        .ok_or_else(|| bad(format!("no key '{}' in the scenario", parts[0])))?;
    if path.is_empty() {
        *cur = value;
        return Ok(());
    }
    for p in &path[1..] {
        cur = step(cur, p).ok_or_else(|| bad(format!("no key '{p}' under '{key}'")))?;
    }
    let slot = step(cur, last).ok_or_else(|| {
        bad(format!(
            "no key '{last}' there: only existing keys can be set (add optional keys to the file)"
        ))
    })?;
    *slot = value;
    Ok(())
}

/// A table's field or an array's element, by name or index.
fn step<'a>(v: &'a mut toml::Value, p: &str) -> Option<&'a mut toml::Value> {
    match v {
        toml::Value::Table(t) => t.get_mut(p),
        toml::Value::Array(a) => p.parse::<usize>().ok().and_then(|i| a.get_mut(i)),
        _ => None,
    }
}

fn prefix(key: &str, e: tandem_robot::RobotError) -> ScenarioError {
    ScenarioError::Invalid {
        key: key.to_string(),
        reason: e.to_string(),
    }
}

fn fopdt(p: &Plant, field: &str) -> Result<Fopdt, ScenarioError> {
    let f = Fopdt::new(p.k, p.h, p.t).map_err(|source| ScenarioError::Plant {
        field: field.to_string(),
        source,
    })?;
    if f.is_unstable() {
        return Err(ScenarioError::Invalid {
            key: field.to_string(),
            reason: format!("T = {} s: wheel plants must be stable (T > 0)", p.t),
        });
    }
    Ok(f)
}

impl Trajectory {
    /// The library path.
    pub fn to_path(&self) -> Result<PlanarPath, ScenarioError> {
        let p = match self {
            Self::Sine {
                speed,
                amplitude,
                omega,
                start,
            } => PlanarPath::Sine {
                start: *start,
                speed: *speed,
                amplitude: *amplitude,
                omega: *omega,
            },
            Self::Line { start, velocity } => PlanarPath::Line {
                start: *start,
                velocity: *velocity,
            },
            Self::Circle {
                center,
                radius,
                omega,
                phase,
            } => PlanarPath::Circle {
                center: *center,
                radius: *radius,
                omega: *omega,
                phase: *phase,
            },
            Self::Lemniscate {
                center,
                scale,
                omega,
            } => PlanarPath::Lemniscate {
                center: *center,
                scale: *scale,
                omega: *omega,
            },
            Self::Waypoints { points } => {
                let t: Vec<f64> = points.iter().map(|p| p[0]).collect();
                let x: Vec<f64> = points.iter().map(|p| p[1]).collect();
                let y: Vec<f64> = points.iter().map(|p| p[2]).collect();
                PlanarPath::Waypoints {
                    x: Spline::new(&t, &x, "trajectory.points")?,
                    y: Spline::new(&t, &y, "trajectory.points")?,
                }
            }
        };
        p.validate()?;
        Ok(p)
    }
}

impl ScalarSpec {
    /// The library time function.
    pub fn to_scalar(&self, key: &str) -> Result<Scalar, ScenarioError> {
        let s = match self {
            Self::Value(v) => Scalar::Constant { value: *v },
            Self::Function(ScalarFunction::Constant { value }) => {
                Scalar::Constant { value: *value }
            }
            Self::Function(ScalarFunction::Line { start, rate }) => Scalar::Line {
                start: *start,
                rate: *rate,
            },
            Self::Function(ScalarFunction::Sine {
                offset,
                amplitude,
                omega,
                phase,
            }) => Scalar::Sine {
                offset: *offset,
                amplitude: *amplitude,
                omega: *omega,
                phase: *phase,
            },
            Self::Function(ScalarFunction::Waypoints { points }) => {
                let t: Vec<f64> = points.iter().map(|p| p[0]).collect();
                let v: Vec<f64> = points.iter().map(|p| p[1]).collect();
                Scalar::Waypoints {
                    spline: Spline::new(&t, &v, &format!("{key}.points"))?,
                }
            }
        };
        s.validate(key)?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_parses_and_builds() {
        let s = Scenario::builtin().unwrap();
        let (cfg, designs) = s.build().unwrap();
        assert_eq!(designs.len(), 4);
        assert!((cfg.duration - 200.0).abs() < 1e-12);
        // PI-sigma of seed-right, as in `tandem tune`.
        assert!((designs[0].kp - 0.2384).abs() < 1e-4, "{:?}", designs[0]);
    }

    fn err(text: &str) -> String {
        match Scenario::parse(text).and_then(|s| s.build().map(|_| ())) {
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
        assert!(e.contains("tuning"), "{e}");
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
        assert!(e.contains("sample_period") && e.contains("memory"), "{e}");
        let e = err(&DEFAULT_TOML.replacen("h = 0.084", "h = -0.084", 1));
        assert!(e.contains("right_wheel"), "{e}");
    }

    #[test]
    fn manual_gains_and_rule_parameters() {
        let manual = DEFAULT_TOML.replacen(
            "tuning = \"sigma\"",
            "tuning = \"manual\"\nright_gains = [0.2, 4.0]\nleft_gains = [0.15, 3.5]",
            1,
        );
        let (_, d) = Scenario::parse(&manual).unwrap().build().unwrap();
        assert_eq!(d[0].method, "manual");
        assert!((d[0].kp - 0.2).abs() < 1e-15 && (d[1].ki - 3.5).abs() < 1e-15);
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
        let (_, d) = Scenario::parse(&lam).unwrap().build().unwrap();
        // Kc = T / (k (h + λ)) with λ = 0.05 on seed-right.
        let kc = 0.056 / (1.0646 * (0.084 + 0.05));
        assert!((d[0].kp - kc).abs() < 1e-12, "{} vs {kc}", d[0].kp);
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
        assert!((s.simulation.duration - 20.0).abs() < 1e-12);
        assert_eq!(s.simulation.inner_loop, "ideal");
        assert_eq!(s.robots[1].tuning, "lambda");
        assert!((s.formation.gains[0] - 2.0).abs() < 1e-12);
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
            Scenario::parse(&text).unwrap().build().unwrap();
        }
        let e = err(&DEFAULT_TOML.replace("omega = 0.1\n", "omega = 0.1\nradius = 3\n"));
        assert!(e.contains("radius"), "{e}");
    }
}
