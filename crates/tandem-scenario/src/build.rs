//! From a parsed [`Scenario`] to a [`ValidScenario`]: every wheel's PI designed, every value
//! checked once, errors named by their scenario key.

use serde::Serialize;
use tandem_pi::AntiWindup;
use tandem_plant::Fopdt;
use tandem_robot::cascade::fleet::{
    AckermannSetup, FleetConfig, FleetLaw, ValidFleet, VehicleSetup,
};
use tandem_robot::cascade::{RobotSetup, Thresholds, WheelSetup};
use tandem_robot::safety::SafetyFilter;
use tandem_robot::shape::{Orientation, ShapeGains, ShapeTarget};
use tandem_robot::{CascadeConfig, DiffDrive, FormationGains, RobotError, ValidCascade};
use tandem_tuning::closed_loop::is_sigma_stable;
use tandem_tuning::rules::{tune, Method};

use crate::{
    AntiWindupRule, FormationKind, Gains, RobotKind, Scenario, ScenarioError, WheelTuning,
};

/// A wheel's PI design, as reported next to a simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WheelDesign {
    /// Robot name.
    pub robot: String,
    /// `right` or `left`.
    pub wheel: &'static str,
    /// Design plant.
    pub plant: Fopdt,
    /// Tuning method.
    pub method: &'static str,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// PI-sigma decay rate σ\* \[1/s\], for the sigma method.
    pub sigma_star: Option<f64>,
}

/// What a valid scenario runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ValidRun {
    /// Two differential robots under the paper's pair law, eq. (7): the cascade of
    /// [`tandem_robot::simulate`], with the paper's outputs.
    Pair(Box<ValidCascade>),
    /// Any other fleet (a shape, a car-like robot, or the safety filter):
    /// [`tandem_robot::cascade::fleet::simulate_fleet`].
    Fleet(Box<ValidFleet>),
}

/// A scenario that passed every check: what to simulate and each actuator's PI design.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidScenario {
    run: ValidRun,
    designs: Vec<WheelDesign>,
}

impl ValidScenario {
    /// What to simulate.
    #[must_use]
    pub fn run(&self) -> &ValidRun {
        &self.run
    }

    /// The checked two-robot cascade, for a pair of differential robots.
    #[must_use]
    pub fn cascade(&self) -> Option<&ValidCascade> {
        match &self.run {
            ValidRun::Pair(c) => Some(c),
            ValidRun::Fleet(_) => None,
        }
    }

    /// The two-robot configuration, for a pair of differential robots.
    #[must_use]
    pub fn config(&self) -> Option<&CascadeConfig> {
        self.cascade().map(ValidCascade::config)
    }

    /// The checked fleet, for every other scenario.
    #[must_use]
    pub fn fleet(&self) -> Option<&ValidFleet> {
        match &self.run {
            ValidRun::Fleet(f) => Some(f),
            ValidRun::Pair(_) => None,
        }
    }

    /// Simulated time \[s\].
    #[must_use]
    pub fn duration(&self) -> f64 {
        match &self.run {
            ValidRun::Pair(c) => c.config().duration,
            ValidRun::Fleet(f) => f.config().duration,
        }
    }

    /// Integration steps.
    #[must_use]
    pub fn steps(&self) -> usize {
        match &self.run {
            ValidRun::Pair(c) => c.steps(),
            ValidRun::Fleet(f) => f.steps(),
        }
    }

    /// Recorded rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        match &self.run {
            ValidRun::Pair(c) => c.rows(),
            ValidRun::Fleet(f) => f.rows(),
        }
    }

    /// Each actuator's PI design, robot by robot (right then left wheel, or drive then
    /// steering).
    #[must_use]
    pub fn designs(&self) -> &[WheelDesign] {
        &self.designs
    }
}

