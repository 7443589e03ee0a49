//! From a parsed [`Scenario`] to a [`ValidScenario`]: every wheel's PI designed, every value
//! checked once, errors named by their scenario key.

use serde::Serialize;
use tandem_pi::AntiWindup;
use tandem_plant::Fopdt;
use tandem_robot::cascade::{RobotSetup, Thresholds, WheelSetup};
use tandem_robot::{CascadeConfig, DiffDrive, RobotError, ValidCascade};
use tandem_tuning::closed_loop::is_sigma_stable;
use tandem_tuning::rules::{tune, Method};

use crate::{AntiWindupRule, Scenario, ScenarioError, WheelTuning};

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

/// A scenario that passed every check: the cascade to simulate and each wheel's design.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidScenario {
    cascade: ValidCascade,
    designs: Vec<WheelDesign>,
}

impl ValidScenario {
    /// The checked cascade, for [`tandem_robot::simulate`].
    #[must_use]
    pub fn cascade(&self) -> &ValidCascade {
        &self.cascade
    }

    /// The configuration behind it.
    #[must_use]
    pub fn config(&self) -> &CascadeConfig {
        self.cascade.config()
    }

    /// Each wheel's PI design, robot by robot, right then left.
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
                f => f,
            };
            return format!("robots[{i}] ({name}).{field}");
        }
    }
    path.to_string()
}

impl Scenario {
    /// Check every value, design every wheel PI, and build the simulation input. Errors
    /// name the scenario key (`simulation.step`, `robots[0] (r1).point_offset`).
    pub fn validate(&self) -> Result<ValidScenario, ScenarioError> {
        let inv = |key: &str, reason: String| ScenarioError::Invalid {
            key: key.to_string(),
            reason,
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
        let s = &self.simulation;
        let mut designs = Vec::new();
        let mut setups = Vec::new();
        for (i, r) in self.robots.iter().enumerate() {
            let key = format!("robots[{i}] ({})", r.name);
            let drive = DiffDrive::new(r.wheel_radius, r.half_track, r.point_offset)
                .map_err(|e| e.rename(|n| format!("{key}.{n}")))?;
            let rule = match r.tuning {
                WheelTuning::Manual => None,
                WheelTuning::Sigma => Some(Method::Sigma),
                WheelTuning::Lambda => Some(Method::Lambda { lambda: r.lambda }),
                WheelTuning::Haalman => Some(Method::Haalman),
                WheelTuning::Simc => Some(Method::Simc { tau_c: r.tau_c }),
                WheelTuning::Amigo => Some(Method::Amigo),
            };
            for (k, given, used) in [
                (
                    "lambda",
                    r.lambda.is_some(),
                    r.tuning == WheelTuning::Lambda,
                ),
                ("tau_c", r.tau_c.is_some(), r.tuning == WheelTuning::Simc),
                ("right_gains", r.right_gains.is_some(), rule.is_none()),
                ("left_gains", r.left_gains.is_some(), rule.is_none()),
            ] {
                if given && !used {
                    return Err(inv(
                        &format!("{key}.{k}"),
                        format!("is not used by tuning = \"{}\"", r.tuning.name()),
                    ));
                }
            }
            let mut wheel = |name: &'static str,
                             design: Fopdt,
                             actual: Option<Fopdt>,
                             gains: Option<[f64; 2]>|
             -> Result<WheelSetup, ScenarioError> {
                let wheel_key = format!("{key}.{name}_wheel");
                for (k, p) in [
                    (wheel_key.clone(), Some(design)),
                    (format!("{wheel_key}_actual"), actual),
                ] {
                    if p.is_some_and(|p| p.is_unstable()) {
                        return Err(inv(&k, "wheel plants must be stable (T > 0)".into()));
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
                    key: wheel_key.clone(),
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
            let right = wheel("right", r.right_wheel, r.right_wheel_actual, r.right_gains)?;
            let left = wheel("left", r.left_wheel, r.left_wheel_actual, r.left_gains)?;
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
        let ev = &self.evaluation;
        let cfg = CascadeConfig {
            duration: s.duration,
            step: s.step,
            control_period: s.control_period.unwrap_or(s.step),
            sample_period: self.output.sample_period,
            inner_loop: s.inner_loop,
            trajectory: self.trajectory.clone(),
            distance: self.formation.distance.clone(),
            bearing: self.formation.bearing.clone(),
            gains: self.formation.gains,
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
        let cascade = cfg
            .validate()
            .map_err(|e: RobotError| e.rename(|n| scenario_key(self, n)))?;
        Ok(ValidScenario { cascade, designs })
    }
}
