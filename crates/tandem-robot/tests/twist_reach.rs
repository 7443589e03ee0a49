//! `RobotSetup::clamp_twist`, `twist_reach` and the steering conversions, checked against
//! the actuator models: a clamped twist is what the simulated robot actually settles on, and
//! no command, however large, makes a robot's state non-finite.

mod common;

use common::{car, diff, tricycle};
use tandem_robot::actuator::SimulatedRobot;
use tandem_robot::{InnerLoop, RobotSetup};

fn settle(setup: &RobotSetup, v: f64, w: f64, steps: usize) -> (f64, f64) {
    let mut r = SimulatedRobot::new(setup, InnerLoop::Pi, 1e-3, 1, None, 1).unwrap();
    r.command(v, w);
    for _ in 0..steps {
        r.step();
    }
    let s = r.state().signals;
    (s.v, s.w)
}

#[test]
fn reachable_twists_are_kept_and_others_scaled_to_what_the_robot_settles_on() {
    let d = diff("d", 0.0, 0.0, 0.0);
    let reach = d.twist_reach();
    // Paper robot: r = 0.035, l = 0.1, W = 12 |k| per wheel.
    let (kr, kl) = (1.0646, 1.1257);
    assert!(
        (reach.max_speed - 0.5 * 0.035 * 12.0 * (kr + kl)).abs() < 1e-3,
        "{reach:?}"
    );
    assert!((reach.max_yaw_rate - reach.max_speed / 0.1).abs() < 1e-12);
    let ok = d.clamp_twist(0.2, 0.5);
    assert_eq!((ok.v, ok.w, ok.clamped), (0.2, 0.5, false));
    // 10 m/s with curvature 0.5 /m: scaled, the curvature kept.
    let c = d.clamp_twist(10.0, 5.0);
    assert!(c.clamped && (c.w / c.v - 0.5).abs() < 1e-12, "{c:?}");
    // The robot commanded the unclamped twist settles on the clamped one (its wheel
    // references are scaled by the same rule).
    let (v, w) = settle(&d, 10.0, 5.0, 6000);
    assert!(
        (v - c.v).abs() < 2e-3 && (w - c.w).abs() < 2e-2,
        "{v} {w} vs {c:?}"
    );

    for s in [car("c", 0.0, 0.0, 0.0), tricycle("t", 0.0, 0.0, 0.0)] {
        let reach = s.twist_reach();
        assert_eq!(reach.max_steering_angle, Some(0.6));
        // A turn sharper than tan(0.6)/L: the curvature is clamped, the speed kept.
        let c = s.clamp_twist(0.2, 5.0);
        assert!(
            c.clamped && (c.w / c.v - 0.6f64.tan() / 0.3).abs() < 1e-9,
            "{c:?}"
        );
        assert!(c.v <= 0.2 + 1e-12);
        let (v, w) = settle(&s, 0.2, 5.0, 8000);
        assert!(
            (v - c.v).abs() < 5e-3 && (w - c.w).abs() < 2e-2,
            "{v} {w} vs {c:?}"
        );
        // No turn on the spot for a steered robot.
        let c = s.clamp_twist(0.0, 1.0);
        assert_eq!((c.v, c.w, c.clamped), (0.0, 0.0, true));
        // Too fast: the speed is clamped to the drive's reach.
        let c = s.clamp_twist(100.0, 0.0);
        assert!(c.clamped && (c.v - reach.max_speed).abs() < 1e-12, "{c:?}");
    }
}

#[test]
fn huge_and_non_finite_commands_never_make_the_state_non_finite() {
    let huge = [
        (1e308, 0.0),
        (-1e308, 1e308),
        (0.0, f64::MAX),
        (f64::MIN_POSITIVE, 1e300),
        (1e-300, -1e308),
        (f64::NAN, 1.0),
        (f64::INFINITY, 0.0),
    ];
    for s in [
        diff("d", 0.0, 0.0, 0.0),
        car("c", 0.0, 0.0, 0.0),
        tricycle("t", 0.0, 0.0, 0.0),
    ] {
        let reach = s.twist_reach();
        for mode in [InnerLoop::Pi, InnerLoop::Ideal] {
            let mut r = SimulatedRobot::new(&s, mode, 1e-3, 1, None, 1).unwrap();
            for (v, w) in huge {
                let c = s.clamp_twist(v, w);
                assert!(c.v.is_finite() && c.w.is_finite(), "{v} {w}: {c:?}");
                assert!(
                    c.v.abs() <= reach.max_speed * (1.0 + 1e-12)
                        && c.w.abs() <= reach.max_yaw_rate * (1.0 + 1e-12),
                    "{v} {w}: {c:?} vs {reach:?}"
                );
                assert!(c.clamped || (v == 0.0 && w == 0.0));
                r.command(c.v, c.w);
                for _ in 0..500 {
                    r.step();
                }
                let st = r.state();
                assert!(
                    [
                        st.pose.x,
                        st.pose.y,
                        st.pose.phi,
                        st.signals.v,
                        st.signals.w
                    ]
                    .iter()
                    .all(|x| x.is_finite()),
                    "{v} {w}: {st:?}"
                );
            }
        }
    }
}

