//! The live pair against the simulated pair: two `sim-robot` processes and a `formation`
//! node at a 10 ms control period, across processes on loopback, and `tandem simulate`'s
//! engine on the same scenario. After settling, every formation error of the live run (and
//! each robot's tracking error) stays within twice the simulated one: the transport, the
//! odometry's 50 Hz rate and the loop's timing cost at most a factor of two. The tightest is
//! the bearing: 1.5e-5 rad simulated at the settling time, 7.5 µm of relative position.
//! `TANDEM_ROS_KEEP_OUT=DIR` keeps the live run's outputs there, to compare its
//! `timeseries.csv` with `tandem simulate`'s.

mod common;

use std::time::Duration;

use common::{ep, free_port, Proc};
use tandem_scenario::Scenario;

const SETS: [&str; 3] = [
    "simulation.control_period=0.01",
    "evaluation.settling_time=10",
    "simulation.duration=22",
];

#[test]
fn live_pair_at_10_ms_stays_within_twice_the_simulated_errors() {
    let overrides: Vec<String> = SETS.iter().map(|s| (*s).to_string()).collect();
    let valid = Scenario::parse_with_overrides(tandem_scenario::DEFAULT_TOML, &overrides)
        .unwrap()
        .validate()
        .unwrap();
    let sim = tandem_robot::simulate(
        valid.formation(),
        &mut tandem_robot::engine::Discard,
        |_| {},
    )
    .unwrap();
    let sim_pair = sim.pair().expect("the built-in scenario is a pair");

    let port = free_port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live");
    let mut args = vec!["formation"];
    for s in &SETS {
        args.extend_from_slice(&["--set", s]);
    }
    let e = ep(port);
    args.extend_from_slice(&[
        "--start-timeout",
        "30",
        "--listen",
        &e,
        "--out",
        out.to_str().unwrap(),
    ]);
    let formation = Proc::spawn("formation", &args);
    let robot = |name: &'static str| {
        Proc::spawn(
            name,
            &[
                "sim-robot",
                "--name",
                name,
                "--connect",
                &e,
                "--duration",
                "60",
            ],
        )
    };
    let _r1 = robot("r1");
    let _r2 = robot("r2");
    let (code, stdout, stderr) = formation.wait(Duration::from_secs(90));
    assert_eq!(code, Some(0), "stdout {stdout}\nstderr {stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let live: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("live.json")).unwrap()).unwrap();
    // A run that was mostly stopped would say nothing about tracking.
    assert!(live["stale_fraction"].as_f64().unwrap() <= 0.01, "{live}");
    assert!(live["run_time_s"].as_f64().unwrap() > 21.0, "{live}");
    assert_eq!(summary["verdict"], "pass", "{stdout}");

    let mut lines = Vec::new();
    let mut within = Vec::new();
    for (k, s) in [
        ("xc", &sim_pair.errors.xc),
        ("yc", &sim_pair.errors.yc),
        ("distance", &sim_pair.errors.distance),
        ("bearing", &sim_pair.errors.bearing),
    ] {
        let l = summary["errors"][k]["max_abs_after_settling"]
            .as_f64()
            .unwrap();
        lines.push(format!(
            "{k}: live {l:.3e}, simulated {:.3e}",
            s.max_abs_after_settling
        ));
        within.push(l <= 2.0 * s.max_abs_after_settling);
    }
    if let Ok(keep) = std::env::var("TANDEM_ROS_KEEP_OUT") {
        let _ = std::fs::rename(&out, keep);
    }
    assert!(
        within.iter().all(|w| *w),
        "live max |e| after settling above twice the simulated:\n{}",
        lines.join("\n")
    );
    for (r, s) in summary["robots"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&sim.robots)
    {
        assert_eq!(r["name"], s.name.as_str());
        let l = r["max_abs_after_settling"].as_f64().unwrap();
        assert!(
            l <= 2.0 * s.max_abs_after_settling,
            "{}: live tracking after settling {l:e} > 2 x simulated {:e}",
            s.name,
            s.max_abs_after_settling
        );
    }
    eprintln!("{}", lines.join("\n"));
}
