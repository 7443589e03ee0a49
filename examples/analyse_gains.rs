//! Analyse PI gains you picked yourself on a plant: closed-loop roots, stability region
//! position, step metrics and margins, all exact in the delay.
use std::error::Error;

use tandem_pi::PiGains;
use tandem_plant::Fopdt;
use tandem_tuning::analysis::{analyse_gains, AnalysisOptions, PlantContext};
use tandem_tuning::rules::MethodName;

fn main() -> Result<(), Box<dyn Error>> {
    let plant = Fopdt::new(1.1257, 0.0954, 0.0333)?; // the paper's left wheel, eq. (3)
    let gains = PiGains::new(0.1, 2.0)?; // Kp [V/(rad/s)], Ki [V/rad]
    let ctx = PlantContext::new(&plant);
    let a = analyse_gains(
        &ctx,
        &gains,
        MethodName::Manual,
        &AnalysisOptions::default(),
    )?;
    let r = &a.report;
    let num = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    println!(
        "stable: {}, spectral abscissa {} 1/s",
        r.stable,
        num(r.spectral_abscissa)
    );
    if let Some(s) = r.step {
        println!(
            "step: overshoot {:.2} %, settling {} s",
            s.overshoot_pct,
            num(s.settling_time_s)
        );
    }
    println!(
        "margins: GM {}, PM {} deg, Ms {:.3}",
        num(r.margins.gain_margin),
        num(r.margins.phase_margin_deg),
        r.margins.ms
    );
    assert!(r.stable);
    // The whole report is serialisable, as `tandem tune --method manual --json` prints it.
    let json = serde_json::to_value(r)?;
    println!("JSON keys: {:?}", json.as_object().map(|o| o.len()));
    Ok(())
}
