//! Fleets on the one engine: the N-robot laws against their closed forms, the slot law's
//! independence of the robots' order, the safety filter's guarantees with ideal and PI
//! actuators, and the steered kinds.
mod common;

use common::{car, diff, run, summary, tricycle};
use tandem_robot::engine::OwnedSample;
use tandem_robot::safety::SafetyFilter;
use tandem_robot::shape::{self, Orientation, ShapeGains, ShapeTarget};
use tandem_robot::{FormationConfig, InnerLoop, Law, PlanarPath, Thresholds};

fn fleet(law: Law, robots: Vec<tandem_robot::RobotSetup>, path: PlanarPath) -> FormationConfig {
    FormationConfig {
        duration: 12.0,
        step: 1e-3,
        control_period: 1e-3,
        sample_period: 0.01,
        inner_loop: InnerLoop::Ideal,
        trajectory: path,
        law,
        robots,
        safety: None,
        settling_time: 5.0,
        seed: 1,
        thresholds: Thresholds::default(),
    }
}

fn wedge() -> ShapeTarget {
    ShapeTarget::new(
        vec![
            [0.0, 0.0],
            [-0.6, 0.6],
            [-0.6, -0.6],
            [-1.2, 1.2],
            [-1.2, -1.2],
        ],
        Orientation::Path,
    )
    .unwrap()
}

fn wedge_robots() -> Vec<tandem_robot::RobotSetup> {
    [
        [0.3, 0.2],
        [-0.8, 0.5],
        [-0.2, -0.9],
        [-1.0, 1.8],
        [-1.9, -0.4],
    ]
    .iter()
    .enumerate()
    .map(|(i, s)| diff(&format!("r{i}"), s[0], s[1], 0.4))
    .collect()
}

const LINE: PlanarPath = PlanarPath::Line {
    start: [0.0, 0.0],
    velocity: [0.2, 0.1],
};

#[test]
fn coordinates_errors_with_ideal_actuators_follow_the_closed_form() {
    let target = wedge();
    let k: Vec<f64> = (0..10).map(|j| 0.5 + 0.1 * j as f64).collect();
    let law = Law::Coordinates {
        target: target.clone(),
        gains: ShapeGains::new(&k, 5).unwrap(),
    };
    let out = run(fleet(law, wedge_robots(), LINE)).unwrap();
    assert!(!out.summary.collision);
    // The error from the recorded points, against the desired coordinates built here.
    let theta = 0.1f64.atan2(0.2);
    let coords = |s: &OwnedSample| {
        let q: Vec<[f64; 2]> = s.robots.iter().map(|r| [r.x, r.y]).collect();
        let mut p = vec![0.0; 10];
        shape::coordinates(&q, &mut p);
        let (c, v) = LINE.eval(s.t);
        let (mut pd, mut pdd, mut dp) = (vec![0.0; 10], vec![0.0; 10], vec![[0.0; 2]; 5]);
        let h = target.heading(v, [0.0, 0.0], theta);
        target.desired(c, v, h, &mut pd, &mut pdd, &mut dp);
        let mut e = vec![0.0; 10];
        shape::error(&pd, &p, &mut e);
        e
    };
    let e0 = coords(&out.samples[0]);
    let scale = e0.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(scale > 0.1, "{e0:?}");
    let mut worst = 0.0f64;
    for s in &out.samples {
        let e = coords(s);
        for j in 0..10 {
            worst = worst.max((e[j] - e0[j] * (-k[j] * s.t).exp()).abs());
        }
    }
    // The sampled law at Tc = 1 ms follows the continuous closed form to first order in
    // k Tc (at most 1.4e-3 here): well below a percent of the initial error.
    assert!(
        worst < 2e-3 * scale,
        "worst deviation {worst:.3e} of {scale:.3e}"
    );
}

