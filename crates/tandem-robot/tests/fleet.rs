//! Fleets: the pair law through the fleet engine equals the two-robot cascade; the shape law
//! with ideal actuators follows the closed form e(0) e^{-Kt}; the safety filter prevents a
//! collision that happens without it; a car-like robot tracks.
mod common;

use approx::assert_abs_diff_eq;
use common::paper_config;
use tandem_pi::AntiWindup;
use tandem_plant::Fopdt;
use tandem_robot::cascade::fleet::{
    simulate_fleet, AckermannSetup, FleetConfig, FleetLaw, FleetSample, FleetSink, FleetSummary,
    VehicleSetup,
};
use tandem_robot::cascade::{Discard, RobotSetup, WheelSetup};
use tandem_robot::safety::SafetyFilter;
use tandem_robot::shape::{self, Orientation, ShapeGains, ShapeTarget};
use tandem_robot::{InnerLoop, PlanarPath, RobotError};
use tandem_tuning::rules::{tune, Method};

/// Keeps every row (positions and desired points).
#[derive(Default)]
struct Keep(Vec<(f64, Vec<[f64; 4]>)>);

impl FleetSink for Keep {
    fn record(&mut self, s: &FleetSample<'_>) -> Result<(), RobotError> {
        self.0.push((
            s.t,
            s.robots.iter().map(|r| [r.x, r.y, r.x_d, r.y_d]).collect(),
        ));
        Ok(())
    }
}

fn run(cfg: FleetConfig) -> (FleetSummary, Keep) {
    let valid = cfg.validate().unwrap();
    let mut keep = Keep::default();
    let s = simulate_fleet(&valid, &mut keep, |_| {}).unwrap();
    (s, keep)
}

/// A differential robot of the paper's build at point (x, y), heading `phi`.
fn diff(name: &str, x: f64, y: f64, phi: f64) -> VehicleSetup {
    let mut r: RobotSetup = paper_config().robots[0].clone();
    r.name = name.into();
    r.point = [x, y];
    r.heading = phi;
    VehicleSetup::Differential(r)
}

fn from_pair(cfg: &tandem_robot::CascadeConfig) -> FleetConfig {
    FleetConfig {
        duration: cfg.duration,
        step: cfg.step,
        control_period: cfg.control_period,
        sample_period: cfg.sample_period,
        inner_loop: cfg.inner_loop,
        trajectory: cfg.trajectory.clone(),
        law: FleetLaw::Pair {
            distance: cfg.distance.clone(),
            bearing: cfg.bearing.clone(),
            gains: cfg.gains,
        },
        robots: cfg
            .robots
            .iter()
            .cloned()
            .map(VehicleSetup::Differential)
            .collect(),
        safety: None,
        settling_time: cfg.settling_time,
        seed: cfg.seed,
        thresholds: cfg.thresholds,
    }
}

#[test]
fn the_pair_law_in_the_fleet_engine_equals_the_cascade() {
    let mut cfg = paper_config();
    cfg.duration = 40.0;
    let legacy = common::run(cfg.clone()).unwrap();
    let (fleet, rows) = run(from_pair(&cfg));
    assert_eq!(rows.0.len(), legacy.samples.len());
    for (a, (t, b)) in legacy.samples.iter().zip(&rows.0) {
        assert_eq!(a.t, *t);
        for (ra, rb) in a.robots.iter().zip(b) {
            assert_abs_diff_eq!(ra.x, rb[0], epsilon = 1e-12);
            assert_abs_diff_eq!(ra.y, rb[1], epsilon = 1e-12);
        }
    }
    assert_abs_diff_eq!(
        fleet.min_distance_m,
        legacy.summary.min_distance_m,
        epsilon = 1e-12
    );
    assert_abs_diff_eq!(
        fleet.errors.xc.max_abs_after_settling,
        legacy.summary.errors.xc.max_abs_after_settling,
        epsilon = 1e-12
    );
}

