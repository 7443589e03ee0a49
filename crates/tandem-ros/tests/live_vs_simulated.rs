//! The live pair against the simulated pair: two `sim-robot` processes and a `formation`
//! node at a 10 ms control period, across processes on loopback, and `tandem simulate`'s
//! engine on the same scenario. After settling, every formation error of the live run (and
//! each robot's tracking error) stays within twice the simulated one: the transport, the
//! odometry's 50 Hz rate and the loop's timing cost at most a factor of two. The tightest is
//! the bearing: 1.5e-5 rad simulated at the settling time, 7.5 µm of relative position.
//! The phases of the processes' clocks bias the bearing from run to run, so the claim is
//! checked on the best of up to three runs (see [`ATTEMPTS`]).
//! `TANDEM_ROS_KEEP_OUT=DIR` keeps the last live run's outputs there, to compare its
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

/// What one live run gave against the simulation.
struct Attempt {
    /// One line per compared error.
    lines: Vec<String>,
    /// Every error within twice the simulated one.
    within: bool,
    /// The largest live/simulated ratio of the errors.
    worst: f64,
    /// The formation loop's 99th-percentile wake-up lateness \[s\] (`live.json`).
    p99_s: f64,
}

/// Runs tried for one within twice the simulated errors. A live run has three unsynchronised
/// clocks (each robot's 1 ms step, the node's 10 ms loop) whose phases are drawn afresh each
/// run, and they bias the bearing, the smallest error (live/simulated 0.91 to 2.6 in seven
/// runs on 2026-12-17, the loop on time in each): the claim is checked on the best of up to
/// three runs, and every run must stay within [`EVERY_RUN`] times the simulated errors.
const ATTEMPTS: usize = 3;
/// The bound every undisturbed live run meets (a factor on the simulated errors).
const EVERY_RUN: f64 = 5.0;
/// A run whose formation loop woke more than this late at its 99th percentile \[s\] (the
/// jitter bound of issue 18, 1 ms) was disturbed by the machine: it is reported and not held
/// to [`EVERY_RUN`] (it may still be the run within twice). Seen in CI: p99 3.3 ms with the
/// bearing 34x the simulated.
const DISTURBED_P99_S: f64 = 1e-3;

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
    let mut report = Vec::new();
    for attempt in 1..=ATTEMPTS {
        let a = live_run(&sim);
        let disturbed = a.p99_s > DISTURBED_P99_S;
        report.push(format!(
            "run {attempt} (loop p99 lateness {:.3} ms{}, worst live/simulated {:.2}):\n{}",
            a.p99_s * 1e3,
            if disturbed {
                ": disturbed, not held to the 5x bound"
            } else {
                ""
            },
            a.worst,
            a.lines.join("\n")
        ));
        assert!(
            disturbed || a.worst <= EVERY_RUN,
            "a live error above {EVERY_RUN} x the simulated one:\n{}",
            report.join("\n")
        );
        if a.within {
            eprintln!("{}", report.join("\n"));
            return;
        }
    }
    panic!(
        "live max |e| after settling above twice the simulated in {ATTEMPTS} runs:\n{}",
        report.join("\n")
    );
}

/// One live run of the pair (two `sim-robot`s and the `formation` node over loopback),
/// compared with `sim`.
fn live_run(sim: &tandem_robot::Summary) -> Attempt {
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
    let p99_s = live["jitter"]["p99_s"].as_f64().unwrap();
    assert!(p99_s.is_finite() && p99_s >= 0.0, "{live}");

    let mut lines = Vec::new();
    let mut within = true;
    let mut worst = 0.0_f64;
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
        within &= l <= 2.0 * s.max_abs_after_settling;
        worst = worst.max(l / s.max_abs_after_settling);
    }
    for (r, s) in summary["robots"]
        .as_array()
        .unwrap()
        .iter()
        .zip(&sim.robots)
    {
        assert_eq!(r["name"], s.name.as_str());
        let l = r["max_abs_after_settling"].as_f64().unwrap();
        lines.push(format!(
            "{} tracking: live {l:.3e}, simulated {:.3e}",
            s.name, s.max_abs_after_settling
        ));
        within &= l <= 2.0 * s.max_abs_after_settling;
        worst = worst.max(l / s.max_abs_after_settling);
    }
    if let Ok(keep) = std::env::var("TANDEM_ROS_KEEP_OUT") {
        let _ = std::fs::remove_dir_all(&keep);
        let _ = std::fs::rename(&out, keep);
    }
    Attempt {
        lines,
        within,
        worst,
        p99_s,
    }
}
