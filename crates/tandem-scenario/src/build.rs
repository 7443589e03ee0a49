//! From a parsed [`Scenario`] to a [`ValidScenario`]: every actuator's PI designed, every
//! value checked once, errors named by their scenario key.

use serde::{Deserialize, Serialize};
use tandem_pi::AntiWindup;
use tandem_plant::Fopdt;
use tandem_robot::law::{Law, LawName};
use tandem_robot::safety::{Deadlock, Horizon, SafetyFilter};
use tandem_robot::shape::{Orientation, ShapeGains, ShapeTarget};
use tandem_robot::{
    DiffDrive, DifferentialSetup, FormationConfig, FormationGains, RobotError, RobotSetup,
    SteeredSetup, Thresholds, ValidFormation, WheelSetup,
};
use tandem_tuning::closed_loop::is_sigma_stable;
use tandem_tuning::rules::{tune, Design, Method, MethodName};

use crate::{
    AntiWindupRule, DeadlockRule, FormationKind, Gains, RobotKind, Scenario, ScenarioError,
};

/// Longest robot name \[characters\].
pub const MAX_NAME_CHARS: usize = 64;

/// Which of a robot's actuators a PI drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actuator {
    /// A differential robot's right wheel.
    Right,
    /// A differential robot's left wheel.
    Left,
    /// A steered robot's drive (speed) actuator.
    Drive,
    /// A steered robot's steering actuator.
    Steering,
}

impl Actuator {
    /// The name used in reports and messages.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Right => "right",
            Self::Left => "left",
            Self::Drive => "drive",
            Self::Steering => "steering",
        }
    }
}

impl std::fmt::Display for Actuator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An actuator's PI design, as reported next to a simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WheelDesign {
    /// Robot name.
    pub robot: String,
    /// `right`, `left`, `drive` or `steering`.
    pub wheel: Actuator,
    /// Design plant.
    pub plant: Fopdt,
    /// Tuning method.
    pub method: MethodName,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// PI-sigma decay rate σ\* \[1/s\], for the sigma method.
    pub sigma_star: Option<f64>,
}

/// A scenario that passed every check: the formation to run and each actuator's PI design.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidScenario {
    formation: ValidFormation,
    designs: Vec<WheelDesign>,
}

impl ValidScenario {
    /// The checked formation, for [`tandem_robot::simulate`] and the
    /// [`tandem_robot::FormationController`].
    #[must_use]
    pub fn formation(&self) -> &ValidFormation {
        &self.formation
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FormationConfig {
        self.formation.config()
    }

    /// The law's name.
    #[must_use]
    pub fn law(&self) -> LawName {
        self.config().law.name()
    }

    /// Simulated time \[s\].
    #[must_use]
    pub fn duration(&self) -> f64 {
        self.config().duration
    }

    /// Integration steps.
    #[must_use]
    pub fn steps(&self) -> usize {
        self.formation.steps()
    }

    /// Recorded rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.formation.rows()
    }

    /// Each actuator's PI design, robot by robot (right then left wheel, or drive then
    /// steering).
    #[must_use]
    pub fn designs(&self) -> &[WheelDesign] {
        &self.designs
    }
}

/// The scenario key of a [`FormationConfig`] field path (see [`RobotError::rename`]).
fn scenario_key(scn: &Scenario, path: &str) -> String {
    let top = [
        ("duration", "simulation.duration"),
        ("step", "simulation.step"),
        ("control_period", "simulation.control_period"),
        ("sample_period", "output.sample_period"),
        ("settling_time", "evaluation.settling_time"),
        ("distance", "formation.distance"),
        ("bearing", "formation.bearing"),
        ("margin", "safety.margin"),
        ("gamma", "safety.gamma"),
        ("deadlock_gain", "safety.deadlock_gain"),
        ("horizon", "safety.horizon"),
        ("orientation", "formation.orientation"),
    ];
    if let Some((_, k)) = top.iter().find(|(f, _)| *f == path) {
        return (*k).to_string();
    }
    if path.starts_with("gains") {
        return format!("formation.{path}");
    }
    if let Some(rest) = path.strip_prefix("thresholds.") {
        return format!("evaluation.{rest}");
    }
    if let Some(rest) = path.strip_prefix("trajectory.") {
        return format!("trajectory.{rest}");
    }
    if let Some(rest) = path.strip_prefix("robots[") {
        if let Some((i, field)) = rest.split_once(']') {
            let field = field.trim_start_matches('.');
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
                f => f,
            };
            return if field.is_empty() {
                format!("robots[{i}] ({name})")
            } else {
                format!("robots[{i}] ({name}).{field}")
            };
        }
    }
    path.to_string()
}