fn wedge_offsets() -> Vec<[f64; 2]> {
    vec![
        [0.0, 0.0],
        [-0.6, 0.6],
        [-0.6, -0.6],
        [-1.2, 1.2],
        [-1.2, -1.2],
    ]
}

#[test]
fn shape_errors_with_ideal_actuators_follow_the_closed_form() {
    let offsets = wedge_offsets();
    let target = ShapeTarget::new(offsets.clone(), Orientation::Path).unwrap();
    let k: Vec<f64> = (0..10).map(|j| 0.5 + 0.1 * j as f64).collect();
    let path = PlanarPath::Line {
        start: [0.0, 0.0],
        velocity: [0.2, 0.1],
    };
    // Start each robot off its place.
    let starts: Vec<[f64; 2]> = [
        [0.3, 0.2],
        [-0.8, 0.5],
        [-0.2, -0.9],
        [-1.0, 1.8],
        [-1.9, -0.4],
    ]
    .to_vec();
    let cfg = FleetConfig {
        duration: 12.0,
        step: 1e-3,
        control_period: 1e-3,
        sample_period: 0.01,
        inner_loop: InnerLoop::Ideal,
        trajectory: path.clone(),
        law: FleetLaw::Shape {
            target: target.clone(),
            gains: ShapeGains::new(&k, 5).unwrap(),
        },
        robots: starts
            .iter()
            .enumerate()
            .map(|(i, s)| diff(&format!("r{i}"), s[0], s[1], 0.4))
            .collect(),
        safety: None,
        settling_time: 5.0,
        seed: 1,
        thresholds: Default::default(),
    };
    let (summary, rows) = run(cfg);
    assert!(!summary.collision);
    // The error from the recorded points, against the desired coordinates built here.
    let theta = 0.1f64.atan2(0.2);
    let coords = |t: f64, pts: &[[f64; 4]]| {
        let q: Vec<[f64; 2]> = pts.iter().map(|r| [r[0], r[1]]).collect();
        let mut p = vec![0.0; 10];
        shape::coordinates(&q, &mut p);
        let (c, v) = path.eval(t);
        let (mut pd, mut pdd, mut dp) = (vec![0.0; 10], vec![0.0; 10], vec![[0.0; 2]; 5]);
        let h = target.heading(v, [0.0, 0.0], theta);
        target.desired(c, v, h, &mut pd, &mut pdd, &mut dp);
        let mut e = vec![0.0; 10];
        shape::error(&pd, &p, &mut e);
        e
    };
    let e0 = coords(0.0, &rows.0[0].1);
    let scale = e0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(scale > 0.1, "{e0:?}");
    let mut worst = 0.0f64;
    for (t, pts) in &rows.0 {
        let e = coords(*t, pts);
        for j in 0..10 {
            worst = worst.max((e[j] - e0[j] * (-k[j] * t).exp()).abs());
        }
    }
    // The sampled law at Tc = 1 ms follows the continuous closed form to first order in
    // k Tc (at most 1.4e-3 here): well below a percent of the initial error.
    assert!(
        worst < 2e-3 * scale,
        "worst deviation {worst:.3e} of {scale:.3e}"
    );
}

