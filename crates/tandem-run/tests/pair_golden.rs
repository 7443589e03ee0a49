//! The paper's pair is the two-robot case of the one engine, and its numbers did not change
//! when the pair and the fleets became one engine: every number of `summary.json` and every
//! 50th row of `timeseries.csv` equal, to 1e-12, what the separate pair cascade wrote
//! before (recorded in `tests/data/pair_golden/`, see its README).
use std::path::Path;

use serde_json::Value;
use tandem_scenario::{Scenario, DEFAULT_TOML};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/pair_golden");

/// `|a − b| <= 1e-12 max(1, |b|)`.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

/// Every number of `want` at `path` equals the one in `got` (keys that hold run times or
/// changed their structure are skipped; the checks are compared by name).
fn compare(path: &str, got: &Value, want: &Value, worst: &mut f64) {
    match (got, want) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            *worst = worst.max((a - b).abs() / b.abs().max(1.0));
            assert!(close(a, b), "{path}: {a} vs {b}");
        }
        (Value::Object(a), Value::Object(b)) => {
            for (k, w) in b {
                if [
                    "compute_time_s",
                    "sink_time_s",
                    "scenario",
                    "robots",
                    "checks",
                ]
                .contains(&k.as_str())
                {
                    continue;
                }
                let g = a.get(k).unwrap_or_else(|| panic!("{path}.{k} is gone"));
                compare(&format!("{path}.{k}"), g, w, worst);
            }
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{path}");
            for (i, (g, w)) in a.iter().zip(b).enumerate() {
                compare(&format!("{path}[{i}]"), g, w, worst);
            }
        }
        (g, w) => assert_eq!(g, w, "{path}"),
    }
}

fn case(name: &str, args: &str) -> f64 {
    let (text, sets): (String, Vec<String>) = if args.ends_with(".toml") {
        (
            std::fs::read_to_string(Path::new(DIR).join(args)).unwrap(),
            Vec::new(),
        )
    } else {
        (
            DEFAULT_TOML.to_string(),
            args.split_whitespace()
                .filter(|a| *a != "--set")
                .map(String::from)
                .collect(),
        )
    };
    let valid = Scenario::parse_with_overrides(&text, &sets)
        .unwrap()
        .validate()
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    tandem_run::write_run(&valid, name, dir.path(), false, |_| {}).unwrap();
    let mut worst = 0.0f64;
    // summary.json
    let got: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let want: Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(DIR).join(format!("{name}.summary.json"))).unwrap(),
    )
    .unwrap();
    compare(name, &got, &want, &mut worst);
    for w in want["checks"].as_array().unwrap() {
        let g = got["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["name"] == w["name"])
            .unwrap_or_else(|| panic!("{name}: check {} is gone", w["name"]));
        compare(
            &format!("{name}.checks"),
            &g["value"],
            &w["value"],
            &mut worst,
        );
        assert_eq!(g["pass"], w["pass"], "{name}: {}", w["name"]);
    }
    // timeseries.csv: the same header, and every 50th row.
    let mut rows = csv::Reader::from_path(dir.path().join("timeseries.csv")).unwrap();
    let mut golden =
        csv::Reader::from_path(Path::new(DIR).join(format!("{name}.timeseries.csv"))).unwrap();
    assert_eq!(rows.headers().unwrap(), golden.headers().unwrap(), "{name}");
    let all: Vec<csv::StringRecord> = rows.records().map(Result::unwrap).collect();
    let mut n = 0;
    for (k, g) in golden.records().enumerate() {
        let g = g.unwrap();
        let r = &all[50 * k];
        for (a, b) in r.iter().zip(g.iter()) {
            let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
            worst = worst.max((a - b).abs() / b.abs().max(1.0));
            assert!(close(a, b), "{name}: row {} {a} vs {b}", 50 * k);
        }
        n += 1;
    }
    assert!(n > 50, "{name}: {n} rows compared");
    worst
}

#[test]
fn the_paper_pair_is_unchanged_to_1e_12() {
    let cases = std::fs::read_to_string(Path::new(DIR).join("cases.txt")).unwrap();
    let mut report = Vec::new();
    for line in cases.lines().filter(|l| !l.trim().is_empty()) {
        let (name, args) = line.split_once('|').unwrap();
        report.push((name.to_string(), case(name, args)));
    }
    eprintln!("largest relative difference per case: {report:?}");
    assert_eq!(report.len(), 5);
}

#[test]
fn the_demo_formation_is_unchanged() {
    let valid = Scenario::builtin().unwrap().validate().unwrap();
    let dir = tempfile::tempdir().unwrap();
    tandem_run::write_run(&valid, "demo", dir.path(), false, |_| {}).unwrap();
    let got: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let want: Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(DIR).join("demo_formation.summary.json")).unwrap(),
    )
    .unwrap();
    let mut worst = 0.0;
    compare("demo", &got, &want, &mut worst);
    assert_eq!(got["verdict"], want["verdict"]);
}