/// Designs already made in this validation, by plant and method (a fleet of identical
/// robots designs each plant once: `fastest` costs a fraction of a second a design).
#[derive(Default)]
struct DesignCache(Vec<((u64, u64, u64), String, Design)>);

impl DesignCache {
    fn tune(
        &mut self,
        plant: &Fopdt,
        method: &Method,
    ) -> Result<Design, tandem_tuning::TuningError> {
        let key = (
            plant.k().to_bits(),
            plant.h().to_bits(),
            plant.t().to_bits(),
        );
        let m = format!("{method:?}");
        if let Some((_, _, d)) = self.0.iter().find(|(k, mm, _)| *k == key && *mm == m) {
            return Ok(d.clone());
        }
        let d = tune(plant, method)?;
        self.0.push((key, m, d.clone()));
        Ok(d)
    }
}

/// Largest wheel radius accepted \[m\].
pub const MAX_WHEEL_RADIUS: f64 = 10.0;
/// Largest half-track, wheelbase, point offset and body radius accepted \[m\].
pub const MAX_LENGTH: f64 = 100.0;

fn finite_positive(
    key: &str,
    v: f64,
    inv: impl Fn(&str, String) -> ScenarioError,
) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(inv(
            key,
            format!(
                "{} is out of range: accepted a finite number > 0",
                tandem_json::Num(v)
            ),
        ))
    }
}