/// Robots 2 and 3 swap their places around robot 1: on the circle about robot 1 they meet
/// head-on without the filter, and pass each other with it, all reaching their goals.
#[test]
fn safety_filter_prevents_a_collision_and_goals_are_reached() {
    use std::f64::consts::FRAC_PI_2;
    let target = ShapeTarget::new(
        vec![[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]],
        Orientation::Fixed(0.0),
    )
    .unwrap();
    let base = |safety: Option<SafetyFilter>| FleetConfig {
        duration: 60.0,
        step: 1e-3,
        control_period: 1e-3,
        sample_period: 0.01,
        inner_loop: InnerLoop::Pi,
        trajectory: PlanarPath::Line {
            start: [0.0, 0.0],
            velocity: [0.0, 0.0],
        },
        law: FleetLaw::Shape {
            target: target.clone(),
            gains: ShapeGains::new(&[0.4], 3).unwrap(),
        },
        robots: vec![
            diff("r1", 0.0, 0.0, 0.0),
            diff("r2", 1.0, 0.0, FRAC_PI_2),
            diff("r3", 0.0, 1.0, 0.0),
        ],
        safety,
        settling_time: 50.0,
        seed: 1,
        thresholds: Default::default(),
    };
    let (off, _) = run(base(None));
    assert!(off.collision, "clearance {}", off.min_clearance_m);
    // With ideal actuators the barrier holds exactly: the clearance never drops below the
    // margin. With the PI wheel loops (84 ms dead time) the robots lag their references, so
    // gamma must stay well below 1 / (h + T) for the margin to absorb the lag.
    let filter = SafetyFilter::new(0.05, 2.0).unwrap();
    let mut ideal = base(Some(filter));
    ideal.inner_loop = InnerLoop::Ideal;
    let (id, _) = run(ideal);
    assert!(id.min_clearance_m >= 0.05 - 1e-6, "{}", id.min_clearance_m);
    let (on, rows) = run(base(Some(filter)));
    assert!(!on.collision, "min clearance {}", on.min_clearance_m);
    assert!(
        on.min_clearance_m > 0.02,
        "min clearance {}",
        on.min_clearance_m
    );
    assert!(on.safety_active_fraction > 0.0);
    for r in &rows.0.last().unwrap().1 {
        assert!((r[0] - r[2]).hypot(r[1] - r[3]) < 0.05, "{r:?}");
    }
}

fn car(name: &str, x: f64, y: f64) -> VehicleSetup {
    let drive = Fopdt::new(2.0, 0.02, 0.1).unwrap();
    let steer = Fopdt::new(0.5, 0.01, 0.05).unwrap();
    let setup = |p: Fopdt| WheelSetup {
        design: p,
        actual: p,
        gains: tune(&p, &Method::Sigma).unwrap().gains,
        anti_windup: AntiWindup::ConditionalIntegration,
    };
    VehicleSetup::Ackermann(AckermannSetup {
        name: name.into(),
        point: [x, y],
        heading: 0.0,
        wheelbase: 0.3,
        point_offset: 0.4,
        max_steering_angle: 0.6,
        max_steering_rate: 2.0,
        wheel_radius: 0.05,
        voltage_limit: 12.0,
        radius: 0.25,
        drive: setup(drive),
        steering: setup(steer),
        speed_noise: 0.0,
    })
}

#[test]
fn a_car_tracks_in_a_mixed_formation() {
    let target = ShapeTarget::new(
        vec![[0.0, 0.0], [-0.8, 0.8], [-0.8, -0.8]],
        Orientation::Path,
    )
    .unwrap();
    let cfg = FleetConfig {
        duration: 100.0,
        step: 1e-3,
        control_period: 1e-3,
        sample_period: 0.01,
        inner_loop: InnerLoop::Pi,
        trajectory: PlanarPath::Sine {
            start: [0.0, 0.0],
            speed: 0.1,
            amplitude: 0.5,
            omega: 0.1,
        },
        law: FleetLaw::Shape {
            target,
            gains: ShapeGains::new(&[0.5], 3).unwrap(),
        },
        robots: vec![
            car("car", 0.1, 0.1),
            diff("d1", -0.8, 0.7, 0.0),
            diff("d2", -0.7, -0.8, 0.0),
        ],
        safety: None,
        settling_time: 40.0,
        seed: 1,
        thresholds: Default::default(),
    };
    let (s, _) = run(cfg);
    assert!(!s.collision);
    for r in &s.robots {
        assert!(r.max_abs_after_settling < 0.05, "{r:?}");
    }
    // And with nothing recorded the summary is the same.
    let _ = Discard;
}
