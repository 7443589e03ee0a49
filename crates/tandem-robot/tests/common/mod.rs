//! The paper's system (the built-in default scenario's values), shared by tests and benches.
#![allow(dead_code)]
use tandem_pi::AntiWindup;
use tandem_plant::Fopdt;
use tandem_robot::cascade::{RobotSetup, Thresholds, WheelSetup};
use tandem_robot::{CascadeConfig, DiffDrive, FormationGains, InnerLoop, PlanarPath, Scalar};
use tandem_tuning::rules::{tune, Method};

/// Two robots with PI-sigma wheels on the seed plants, the paper's sine path, 200 s at 1 ms.
pub fn paper_config() -> CascadeConfig {
    let wheel = |p: Fopdt| WheelSetup {
        design: p,
        actual: p,
        gains: tune(&p, &Method::Sigma).expect("sigma design").gains,
        anti_windup: AntiWindup::ConditionalIntegration,
    };
    let robot = |name: &str, x: f64, y: f64| RobotSetup {
        name: name.into(),
        point: [x, y],
        heading: 0.0,
        drive: DiffDrive::new(0.035, 0.1, 0.1).expect("geometry"),
        voltage_limit: 12.0,
        radius: 0.13,
        right: wheel(Fopdt::seed_right()),
        left: wheel(Fopdt::seed_left()),
        speed_noise: 0.0,
    };
    CascadeConfig {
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
        distance: Scalar::Constant { value: 0.5 },
        bearing: Scalar::Constant {
            value: std::f64::consts::FRAC_PI_2,
        },
        gains: FormationGains::new([1.0; 4]).expect("gains"),
        robots: [robot("r1", -0.1, -0.35), robot("r2", 0.05, 0.3)],
        settling_time: 10.0,
        seed: 1,
        thresholds: Thresholds::default(),
    }
}

/// A finished run with every row kept.
#[derive(Debug)]
pub struct Run {
    pub samples: Vec<tandem_robot::cascade::Sample>,
    pub summary: tandem_robot::Summary,
}

/// Validate and simulate `cfg`, keeping every row.
pub fn run(cfg: CascadeConfig) -> Result<Run, tandem_robot::RobotError> {
    let valid = cfg.validate()?;
    let mut samples = Vec::new();
    let summary = tandem_robot::simulate(&valid, &mut samples, |_| {})?;
    Ok(Run { samples, summary })
}
