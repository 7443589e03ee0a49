//! `summary.json` and `monte_carlo.json` read back through their types: serialise, read,
//! serialise again, and the texts are equal (a pair, a fleet with the safety filter and car
//! kinds, a box and a Gaussian study).
use serde::{de::DeserializeOwned, Serialize};
use tandem_plant::{BoxSpread, Fopdt, RelativeGaussian};
use tandem_robot::engine::Discard;
use tandem_run::monte_carlo::{monte_carlo, MonteCarloReport};
use tandem_run::RunReport;
use tandem_scenario::{Scenario, DEFAULT_TOML};

fn round_trip<T: Serialize + DeserializeOwned>(report: &T) -> serde_json::Value {
    let text = tandem_json::to_text(report).unwrap();
    let back: T = tandem_json::from_text(&text).unwrap();
    assert_eq!(tandem_json::to_text(&back).unwrap(), text);
    serde_json::from_str(&text).unwrap()
}

fn scenario(text: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::parse_with_overrides(text, &o).unwrap()
}

#[test]
fn run_reports_round_trip_for_a_pair_and_a_fleet() {
    for (text, overrides) in [
        (
            DEFAULT_TOML,
            &["simulation.duration=5", "evaluation.settling_time=2"][..],
        ),
        (
            include_str!("../../../scenarios/cars_crossing.toml"),
            &["simulation.duration=5", "evaluation.settling_time=2"][..],
        ),
    ] {
        let valid = scenario(text, overrides).validate().unwrap();
        let r = tandem_run::run(&valid, "test", &mut Discard, |_| {}).unwrap();
        let v = round_trip(&r);
        assert_eq!(v["schema"], "tandem.run/1");
        assert!(v["verdict"].is_string() && v["law"].is_string());
    }
    // A Monte Carlo report is not a run report.
    let mc = tandem_json::to_text(&serde_json::json!({"schema": "tandem.monte_carlo/1"})).unwrap();
    let e = tandem_json::from_text::<RunReport>(&mc)
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not \"tandem.run/1\""), "{e}");
}

#[test]
fn monte_carlo_reports_round_trip_for_a_box_and_a_gaussian() {
    let scn = scenario(
        DEFAULT_TOML,
        &["simulation.duration=5", "evaluation.settling_time=2"],
    );
    let b = BoxSpread::parse("k=10%,h=0.07:0.1").unwrap();
    let r = monte_carlo(&scn, 4, 1, b, |_| {}).unwrap();
    let v = round_trip(&r);
    assert_eq!(v["schema"], "tandem.monte_carlo/1");
    assert_eq!(v["distribution"]["kind"], "uniform_box");
    let p = Fopdt::seed_right();
    let sd = [0.02, 0.05, 0.04];
    let mut cov = [[0.0; 4]; 4];
    let x = [p.k(), p.h(), p.t()];
    for i in 0..3 {
        cov[i][i] = (sd[i] * x[i]).powi(2);
    }
    cov[3][3] = 1e-6;
    let g = RelativeGaussian::from_covariance(&p, &cov).unwrap();
    let r = monte_carlo(&scn, 4, 1, g, |_| {}).unwrap();
    let v = round_trip(&r);
    assert_eq!(v["distribution"]["kind"], "gaussian");
    // The Gaussian read back draws as the original (its factor is rebuilt on reading).
    let back: MonteCarloReport = tandem_json::from_text(&v.to_string()).unwrap();
    let again = monte_carlo(&scn, 4, 1, back.distribution, |_| {}).unwrap();
    assert_eq!(again.per_run, r.per_run);
}