/// The scenario key of a [`CascadeConfig`] field path (see [`RobotError::rename`]).
fn scenario_key(scn: &Scenario, path: &str) -> String {
    let top = [
        ("duration", "simulation.duration"),
        ("step", "simulation.step"),
        ("control_period", "simulation.control_period"),
        ("sample_period", "output.sample_period"),
        ("settling_time", "evaluation.settling_time"),
        ("distance", "formation.distance"),
        ("bearing", "formation.bearing"),
    ];
    if let Some((_, k)) = top.iter().find(|(f, _)| *f == path) {
        return (*k).to_string();
    }
    if path.starts_with("gains") {
        return format!("formation.{path}");
    }
    if path == "margin" || path == "gamma" {
        return format!("safety.{path}");
    }
    if path == "orientation" {
        return "formation.orientation".into();
    }
    if let Some(rest) = path.strip_prefix("thresholds.") {
        return format!("evaluation.{rest}");
    }
    if let Some(rest) = path.strip_prefix("robots[") {
        if let Some((i, field)) = rest.split_once("].") {
            let name = i
                .parse::<usize>()
                .ok()
                .and_then(|i| scn.robots.get(i))
                .map_or("?", |r| r.name.as_str());
            let field = match field {
                "point[0]" => "pose[0]",
                "point[1]" => "pose[1]",
                "heading" => "pose[2]",
                "right" => "right_wheel",
                "left" => "left_wheel",
                f if f.starts_with("offset") => f,
                f => f,
            };
            return format!("robots[{i}] ({name}).{field}");
        }
    }
    path.to_string()
}

/// `Some(v)` or the error that `key` is required for this kind.
fn need<T>(v: Option<T>, key: &str, what: &str) -> Result<T, ScenarioError> {
    v.ok_or_else(|| ScenarioError::Invalid {
        key: key.to_string(),
        reason: format!("is required {what}"),
    })
}

