//! Identify a FOPDT wheel plant from a measured CSV, then tune a PI for it.
//!
//! The CSV here is written by the example itself from the analytic step response of a known
//! plant (`y = y0 + k (1 - e^{-(t-h)/T})` after the dead time, plus a deterministic ripple
//! standing in for noise), so the program runs anywhere; point `path` at your own log with
//! columns `time,input,output` (s, V, rad/s) instead.
use std::error::Error;
use std::fmt::Write as _;

use tandem_ident::{identify, Columns, Dataset, IdentOptions};
use tandem_tuning::analysis::{analyse, AnalysisOptions, PlantContext};
use tandem_tuning::Method;

fn main() -> Result<(), Box<dyn Error>> {
    let (k, h, t_const) = (1.0646, 0.084, 0.056); // the paper's right wheel, eq. (3)
    let mut csv = String::from("time,input,output\n");
    for i in 0..=1500 {
        let t = f64::from(i) * 1e-3;
        let u = if t >= 0.1 { 4.0 } else { 1.0 }; // a 3 V step at 0.1 s from 1 V
        let lag = t - 0.1 - h;
        let y = 1.0646
            + if lag > 0.0 {
                3.0 * k * (1.0 - (-lag / t_const).exp())
            } else {
                0.0
            };
        let ripple = 0.01 * (37.0 * t).sin() * (11.0 * t).cos();
        writeln!(csv, "{t},{u},{}", y + ripple)?;
    }
    let path = std::env::temp_dir().join(format!("tandem-example-{}.csv", std::process::id()));
    std::fs::write(&path, csv)?;

    let data = Dataset::from_csv(&path, &Columns::default())?;
    let id = identify(&data, &IdentOptions::default(), |_, _| {})?;
    std::fs::remove_file(&path)?;
    let p = id.plant;
    println!(
        "identified k = {:.4} (rad/s)/V, h = {:.4} s, T = {:.4} s, fit {:.2} %",
        p.k(),
        p.h(),
        p.t(),
        id.fit_percent
    );
    assert!((p.k() / k - 1.0).abs() < 0.02 && (p.h() - h).abs() < 0.003);

    let ctx = PlantContext::new(&p);
    let design = analyse(&ctx, &Method::Sigma, &AnalysisOptions::default())?;
    let r = &design.report;
    println!(
        "PI-sigma: Kp = {:.4} V/(rad/s), Ki = {:.3} V/rad, overshoot {:.2} %",
        r.kp,
        r.ki,
        r.step.map_or(f64::NAN, |s| s.overshoot_pct)
    );
    // Everything is serialisable: this is what `tandem identify --json` prints.
    println!("{}", serde_json::to_string(&id.plant)?);
    Ok(())
}