impl Scenario {
    /// Check every value, design every actuator's PI, and build the formation to run.
    /// Errors name the scenario key (`simulation.step`, `robots[0] (r1).point_offset`).
    pub fn validate(&self) -> Result<ValidScenario, ScenarioError> {
        let inv = |key: &str, reason: String| ScenarioError::Invalid {
            key: key.to_string(),
            reason,
        };
        let f = &self.formation;
        let n = self.robots.len();
        // Before any per-robot (and pairwise) work: the fleet-size cap.
        tandem_robot::engine::check_work(n, 0)?;
        let law_name = match (f.kind, f.law) {
            (FormationKind::Pair, None | Some(LawName::Pair)) => LawName::Pair,
            (FormationKind::Pair, Some(l)) => {
                return Err(inv(
                    "formation.law",
                    format!(
                        "= \"{}\" is an N-robot law: set [formation] kind = \"shape\" (a pair \
                         runs the law \"pair\")",
                        l.name()
                    ),
                ))
            }
            (FormationKind::Shape, None) => LawName::Slots,
            (FormationKind::Shape, Some(LawName::Pair)) => {
                return Err(inv(
                    "formation.law",
                    "= \"pair\" is for kind = \"pair\"; a shape runs \"slots\" (default) or \
                     \"coordinates\""
                        .into(),
                ))
            }
            (FormationKind::Shape, Some(l)) => l,
        };
        let shape = law_name != LawName::Pair;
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
        for (i, r) in self.robots.iter().enumerate() {
            let key = format!("robots[{i}].name");
            let chars = r.name.chars().count();
            if chars == 0 || chars > MAX_NAME_CHARS {
                return Err(inv(
                    &key,
                    format!("has {chars} characters: accepted 1 to {MAX_NAME_CHARS}"),
                ));
            }
            if r.name.chars().any(char::is_control) {
                return Err(inv(&key, format!("{:?} holds a control character", r.name)));
            }
            if let Some(j) = self.robots[..i].iter().position(|o| o.name == r.name) {
                return Err(inv(
                    &key,
                    format!(
                        "{:?} is robots[{j}]'s name too: names must be unique",
                        r.name
                    ),
                ));
            }
        }
        let s = &self.simulation;
        let mut cache = DesignCache::default();
        let mut designs = Vec::new();
        let mut robots = Vec::new();
        for (i, r) in self.robots.iter().enumerate() {
            let key = format!("robots[{i}] ({})", r.name);
            let kind_name = r.kind.name();
            let diff = matches!(r.kind, RobotKind::Differential(_));
            let manual = r.tuning == MethodName::Manual;
            if manual && !diff {
                return Err(inv(
                    &format!("{key}.tuning"),
                    "= \"manual\" is for differential robots; a steered robot's drive and \
                     steering PIs are designed by a rule (sigma, lambda, haalman, simc, amigo, \
                     fastest)"
                        .into(),
                ));
            }
            if r.tuning == MethodName::SigmaMs {
                return Err(inv(
                    &format!("{key}.tuning"),
                    "= \"sigma_ms\" needs an Ms limit, which scenarios do not take; use \
                     \"sigma\", or design with `tandem tune --method sigma --max-ms X` and give \
                     the gains with tuning = \"manual\""
                        .into(),
                ));
            }
            for (k, given, used) in [
                ("lambda", r.lambda.is_some(), r.tuning == MethodName::Lambda),
                ("tau_c", r.tau_c.is_some(), r.tuning == MethodName::Simc),
                ("offset", r.offset.is_some(), shape),
            ] {
                if given && !used {
                    let why = if k == "offset" {
                        "is not used by a pair formation (set [formation] kind = \"shape\")"
                            .to_string()
                    } else {
                        format!("is not used by tuning = \"{}\"", r.tuning.name())
                    };
                    return Err(inv(&format!("{key}.{k}"), why));
                }
            }
            if let RobotKind::Differential(d) = &r.kind {
                for (k, given) in [
                    ("right_gains", d.right_gains.is_some()),
                    ("left_gains", d.left_gains.is_some()),
                ] {
                    if given && !manual {
                        return Err(inv(
                            &format!("{key}.{k}"),
                            format!("is not used by tuning = \"{}\"", r.tuning.name()),
                        ));
                    }
                }
            }
            for (k, v) in [("lambda", r.lambda), ("tau_c", r.tau_c)] {
                if let Some(v) = v {
                    finite_positive(&format!("{key}.{k}"), v, inv)?;
                }
            }
            // Geometry beyond a vehicle's: refused here, before a 1e300 m wheel turns every
            // speed into an overflow.
            let lengths: Vec<(&str, f64, f64)> = match &r.kind {
                RobotKind::Differential(d) => vec![
                    ("wheel_radius", d.wheel_radius, MAX_WHEEL_RADIUS),
                    ("half_track", d.half_track, MAX_LENGTH),
                    ("point_offset", d.point_offset.abs(), MAX_LENGTH),
                ],
                RobotKind::Ackermann(k) | RobotKind::Tricycle(k) => vec![
                    ("wheel_radius", k.wheel_radius, MAX_WHEEL_RADIUS),
                    ("wheelbase", k.wheelbase, MAX_LENGTH),
                    ("point_offset", k.point_offset.abs(), MAX_LENGTH),
                ],
            };
            for (k, v, max) in lengths
                .into_iter()
                .chain([("radius", r.radius, MAX_LENGTH)])
            {
                if v > max {
                    return Err(inv(
                        &format!("{key}.{k}"),
                        format!(
                            "{} m is out of range: accepted at most {max} m in size",
                            tandem_json::Num(v)
                        ),
                    ));
                }
            }
            let mut actuator = |which: Actuator,
                                field: String,
                                design: Fopdt,
                                actual: Option<Fopdt>,
                                gains: Option<[f64; 2]>|
             -> Result<WheelSetup, ScenarioError> {
                let name = which.name();
                for (k, p) in [
                    (field.clone(), Some(design)),
                    (format!("{field}_actual"), actual),
                ] {
                    if p.is_some_and(|p| p.is_unstable()) {
                        return Err(inv(&k, "plants must be stable (T > 0)".into()));
                    }
                }
                let Some(method) = r.tuning.method(r.lambda, r.tau_c, gains) else {
                    return Err(inv(
                        &format!("{key}.{name}_gains"),
                        "= [Kp, Ki] is required with tuning = \"manual\"".into(),
                    ));
                };
                let tuning_err = |source| ScenarioError::Tuning {
                    key: field.clone(),
                    source,
                };
                let d = cache.tune(&design, &method).map_err(tuning_err)?;
                if manual && !is_sigma_stable(&design, &d.gains, 0.0).map_err(tuning_err)? {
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
                    wheel: which,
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
            let robot = match &r.kind {
                RobotKind::Differential(d) => {
                    let drive = DiffDrive::new(d.wheel_radius, d.half_track, d.point_offset)
                        .map_err(|e| e.rename(|n| format!("{key}.{n}")))?;
                    let right = actuator(
                        Actuator::Right,
                        format!("{key}.right_wheel"),
                        d.right_wheel,
                        d.right_wheel_actual,
                        d.right_gains,
                    )?;
                    let left = actuator(
                        Actuator::Left,
                        format!("{key}.left_wheel"),
                        d.left_wheel,
                        d.left_wheel_actual,
                        d.left_gains,
                    )?;
                    RobotSetup::Differential(DifferentialSetup {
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
                }
                RobotKind::Ackermann(k) | RobotKind::Tricycle(k) => {
                    let drive = actuator(
                        Actuator::Drive,
                        format!("{key}.drive"),
                        k.drive,
                        k.drive_actual,
                        None,
                    )?;
                    let steering = actuator(
                        Actuator::Steering,
                        format!("{key}.steering"),
                        k.steering,
                        k.steering_actual,
                        None,
                    )?;
                    let setup = SteeredSetup {
                        name: r.name.clone(),
                        point: [r.pose[0], r.pose[1]],
                        heading: r.pose[2],
                        wheelbase: k.wheelbase,
                        point_offset: k.point_offset,
                        max_steering_angle: k.max_steering_angle,
                        max_steering_rate: k.max_steering_rate,
                        wheel_radius: k.wheel_radius,
                        voltage_limit: r.voltage_limit,
                        radius: r.radius,
                        drive,
                        steering,
                        speed_noise: r.speed_noise,
                    };
                    if kind_name == "tricycle" {
                        RobotSetup::Tricycle(setup)
                    } else {
                        RobotSetup::Ackermann(setup)
                    }
                }
            };
            robots.push(robot);
        }
        let ev = &self.evaluation;
        for (k, v) in [
            ("max_position_error", ev.max_position_error),
            ("max_tracking_error", ev.max_tracking_error),
            ("max_distance_error", ev.max_distance_error),
            ("max_bearing_error", ev.max_bearing_error),
            ("stall_time", ev.stall_time),
        ] {
            if let Some(v) = v {
                finite_positive(&format!("evaluation.{k}"), v, inv)?;
            }
        }
        for (k, v, zero_ok) in [
            ("max_saturation_fraction", ev.max_saturation_fraction, true),
            ("max_limits_fraction", ev.max_limits_fraction, false),
        ] {
            if let Some(v) = v {
                let ok = v.is_finite() && v <= 1.0 && (v > 0.0 || (zero_ok && v == 0.0));
                if !ok {
                    return Err(inv(
                        &format!("evaluation.{k}"),
                        format!(
                            "{v} is out of range: accepted {} (a fraction of the control \
                             periods)",
                            if zero_ok { "[0, 1]" } else { "(0, 1]" }
                        ),
                    ));
                }
            }
        }
        if shape && ev.max_tracking_error.is_some() {
            return Err(inv(
                "evaluation.max_tracking_error",
                "is the pair's per-robot limit; for a shape, max_position_error is the \
                 per-robot limit"
                    .into(),
            ));
        }
        let defaults = Thresholds::default();
        let thresholds = Thresholds {
            max_position_error: if shape { None } else { ev.max_position_error },
            max_distance_error: ev.max_distance_error,
            max_bearing_error: ev.max_bearing_error,
            max_saturation_fraction: ev.max_saturation_fraction,
            max_tracking_error: if shape {
                ev.max_position_error
            } else {
                ev.max_tracking_error
            }
            .unwrap_or(defaults.max_tracking_error),
            max_limits_fraction: ev
                .max_limits_fraction
                .unwrap_or(defaults.max_limits_fraction),
            stall_time: ev.stall_time.unwrap_or(defaults.stall_time),
        };
        let key = |e: RobotError| e.rename(|n| scenario_key(self, n));
        // [safety] is checked whether or not it is enabled.
        let safety = match self.safety {
            Some(sf) => {
                let deadlock = match sf.deadlock {
                    DeadlockRule::RightHand => Deadlock::RightHand {
                        gain: sf.deadlock_gain,
                    },
                    DeadlockRule::None => Deadlock::None,
                };
                let horizon = match sf.horizon {
                    crate::HorizonSetting::Auto => Horizon::Auto,
                    crate::HorizonSetting::Seconds(t) => Horizon::Fixed(t),
                };
                let filter = SafetyFilter::new(sf.margin, sf.gamma)
                    .and_then(|f| f.with_deadlock(deadlock))
                    .and_then(|f| f.with_horizon(horizon))
                    .map_err(key)?;
                if !(sf.deadlock_gain.is_finite() && (0.0..=1.0).contains(&sf.deadlock_gain)) {
                    return Err(inv(
                        "safety.deadlock_gain",
                        format!(
                            "{} is out of range: accepted [0, 1]",
                            tandem_json::Num(sf.deadlock_gain)
                        ),
                    ));
                }
                sf.enabled.then_some(filter)
            }
            None => None,
        };
        let gains = f.gains.as_ref().map(Gains::numbers);
        let control_period = s.control_period.unwrap_or(s.step);
        let settling_time = self.evaluation.settling_time.unwrap_or(0.1 * s.duration);
        let law = if shape {
            for (k, given) in [
                ("distance", f.distance.is_some()),
                ("bearing", f.bearing.is_some()),
            ] {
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
                    r.offset.ok_or_else(|| {
                        inv(
                            &format!("robots[{i}] ({}).offset", r.name),
                            "is required for kind = \"shape\"".into(),
                        )
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            let target = ShapeTarget::new(offsets, f.orientation.unwrap_or(Orientation::Path))
                .map_err(key)?;
            let k = gains.unwrap_or_else(|| vec![1.0]);
            let rename = |e: RobotError| e.rename(|n| format!("formation.{n}"));
            if law_name == LawName::Slots {
                Law::Slots {
                    target,
                    gains: ShapeGains::for_slots(&k, n).map_err(rename)?,
                }
            } else {
                Law::Coordinates {
                    target,
                    gains: ShapeGains::new(&k, n).map_err(rename)?,
                }
            }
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
            let need = |v: Option<tandem_robot::Scalar>, k: &str| {
                v.ok_or_else(|| {
                    inv(
                        &format!("formation.{k}"),
                        "is required for kind = \"pair\"".into(),
                    )
                })
            };
            Law::Pair {
                distance: need(f.distance.clone(), "distance")?,
                bearing: need(f.bearing.clone(), "bearing")?,
                gains: FormationGains::new(g)
                    .map_err(|e| e.rename(|n| format!("formation.{n}")))?,
            }
        };
        let cfg = FormationConfig {
            duration: s.duration,
            step: s.step,
            control_period,
            sample_period: self.output.sample_period,
            inner_loop: s.inner_loop,
            trajectory: self.trajectory.clone(),
            law,
            robots,
            safety,
            settling_time,
            seed: s.seed,
            thresholds,
        };
        let formation = cfg.validate().map_err(key)?;
        Ok(ValidScenario { formation, designs })
    }
}