/// The slot law: with ideal actuators each robot's error `P_i,d − P_i` decays as
/// `e_i(0) e^{−k t}` along a straight line (closed form, from the recorded rows).
#[test]
fn slot_errors_with_ideal_actuators_decay_along_straight_lines() {
    let k: Vec<f64> = (0..10).map(|j| 0.4 + 0.05 * j as f64).collect();
    let law = Law::Slots {
        target: wedge(),
        gains: ShapeGains::new(&k, 5).unwrap(),
    };
    let out = run(fleet(law, wedge_robots(), LINE)).unwrap();
    let e = |s: &OwnedSample, i: usize| {
        let r = &s.robots[i];
        [r.x_d - r.x, r.y_d - r.y]
    };
    let mut worst = 0.0f64;
    for s in &out.samples {
        for i in 0..5 {
            let (e0, et) = (e(&out.samples[0], i), e(s, i));
            for c in 0..2 {
                let exact = e0[c] * (-k[2 * i + c] * s.t).exp();
                worst = worst.max((et[c] - exact).abs());
            }
        }
    }
    assert!(worst < 3e-3, "worst deviation {worst:.3e} m");
    // Equal x and y gains: the error keeps its direction (a straight line to the slot).
    let eq = Law::Slots {
        target: wedge(),
        gains: ShapeGains::new(&[0.6], 5).unwrap(),
    };
    let mut cfg = fleet(eq, wedge_robots(), LINE);
    cfg.settling_time = 10.0;
    let out = run(cfg).unwrap();
    for i in 0..5 {
        let e0 = e(&out.samples[0], i);
        for s in out.samples.iter().filter(|s| s.t < 6.0) {
            let et = e(s, i);
            let cross = e0[0] * et[1] - e0[1] * et[0];
            let norm = e0[0].hypot(e0[1]) * et[0].hypot(et[1]);
            assert!(cross.abs() <= 2e-3 * norm.max(1e-9), "robot {i} at {}", s.t);
        }
    }
    assert!(out.summary.passed, "{:?}", out.summary.checks);
}

/// Listing the same robots in another order gives the same motion with the slot law (each
/// robot's path is its own), while the coordinates law's transients change.
#[test]
fn slot_law_is_independent_of_the_order_and_coordinates_are_not() {
    let order = [3usize, 0, 4, 2, 1];
    let permuted = |t: &ShapeTarget| {
        ShapeTarget::new(
            order.iter().map(|&i| t.offsets()[i]).collect(),
            t.orientation(),
        )
        .unwrap()
    };
    let robots = wedge_robots();
    let robots_p: Vec<_> = order.iter().map(|&i| robots[i].clone()).collect();
    for (slots, same) in [(true, true), (false, false)] {
        let law = |t: ShapeTarget| {
            let gains = ShapeGains::new(&[0.5], 5).unwrap();
            if slots {
                Law::Slots { target: t, gains }
            } else {
                Law::Coordinates { target: t, gains }
            }
        };
        let mut a_cfg = fleet(law(wedge()), robots.clone(), LINE);
        let mut b_cfg = fleet(law(permuted(&wedge())), robots_p.clone(), LINE);
        a_cfg.inner_loop = InnerLoop::Pi;
        b_cfg.inner_loop = InnerLoop::Pi;
        let (a, b) = (run(a_cfg).unwrap(), run(b_cfg).unwrap());
        let mut dev = 0.0f64;
        for (sa, sb) in a.samples.iter().zip(&b.samples) {
            for (k, &i) in order.iter().enumerate() {
                let (ra, rb) = (&sa.robots[i], &sb.robots[k]);
                dev = dev.max((ra.x - rb.x).abs()).max((ra.y - rb.y).abs());
            }
        }
        if same {
            assert_eq!(dev, 0.0, "slots: paths differ by {dev} m");
        } else {
            assert!(dev > 1e-3, "coordinates: paths differ by only {dev} m");
        }
    }
}

