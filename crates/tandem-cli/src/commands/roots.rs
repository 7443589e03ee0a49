//! `tandem roots`: rightmost closed-loop roots for given gains.

use anyhow::{bail, Result};
use serde_json::json;
use tandem_pi::PiGains;
use tandem_spectrum::Verification;
use tandem_tuning::closed_loop::closed_loop_spectrum;

use crate::plant_args::PlantArgs;
use crate::table::render;

/// Arguments of `tandem roots`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// Proportional gain Kp [V/(rad/s)].
    #[arg(long, allow_negative_numbers = true)]
    kp: f64,
    /// Integral gain Ki [V/rad].
    #[arg(long, allow_negative_numbers = true)]
    ki: f64,
    /// List every root with Re s > RE_MIN [1/s] (default -2/h).
    #[arg(long, allow_negative_numbers = true)]
    re_min: Option<f64>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(a: &Args) -> Result<()> {
    let (name, plant) = a.plant.resolve()?;
    let gains = PiGains::new(a.kp, a.ki)?;
    if let Some(r) = a.re_min {
        if !r.is_finite() {
            bail!("--re-min must be a finite number (1/s), got {r}");
        }
    }
    let sp = closed_loop_spectrum(&plant, &gains, a.re_min)?;
    if a.json {
        let v = json!({"plant": {"name": name, "k": plant.k(), "h": plant.h(), "T": plant.t()},
                       "kp": a.kp, "ki": a.ki,
                       "stable": sp.spectral_abscissa.is_some_and(|s| s < 0.0),
                       "spectrum": sp});
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "Delta(s) = {} s^2 + s + {} e^(-{} s) ({} s + {}), roots with Re s > {:.4}\n",
        plant.t(),
        plant.k(),
        plant.h(),
        a.kp,
        a.ki,
        sp.re_min
    );
    let rows: Vec<Vec<String>> = sp
        .roots
        .iter()
        .map(|r| {
            vec![
                format!("{:.8}", r.re),
                format!("{:.8}", r.im),
                r.multiplicity.to_string(),
                format!("{:.1e}", r.residual),
            ]
        })
        .collect();
    print!(
        "{}",
        render(&["Re s [1/s]", "Im s [rad/s]", "mult.", "residual"], &rows)
    );
    match sp.spectral_abscissa {
        Some(s) => println!(
            "\nspectral abscissa {s:.8} 1/s: {}",
            if s < 0.0 {
                format!("stable, decay rate {:.6} 1/s", -s)
            } else {
                "UNSTABLE".to_string()
            }
        ),
        None => println!("\nno root right of Re s = {:.4}", sp.re_min),
    }
    match sp.verification {
        Verification::ArgumentPrinciple { count } => {
            println!("complete: the argument principle counts {count} roots in the region ({} Chebyshev nodes)", sp.nodes)
        }
        Verification::Polynomial => println!("complete: delay-free, all polynomial roots"),
        Verification::Unverified { found, counted } => println!(
            "warning: found {found} roots but the argument principle counted {counted:?}; the list may be incomplete"
        ),
    }
    Ok(())
}