impl Scenario {
    /// Check every value, design every actuator's PI, and build what to simulate. Errors
    /// name the scenario key (`simulation.step`, `robots[0] (r1).point_offset`).
    pub fn validate(&self) -> Result<ValidScenario, ScenarioError> {
        let inv = |key: &str, reason: String| ScenarioError::Invalid {
            key: key.to_string(),
            reason,
        };
        let f = &self.formation;
        let n = self.robots.len();
        let shape = f.kind == FormationKind::Shape;
        if !shape && n != 2 {
            return Err(inv(
                "robots",
                format!(
                    "the formation law of eq. (7) is for exactly two robots, got {n} (kind = \
                     \"shape\" takes any number)"
                ),
            ));
        }
        if shape && n < 2 {
            return Err(inv(
                "robots",
                format!("a shape needs at least 2 robots, got {n}"),
            ));
        }
        let s = &self.simulation;
        let mut designs = Vec::new();
        let mut vehicles = Vec::new();
        for (i, r) in self.robots.iter().enumerate() {
            let key = format!("robots[{i}] ({})", r.name);
            let rule = match r.tuning {
                WheelTuning::Manual => None,
                WheelTuning::Sigma => Some(Method::Sigma),
                WheelTuning::Lambda => Some(Method::Lambda { lambda: r.lambda }),
                WheelTuning::Haalman => Some(Method::Haalman),
                WheelTuning::Simc => Some(Method::Simc { tau_c: r.tau_c }),
                WheelTuning::Amigo => Some(Method::Amigo),
            };
            let diff = r.kind == RobotKind::Differential;
            let kind_name = if diff { "differential" } else { "ackermann" };
            for (k, given, used) in [
                (
                    "lambda",
                    r.lambda.is_some(),
                    r.tuning == WheelTuning::Lambda,
                ),
                ("tau_c", r.tau_c.is_some(), r.tuning == WheelTuning::Simc),
                (
                    "right_gains",
                    r.right_gains.is_some(),
                    rule.is_none() && diff,
                ),
                ("left_gains", r.left_gains.is_some(), rule.is_none() && diff),
                ("offset", r.offset.is_some(), shape),
                ("half_track", r.half_track.is_some(), diff),
                ("right_wheel", r.right_wheel.is_some(), diff),
                ("left_wheel", r.left_wheel.is_some(), diff),
                ("right_wheel_actual", r.right_wheel_actual.is_some(), diff),
                ("left_wheel_actual", r.left_wheel_actual.is_some(), diff),
                ("wheelbase", r.wheelbase.is_some(), !diff),
                ("max_steering_angle", r.max_steering_angle.is_some(), !diff),
                ("max_steering_rate", r.max_steering_rate.is_some(), !diff),
                ("drive", r.drive.is_some(), !diff),
                ("steering", r.steering.is_some(), !diff),
            ] {
                if given && !used {
                    let why = match k {
                        "offset" => {
                            "is not used by a pair formation (set [formation] kind = \"shape\")"
                                .to_string()
                        }
                        "lambda" | "tau_c" | "right_gains" | "left_gains" if diff => {
                            format!("is not used by tuning = \"{}\"", r.tuning.name())
                        }
                        _ => format!("is not used by kind = \"{kind_name}\""),
                    };
                    return Err(inv(&format!("{key}.{k}"), why));
                }
            }
            if !diff && rule.is_none() {
                return Err(inv(
                    &format!("{key}.tuning"),
                    "= \"manual\" is for differential robots; a car's drive and steering PIs \
                     are designed by a rule (sigma, lambda, haalman, simc, amigo)"
                        .into(),
                ));
            }
            let mut actuator = |name: &'static str,
                                field: String,
                                design: Fopdt,
                                actual: Option<Fopdt>,
                                gains: Option<[f64; 2]>|
             -> Result<WheelSetup, ScenarioError> {
                for (k, p) in [
                    (field.clone(), Some(design)),
                    (format!("{field}_actual"), actual),
                ] {
                    if p.is_some_and(|p| p.is_unstable()) {
                        return Err(inv(&k, "plants must be stable (T > 0)".into()));
                    }
                }
                let method = match (&rule, gains) {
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
                    key: field.clone(),
                    source,
                };
                let d = tune(&design, &method).map_err(tuning_err)?;
                if rule.is_none() && !is_sigma_stable(&design, &d.gains, 0.0).map_err(tuning_err)? {
                    return Err(inv(
                        &format!("{key}.{name}_gains"),
                        format!(
                            "Kp = {}, Ki = {} do not stabilise the {name} wheel's design plant \
                             (a closed-loop root has Re s >= 0; `tandem region` shows the \
                             stable gains)",
                            d.gains.kp(),
                            d.gains.ki()
                        ),
                    ));
                }
                designs.push(WheelDesign {
                    robot: r.name.clone(),
                    wheel: name,
                    plant: design,
                    method: d.method,
                    kp: d.gains.kp(),
                    ki: d.gains.ki(),
                    sigma_star: d.sigma.map(|sd| sd.sigma_star),
                });
                let anti_windup = match (s.anti_windup, d.gains.ti()) {
                    (AntiWindupRule::None, _) => AntiWindup::None,
                    (AntiWindupRule::BackCalculation, Some(ti)) => {
                        AntiWindup::BackCalculation { tracking_time: ti }
                    }
                    _ => AntiWindup::ConditionalIntegration,
                };
                Ok(WheelSetup {
                    design,
                    actual: actual.unwrap_or(design),
                    gains: d.gains,
                    anti_windup,
                })
            };
            let what = format!("for kind = \"{kind_name}\"");
            let vehicle = if diff {
                let half_track = need(r.half_track, &format!("{key}.half_track"), &what)?;
                let drive = DiffDrive::new(r.wheel_radius, half_track, r.point_offset)
                    .map_err(|e| e.rename(|n| format!("{key}.{n}")))?;
                let rw = need(r.right_wheel, &format!("{key}.right_wheel"), &what)?;
                let lw = need(r.left_wheel, &format!("{key}.left_wheel"), &what)?;
                let right = actuator(
                    "right",
                    format!("{key}.right_wheel"),
                    rw,
                    r.right_wheel_actual,
                    r.right_gains,
                )?;
                let left = actuator(
                    "left",
                    format!("{key}.left_wheel"),
                    lw,
                    r.left_wheel_actual,
                    r.left_gains,
                )?;
                VehicleSetup::Differential(RobotSetup {
                    name: r.name.clone(),
                    point: [r.pose[0], r.pose[1]],
                    heading: r.pose[2],
                    drive,
                    voltage_limit: r.voltage_limit,
                    radius: r.radius,
                    right,
                    left,
                    speed_noise: r.speed_noise,
                })
            } else {
                let dp = need(r.drive, &format!("{key}.drive"), &what)?;
                let sp = need(r.steering, &format!("{key}.steering"), &what)?;
                let drive = actuator("drive", format!("{key}.drive"), dp, None, None)?;
                let steering = actuator("steering", format!("{key}.steering"), sp, None, None)?;
                VehicleSetup::Ackermann(AckermannSetup {
                    name: r.name.clone(),
                    point: [r.pose[0], r.pose[1]],
                    heading: r.pose[2],
                    wheelbase: need(r.wheelbase, &format!("{key}.wheelbase"), &what)?,
                    point_offset: r.point_offset,
                    max_steering_angle: need(
                        r.max_steering_angle,
                        &format!("{key}.max_steering_angle"),
                        &what,
                    )?,
                    max_steering_rate: need(
                        r.max_steering_rate,
                        &format!("{key}.max_steering_rate"),
                        &what,
                    )?,
                    wheel_radius: r.wheel_radius,
                    voltage_limit: r.voltage_limit,
                    radius: r.radius,
                    drive,
                    steering,
                    speed_noise: r.speed_noise,
                })
            };
            vehicles.push(vehicle);
        }
        let ev = &self.evaluation;
        let thresholds = Thresholds {
            max_position_error: ev.max_position_error,
            max_distance_error: ev.max_distance_error,
            max_bearing_error: ev.max_bearing_error,
            max_saturation_fraction: ev.max_saturation_fraction,
        };
        let key = |e: RobotError| e.rename(|n| scenario_key(self, n));
        let safety = match self.safety {
            Some(sf) if sf.enabled => Some(SafetyFilter::new(sf.margin, sf.gamma).map_err(key)?),
            _ => None,
        };
        let gains = f.gains.as_ref().map(Gains::values);
        let control_period = s.control_period.unwrap_or(s.step);
        let settling_time = ev.settling_time.unwrap_or(0.1 * s.duration);
        let all_diff = vehicles
            .iter()
            .all(|v| matches!(v, VehicleSetup::Differential(_)));
        let law = if shape {
            for k in ["distance", "bearing"] {
                let given = if k == "distance" {
                    f.distance.is_some()
                } else {
                    f.bearing.is_some()
                };
                if given {
                    return Err(inv(
                        &format!("formation.{k}"),
                        "is not used by kind = \"shape\" (the robots' offsets give the shape)"
                            .into(),
                    ));
                }
            }
            let offsets = self
                .robots
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    need(
                        r.offset,
                        &format!("robots[{i}] ({}).offset", r.name),
                        "for kind = \"shape\"",
                    )
                })
                .collect::<Result<Vec<_>, _>>()?;
            let target = ShapeTarget::new(offsets, f.orientation.unwrap_or(Orientation::Path))
                .map_err(key)?;
            let gains = ShapeGains::new(&gains.unwrap_or_else(|| vec![1.0]), n)
                .map_err(|e| e.rename(|n| format!("formation.{n}")))?;
            FleetLaw::Shape { target, gains }
        } else {
            if f.orientation.is_some() {
                return Err(inv(
                    "formation.orientation",
                    "is not used by kind = \"pair\" (the bearing orients the pair)".into(),
                ));
            }
            let g = gains.unwrap_or_else(|| vec![1.0; 4]);
            let g: [f64; 4] = g.as_slice().try_into().map_err(|_| {
                inv(
                    "formation.gains",
                    format!(
                        "expected an array of 4 numbers, got {} (x_C, y_C, D, Phi_C for kind = \
                         \"pair\")",
                        g.len()
                    ),
                )
            })?;
            FleetLaw::Pair {
                distance: need(
                    f.distance.clone(),
                    "formation.distance",
                    "for kind = \"pair\"",
                )?,
                bearing: need(
                    f.bearing.clone(),
                    "formation.bearing",
                    "for kind = \"pair\"",
                )?,
                gains: FormationGains::new(g)
                    .map_err(|e| e.rename(|n| format!("formation.{n}")))?,
            }
        };
        let run = match (law, all_diff && safety.is_none()) {
            (
                FleetLaw::Pair {
                    distance,
                    bearing,
                    gains,
                },
                true,
            ) => {
                let robots: [RobotSetup; 2] = vehicles
                    .into_iter()
                    .filter_map(|v| match v {
                        VehicleSetup::Differential(r) => Some(r),
                        VehicleSetup::Ackermann(_) => None,
                    })
                    .collect::<Vec<_>>()
                    .try_into()
                    .map_err(|_| inv("robots", "exactly two robots are needed".into()))?;
                let cfg = CascadeConfig {
                    duration: s.duration,
                    step: s.step,
                    control_period,
                    sample_period: self.output.sample_period,
                    inner_loop: s.inner_loop,
                    trajectory: self.trajectory.clone(),
                    distance,
                    bearing,
                    gains,
                    robots,
                    settling_time,
                    seed: s.seed,
                    thresholds,
                };
                ValidRun::Pair(Box::new(cfg.validate().map_err(key)?))
            }
            (law, _) => {
                let cfg = FleetConfig {
                    duration: s.duration,
                    step: s.step,
                    control_period,
                    sample_period: self.output.sample_period,
                    inner_loop: s.inner_loop,
                    trajectory: self.trajectory.clone(),
                    law,
                    robots: vehicles,
                    safety,
                    settling_time,
                    seed: s.seed,
                    thresholds,
                };
                ValidRun::Fleet(Box::new(cfg.validate().map_err(key)?))
            }
        };
        Ok(ValidScenario { run, designs })
    }
}