/// Robots 2 and 3 swap their places: they meet head-on without the filter, and pass each
/// other with it (the right-hand rule), all reaching their slots; with ideal actuators the
/// barrier on the points holds exactly, so the bodies keep the margin.
#[test]
fn safety_filter_prevents_a_collision_and_slots_are_reached() {
    use std::f64::consts::PI;
    let target = ShapeTarget::new(
        vec![[0.0, 0.0], [-1.5, 0.0], [1.5, 0.0]],
        Orientation::Fixed(0.0),
    )
    .unwrap();
    let base = |safety: Option<SafetyFilter>, mode: InnerLoop| FormationConfig {
        duration: 40.0,
        inner_loop: mode,
        safety,
        settling_time: 30.0,
        ..fleet(
            Law::Slots {
                target: target.clone(),
                gains: ShapeGains::new(&[0.5], 3).unwrap(),
            },
            vec![
                diff("r1", 0.0, 2.0, 0.0),
                diff("r2", 1.5, 0.0, PI),
                diff("r3", -1.5, 0.0, 0.0),
            ],
            PlanarPath::Line {
                start: [0.0, 0.0],
                velocity: [0.0, 0.0],
            },
        )
    };
    let off = summary(base(None, InnerLoop::Pi));
    assert!(off.collision, "clearance {}", off.min_clearance_m);
    assert!(!off.passed);
    let filter = SafetyFilter::new(0.05, 2.0).unwrap();
    let id = summary(base(Some(filter), InnerLoop::Ideal));
    assert!(id.min_clearance_m >= 0.05 - 1e-3, "{}", id.min_clearance_m);
    let on = summary(base(Some(filter), InnerLoop::Pi));
    assert!(!on.collision, "min clearance {}", on.min_clearance_m);
    assert!(on.safety_active_fraction > 0.0);
    let qp = on.safety.as_ref().unwrap().qp;
    assert_eq!(qp.infeasible + qp.unconverged, 0, "{qp:?}");
    for r in &on.robots {
        assert!(r.final_error_m < 0.05 && !r.stalled, "{r:?}");
    }
    assert!(on.passed, "{:?}", on.checks);
}

/// Two robots swap places head-on, with ideal actuators: the meeting is exactly symmetric
/// (with the PI wheels the left and right plants differ, which breaks it). The plain QP
/// deadlocks: they stop short of each other for good, and the stall check reports it. The
/// right-hand rule gets them through.
#[test]
fn the_plain_qp_deadlocks_head_on_and_the_right_hand_rule_resolves_it() {
    use std::f64::consts::PI;
    let target = ShapeTarget::new(vec![[-2.0, 0.0], [2.0, 0.0]], Orientation::Fixed(0.0)).unwrap();
    let cfg = |f: SafetyFilter| FormationConfig {
        duration: 30.0,
        inner_loop: InnerLoop::Ideal,
        safety: Some(f),
        settling_time: 25.0,
        ..fleet(
            Law::Slots {
                target: target.clone(),
                gains: ShapeGains::new(&[0.5], 2).unwrap(),
            },
            vec![diff("west", 2.0, 0.0, PI), diff("east", -2.0, 0.0, 0.0)],
            PlanarPath::Line {
                start: [0.0, 0.0],
                velocity: [0.0, 0.0],
            },
        )
    };
    let filter = SafetyFilter::new(0.05, 2.0).unwrap();
    let plain = summary(cfg(filter.without_deadlock_breaking()));
    assert!(!plain.collision);
    assert_eq!(plain.stall.stalled, ["west", "east"], "{:?}", plain.robots);
    assert!(
        plain.robots.iter().all(|r| r.final_error_m > 1.0),
        "{:?}",
        plain.robots
    );
    assert!(!plain.passed);
    let resolved = summary(cfg(filter));
    assert!(resolved.stall.stalled.is_empty() && !resolved.collision);
    assert!(
        resolved.robots.iter().all(|r| r.final_error_m < 1e-3),
        "{:?}",
        resolved.robots
    );
    assert!(resolved.passed, "{:?}", resolved.checks);
}

