//! Coverage of the identified 95 % intervals over seeds: the experiment's PRBS, one wheel at
//! a time, played on the `sim-robot --ros2-control` wheels ([`WheelRig`]: the scenario's
//! true plants stepped by tandem-plant's exact-delay simulator) in simulated time, the
//! joint velocities measured with seeded white noise ([`Sensor`]), each wheel's record cut
//! by the experiment record ([`ExperimentRecord::wheel_record`]) and identified by
//! tandem-ident's estimator (its own ZOH model, a different route from the simulator).
//!
//! The timing is that of the live experiment with an ideal transport: commands and joint
//! states at 100 Hz on the same instants, each command held until the next. The delays of a
//! real transport are not modelled here (the cross-process test covers the live path).

use tandem_ident::excitation::{Excitation, Plan, Waveform, Wheels};
use tandem_ident::experiment::{ExperimentRecord, Measure};
use tandem_ident::{identify, Dataset, IdentOptions};
use tandem_ros::ros2_control::{Measurement, Sensor, WheelRig};
use tandem_scenario::Scenario;

const RATE: f64 = 100.0;
const NOISE: f64 = 0.05; // rad/s

fn plan() -> Plan {
    Plan {
        excitation: Excitation {
            waveform: Waveform::with_defaults("prbs", 0.056, 4.0, None).unwrap(),
            level: 0.0,
            amplitude: 4.0,
            duration: 4.0,
            settle: 0.5,
        },
        joints: 2,
        wheels: Wheels::OneAtATime,
    }
}

fn record(plan: Plan) -> ExperimentRecord {
    ExperimentRecord {
        schema: tandem_json::Schema::default(),
        robot: "r1".into(),
        commands_topic: "/r1/forward_command_controller/commands".into(),
        joint_states_topic: "/r1/joint_states".into(),
        joints: vec!["r1_left_wheel_joint".into(), "r1_right_wheel_joint".into()],
        joint_state_index: vec![0, 1],
        plan,
        max_command: 12.0,
        voltage_limit: 12.0,
        max_joint_speed: 30.0,
        rate_hz: RATE,
        measurement: Measure::Velocity,
        start_ns: 0,
        commands_sent: 0,
        joint_states_received: 0,
        joint_states_dropped: 0,
        recording_lost: 0,
        aborted: None,
    }
}

/// One experiment in simulated time: the rig, then per sample the time [s], the commands
/// [V] and the measured velocities [rad/s].
struct Run {
    rig: WheelRig,
    t: Vec<f64>,
    u: Vec<Vec<f64>>,
    y: Vec<Vec<f64>>,
}

fn run(seed: u64, plan: &Plan) -> Run {
    let v = Scenario::builtin().unwrap().validate().unwrap();
    let cfg = v.config();
    let setup = cfg.robots.iter().find(|r| r.name() == "r1").unwrap();
    let mut rig = WheelRig::new(setup, 1e-3).unwrap();
    let mut sensor = Sensor::new(Measurement {
        velocity_noise: NOISE,
        encoder_cpr: None,
        positions_only: false,
        seed,
    });
    let per = (1.0 / (RATE * rig.step_size())).round() as u64;
    let n = (plan.total() / rig.step_size()).round() as u64;
    let (mut t, mut u, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..n {
        if k % per == 0 {
            let tk = k as f64 * rig.step_size();
            let c = plan.commands(tk);
            rig.command(&c);
            t.push(tk);
            y.push(sensor.read(&rig.truth(), tk).velocity);
            u.push(c);
        }
        rig.step();
    }
    Run { rig, t, u, y }
}

#[test]
fn identified_intervals_cover_the_true_wheel_plants_over_seeds() {
    let plan = plan();
    let rec = record(plan);
    let seeds = 1..=20u64;
    let (mut covered, mut total) = ([0usize; 3], 0usize);
    for seed in seeds.clone() {
        let Run { rig, t, u, y } = run(seed, &plan);
        for j in 0..2 {
            let uj: Vec<f64> = u.iter().map(|c| c[j]).collect();
            let yj: Vec<f64> = y.iter().map(|c| c[j]).collect();
            let (tt, uu, yy) = rec.wheel_record(j, 0, &t, &uj, &yj).unwrap();
            let data = Dataset::new(tt, uu, yy, &format!("seed {seed} wheel {j}")).unwrap();
            let id = identify(&data, &IdentOptions::default(), |_, _| {}).unwrap();
            let ci = id.ci95.expect("intervals");
            let truth = rig.true_plants()[j];
            let inside = [(ci.k, truth.k()), (ci.h, truth.h()), (ci.t, truth.t())]
                .map(|(c, x)| c[0] <= x && x <= c[1]);
            eprintln!(
                "seed {seed} wheel {j}: k {:?} ({}), h {:?} ({}), T {:?} ({}): {inside:?}",
                ci.k,
                truth.k(),
                ci.h,
                truth.h(),
                ci.t,
                truth.t()
            );
            for (c, i) in covered.iter_mut().zip(inside) {
                *c += usize::from(i);
            }
            total += 1;
            // Whatever the interval, the estimate is close: 2 % on k, 3 ms on h, 10 % on T.
            assert!(
                (id.plant.k() / truth.k() - 1.0).abs() < 0.02,
                "{:?}",
                id.plant
            );
            assert!((id.plant.h() - truth.h()).abs() < 3e-3, "{:?}", id.plant);
            assert!(
                (id.plant.t() / truth.t() - 1.0).abs() < 0.10,
                "{:?}",
                id.plant
            );
        }
    }
    eprintln!(
        "coverage of {total} wheel records: k {}, h {}, T {}",
        covered[0], covered[1], covered[2]
    );
    // The count is deterministic (seeded). With nominal 95 % intervals, fewer than 34 of 40
    // would happen with probability 0.34 % per parameter (binomial): the floor is 34.
    assert_eq!(total, 40);
    for (name, c) in ["k", "h", "T"].iter().zip(covered) {
        assert!(
            c >= 34,
            "{name}: {c} of {total} intervals contain the truth"
        );
    }
}
