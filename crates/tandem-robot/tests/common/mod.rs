//! The paper's system (the built-in default scenario's values) and robots of each kind,
//! shared by tests and benches.
#![allow(dead_code)]
use tandem_pi::AntiWindup;
use tandem_plant::Fopdt;
use tandem_robot::engine::{Discard, OwnedSample};
use tandem_robot::{
    DiffDrive, DifferentialSetup, FormationConfig, FormationGains, InnerLoop, Law, PlanarPath,
    RobotSetup, Scalar, SteeredSetup, Summary, Thresholds, WheelSetup,
};
use tandem_tuning::rules::{tune, Method};

/// An actuator under PI-sigma on plant `p`.
pub fn sigma(p: Fopdt) -> WheelSetup {
    WheelSetup {
        design: p,
        actual: p,
        gains: tune(&p, &Method::Sigma).expect("sigma design").gains,
        anti_windup: AntiWindup::ConditionalIntegration,
    }
}

/// A differential robot of the paper's build (PI-sigma on the seed wheels) with P at
/// (x, y), heading `phi`.
pub fn diff_setup(name: &str, x: f64, y: f64, phi: f64) -> DifferentialSetup {
    DifferentialSetup {
        name: name.into(),
        point: [x, y],
        heading: phi,
        drive: DiffDrive::new(0.035, 0.1, 0.1).expect("geometry"),
        voltage_limit: 12.0,
        radius: 0.13,
        right: sigma(Fopdt::seed_right()),
        left: sigma(Fopdt::seed_left()),
        speed_noise: 0.0,
    }
}

/// [`diff_setup`] as a fleet robot.
pub fn diff(name: &str, x: f64, y: f64, phi: f64) -> RobotSetup {
    RobotSetup::Differential(diff_setup(name, x, y, phi))
}

/// A steered robot (the scenarios' car: L 0.3 m, P 0.4 m ahead, 0.6 rad, 2 rad/s).
pub fn steered_setup(name: &str, x: f64, y: f64, phi: f64) -> SteeredSetup {
    SteeredSetup {
        name: name.into(),
        point: [x, y],
        heading: phi,
        wheelbase: 0.3,
        point_offset: 0.4,
        max_steering_angle: 0.6,
        max_steering_rate: 2.0,
        wheel_radius: 0.05,
        voltage_limit: 12.0,
        radius: 0.25,
        drive: sigma(Fopdt::new(2.0, 0.02, 0.1).expect("drive")),
        steering: sigma(Fopdt::new(0.5, 0.01, 0.05).expect("steering")),
        speed_noise: 0.0,
    }
}

/// A car-like robot.
pub fn car(name: &str, x: f64, y: f64, phi: f64) -> RobotSetup {
    RobotSetup::Ackermann(steered_setup(name, x, y, phi))
}

/// A tricycle.
pub fn tricycle(name: &str, x: f64, y: f64, phi: f64) -> RobotSetup {
    RobotSetup::Tricycle(steered_setup(name, x, y, phi))
}

/// Two robots with PI-sigma wheels on the seed plants, the paper's sine path, 200 s at 1 ms.
pub fn paper_config() -> FormationConfig {
    FormationConfig {
        duration: 200.0,
        step: 1e-3,
        control_period: 1e-3,
        sample_period: 1e-2,
        inner_loop: InnerLoop::Pi,
        trajectory: PlanarPath::Sine {
            start: [0.0, 0.0],
            speed: 0.1,
            amplitude: 0.5,
            omega: 0.1,
        },
        law: Law::Pair {
            distance: Scalar::Constant { value: 0.5 },
            bearing: Scalar::Constant {
                value: std::f64::consts::FRAC_PI_2,
            },
            gains: FormationGains::new([1.0; 4]).expect("gains"),
        },
        robots: vec![diff("r1", -0.1, -0.35, 0.0), diff("r2", 0.05, 0.3, 0.0)],
        safety: None,
        settling_time: 10.0,
        seed: 1,
        thresholds: Thresholds::default(),
    }
}

/// The differential robot `i` of a configuration.
pub fn robot(cfg: &mut FormationConfig, i: usize) -> &mut DifferentialSetup {
    match &mut cfg.robots[i] {
        RobotSetup::Differential(d) => d,
        _ => panic!("robot {i} is not differential"),
    }
}

/// Set the pair law's gains.
pub fn pair_gains(cfg: &mut FormationConfig, k: [f64; 4]) {
    if let Law::Pair { gains, .. } = &mut cfg.law {
        *gains = FormationGains::new(k).expect("gains");
    }
}

/// Set the pair law's distance.
pub fn pair_distance(cfg: &mut FormationConfig, d: Scalar) {
    if let Law::Pair { distance, .. } = &mut cfg.law {
        *distance = d;
    }
}

/// A finished run with every row kept.
#[derive(Debug)]
pub struct Run {
    pub samples: Vec<OwnedSample>,
    pub summary: Summary,
}

/// The pair error of a row.
pub fn err(s: &OwnedSample) -> [f64; 4] {
    s.pair.expect("a pair row").error
}

/// Validate and simulate `cfg`, keeping every row.
pub fn run(cfg: FormationConfig) -> Result<Run, tandem_robot::RobotError> {
    let valid = cfg.validate()?;
    let mut samples = Vec::new();
    let summary = tandem_robot::simulate(&valid, &mut samples, |_| {})?;
    Ok(Run { samples, summary })
}

/// Validate and simulate `cfg`, keeping nothing but the summary.
pub fn summary(cfg: FormationConfig) -> Summary {
    let valid = cfg.validate().expect("valid");
    tandem_robot::simulate(&valid, &mut Discard, |_| {}).expect("runs")
}