#[test]
fn steered_robots_track_in_a_mixed_formation() {
    let target = ShapeTarget::new(
        vec![[0.0, 0.0], [-0.8, 0.8], [-0.8, -0.8], [-1.6, 0.0]],
        Orientation::Path,
    )
    .unwrap();
    for law in ["slots", "coordinates"] {
        let gains = ShapeGains::new(&[0.5], 4).unwrap();
        let law = if law == "slots" {
            Law::Slots {
                target: target.clone(),
                gains,
            }
        } else {
            Law::Coordinates {
                target: target.clone(),
                gains,
            }
        };
        let cfg = FormationConfig {
            duration: 100.0,
            inner_loop: InnerLoop::Pi,
            settling_time: 40.0,
            ..fleet(
                law,
                vec![
                    car("car", 0.1, 0.1, 0.0),
                    diff("d1", -0.8, 0.7, 0.0),
                    diff("d2", -0.7, -0.8, 0.0),
                    tricycle("trike", -1.7, 0.05, 0.0),
                ],
                PlanarPath::Sine {
                    start: [0.0, 0.0],
                    speed: 0.1,
                    amplitude: 0.5,
                    omega: 0.1,
                },
            )
        };
        let s = summary(cfg);
        assert!(!s.collision);
        for r in &s.robots {
            assert!(r.max_abs_after_settling < 0.05, "{r:?}");
        }
        assert!(s.passed, "{:?}", s.checks);
    }
}

/// `orientation = "path"` on a path that starts at rest: the formation is oriented from the
/// start along the direction in which the path first leaves rest, so the desired points
/// move smoothly instead of snapping round when the path starts.
#[test]
fn a_path_oriented_shape_from_rest_does_not_snap() {
    let path: PlanarPath = serde_json::from_str(
        r#"{"kind": "waypoints", "points": [[5, 0, 0], [15, 0, 3], [25, 1, 6]]}"#,
    )
    .unwrap();
    let target = ShapeTarget::new(
        vec![[0.0, 0.0], [-0.8, 0.8], [-0.8, -0.8]],
        Orientation::Path,
    )
    .unwrap();
    let cfg = FormationConfig {
        duration: 20.0,
        settling_time: 15.0,
        ..fleet(
            Law::Slots {
                target,
                gains: ShapeGains::new(&[0.5], 3).unwrap(),
            },
            vec![
                diff("a", 0.0, 0.0, 1.5),
                diff("b", 0.8, -0.8, 1.5),
                diff("c", -0.8, -0.8, 1.5),
            ],
            path,
        )
    };
    let theta = tandem_robot::law::departure_heading(&cfg.trajectory, 1e-3, 20.0);
    let (_, v) = cfg.trajectory.eval(5.001);
    assert!(
        (theta - v[1].atan2(v[0])).abs() < 1e-6 && theta > 1.2,
        "{theta}"
    );
    let out = run(cfg).unwrap();
    // Before the path moves (t < 5 s) the slots already face the way it will leave (about
    // north): robot b's offset (-0.8, 0.8) is rotated by θ.
    let first = &out.samples[0].robots[1];
    let (s, c) = theta.sin_cos();
    let want = [c * -0.8 - s * 0.8, s * -0.8 + c * 0.8];
    assert!(
        (first.x_d - want[0]).abs() < 1e-9 && (first.y_d - want[1]).abs() < 1e-9,
        "{first:?} vs {want:?}"
    );
    let mut jump = 0.0f64;
    for w in out.samples.windows(2) {
        for (a, b) in w[0].robots.iter().zip(&w[1].robots) {
            jump = jump.max((a.x_d - b.x_d).hypot(a.y_d - b.y_d));
        }
    }
    // The slots move at most about 0.4 m/s: 4 mm per 10 ms row, never a jump.
    assert!(jump < 0.01, "the desired points jumped by {jump} m");
}
