//! Every tuning report reads back through its own type: serialise, read, serialise again,
//! and the texts are equal; a report of another kind is refused by its schema tag.
use serde::{de::DeserializeOwned, Serialize};
use tandem_pi::PiGains;
use tandem_plant::{Fopdt, PlantBox};
use tandem_tuning::analysis::{AnalysisOptions, PlantContext};
use tandem_tuning::fastest::FastestSpec;
use tandem_tuning::pipeline::{analyse_methods, RegionReport, RootsReport, StepReport, TuneReport};
use tandem_tuning::Method;

fn round_trip<T: Serialize + DeserializeOwned>(report: &T) -> serde_json::Value {
    let text = tandem_json::to_text(report).unwrap();
    let back: T = tandem_json::from_text(&text).unwrap();
    assert_eq!(tandem_json::to_text(&back).unwrap(), text);
    serde_json::from_str(&text).unwrap()
}

fn opts() -> AnalysisOptions {
    AnalysisOptions {
        duration: Some(1.0),
        dt: Some(1e-3),
        ..AnalysisOptions::default()
    }
}

#[test]
fn tune_report_round_trips_with_every_method_kind() {
    let p = Fopdt::seed_right();
    let ctx = PlantContext::new(&p);
    let b = PlantBox::relative(&p, 0.05, 0.05, 0.05).unwrap();
    let methods = [
        Method::Sigma,
        Method::SigmaMs { max_ms: 1.6 },
        Method::Lambda { lambda: None },
        Method::Haalman,
        Method::Simc { tau_c: None },
        Method::Amigo,
        Method::Fastest(FastestSpec::default()),
        Method::Manual { kp: 0.2, ki: 3.0 },
    ];
    let m = analyse_methods(&ctx, &methods, &opts(), Some(&b)).unwrap();
    let report = TuneReport::new("seed-right", &ctx, &m, &opts()).unwrap();
    let v = round_trip(&report);
    assert_eq!(v["schema"], "tandem.tune/1");
    // Method names are the contract's strings; the Ms-limited design names itself.
    let names: Vec<&str> = v["designs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["method"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["sigma", "sigma_ms", "lambda", "haalman", "simc", "amigo", "fastest", "manual"]
    );
    assert_eq!(v["simulation"]["controller"], "continuous");
    assert_eq!(v["designs"][0]["sigma"]["branch"], "+");
    // A step report is not a tune report.
    let step = StepReport::new("seed-right", &p, &m);
    let e = tandem_json::from_text::<TuneReport>(&tandem_json::to_text(&step).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"tandem.step/1\" is not \"tandem.tune/1\""),
        "{e}"
    );
    assert_eq!(round_trip(&step)["schema"], "tandem.step/1");
}

#[test]
fn region_and_roots_reports_round_trip() {
    let p = Fopdt::seed_left();
    let r = RegionReport::new("seed-left", &p, &[0.0, 5.0], 64, &[Method::Sigma], true).unwrap();
    assert_eq!(round_trip(&r)["schema"], "tandem.region/1");
    let g = PiGains::new(0.3, 6.0).unwrap();
    let roots = RootsReport::new("seed-left", &p, &g, None).unwrap();
    let v = round_trip(&roots);
    assert_eq!(v["schema"], "tandem.roots/1");
    assert_eq!(v["stable"], roots.stability.is_stable());
    // A report written before schema tags existed reads as version 1.
    let mut old = v.clone();
    old.as_object_mut().unwrap().remove("schema");
    let back: RootsReport = tandem_json::from_text(&old.to_string()).unwrap();
    assert_eq!(back, roots);
}