#[test]
fn steering_conversions_invert_each_other() {
    let c = car("c", 0.0, 0.0, 0.0);
    let (v, w) = c.twist_of_steering(0.3, 0.2).unwrap();
    assert!((w - 0.3 * 0.2f64.tan() / 0.3).abs() < 1e-15);
    let (speed, delta) = c.steering_of_twist(v, w).unwrap();
    assert!((speed - 0.3).abs() < 1e-15 && (delta - 0.2).abs() < 1e-12);
    // Clamped to the limit; at rest a turn steers fully, no turn steers straight.
    assert_eq!(c.steering_of_twist(0.1, 10.0).unwrap().1, 0.6);
    assert_eq!(c.steering_of_twist(0.0, -1.0).unwrap(), (0.0, -0.6));
    assert_eq!(c.steering_of_twist(0.0, 0.0).unwrap(), (0.0, 0.0));
    assert!(diff("d", 0.0, 0.0, 0.0)
        .steering_of_twist(1.0, 1.0)
        .is_none());
    assert!(diff("d", 0.0, 0.0, 0.0)
        .twist_of_steering(1.0, 1.0)
        .is_none());
}

#[test]
fn wheel_joint_angles_roll_the_distance_travelled() {
    // Each wheel rolls without slip: with ideal wheels commanded straight ahead, r × angle
    // is the distance the axle centre moved (from the pose, integrated separately by the arc
    // model); with the PI wheels (the two wheels differ, so the robot turns a little), the
    // heading change is r (angle_R − angle_L) / 2l.
    let d = diff("d", 0.0, 0.0, 0.0);
    let mut r = SimulatedRobot::new(&d, InnerLoop::Ideal, 1e-3, 1, None, 1).unwrap();
    let x0 = r.state().pose.x;
    r.command(0.2, 0.0);
    for _ in 0..4000 {
        r.step();
    }
    let (pos, _) = r.joint_positions();
    let dx = r.state().pose.x - x0;
    for a in pos {
        assert!((a * 0.035 - dx).abs() < 1e-9 * dx.max(1.0), "{a} vs {dx}");
    }
    let mut r = SimulatedRobot::new(&d, InnerLoop::Pi, 1e-3, 1, None, 1).unwrap();
    let phi0 = r.state().pose.phi;
    r.command(0.2, 0.3);
    for _ in 0..4000 {
        r.step();
    }
    let (pos, vel) = r.joint_positions();
    let dphi = r.state().pose.phi - phi0;
    assert!(
        (0.035 * (pos[0] - pos[1]) / 0.2 - dphi).abs() < 1e-9,
        "{pos:?} vs {dphi}"
    );
    assert!(
        ((vel[0] + vel[1]) * 0.5 * 0.035 - 0.2).abs() < 1e-3,
        "{vel:?}"
    );
    // A car: the rear wheel rolls the distance; the steering joint reads its angle.
    let c = car("c", 0.0, 0.0, 0.0);
    let mut r = SimulatedRobot::new(&c, InnerLoop::Pi, 1e-3, 1, None, 1).unwrap();
    r.command(0.2, 0.0);
    for _ in 0..4000 {
        r.step();
    }
    let (pos, vel) = r.joint_positions();
    let p = r.state().pose;
    let start = c.start_pose();
    let dist = (p.x - start.x).hypot(p.y - start.y);
    assert!(
        (pos[0] * 0.05 - dist).abs() < 1e-6,
        "{pos:?} {vel:?} vs {dist} {p:?} {start:?}"
    );
    assert_eq!(vel[1], 0.0);
    assert!(pos[1].abs() < 1e-6);
}
