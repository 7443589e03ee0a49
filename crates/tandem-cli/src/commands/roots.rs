//! `tandem roots`: rightmost closed-loop roots for given gains.

use anyhow::{bail, Result};
use tandem_pi::PiGains;
use tandem_spectrum::Verification;
use tandem_tuning::closed_loop::Stability;
use tandem_tuning::pipeline::RootsReport;

use crate::plant_args::PlantArgs;
use crate::table::{fixed_or_sci, render, sig};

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
    let report = RootsReport::new(&name, &plant, &gains, a.re_min)?;
    if a.json {
        print!("{}", super::json_text(&report)?);
        return Ok(());
    }
    let (sp, stability) = (&report.spectrum, &report.stability);
    println!(
        "Delta(s) = {} s^2 + s + {} e^(-{} s) ({} s + {}), roots with Re s > {}\n",
        sig(plant.t()),
        sig(plant.k()),
        sig(plant.h()),
        sig(a.kp),
        sig(a.ki),
        fixed_or_sci(sp.re_min, 4)
    );
    let rows: Vec<Vec<String>> = sp
        .roots
        .iter()
        .map(|r| {
            vec![
                fixed_or_sci(r.re, 8),
                fixed_or_sci(r.im, 8),
                r.multiplicity.to_string(),
                format!("{:.1e}", r.residual),
            ]
        })
        .collect();
    print!(
        "{}",
        render(&["Re s [1/s]", "Im s [rad/s]", "mult.", "residual"], &rows)
    );
    let fx = |v: f64| fixed_or_sci(v, 6);
    println!(
        "\n{}",
        match stability {
            Stability::Stable { decay_rate } => format!(
                "spectral abscissa {} 1/s: stable, decay rate {} 1/s",
                fx(-decay_rate),
                fx(*decay_rate)
            ),
            Stability::StableBeyond { re_min } => format!(
                "no root right of Re s = {}: stable, decay rate above {} 1/s",
                fx(*re_min),
                fx(-re_min)
            ),
            Stability::Marginal { re, im } => format!(
                "MARGINAL: a root on the imaginary axis at {} {} {}i{}; not asymptotically \
                 stable, outside the sigma=0 stability region",
                fx(*re),
                if *im < 0.0 { "-" } else { "+" },
                fx(im.abs()),
                if a.ki == 0.0 {
                    " (Ki = 0 makes Delta(0) = k Ki = 0: s = 0 is a root, no integral action)"
                } else {
                    ""
                }
            ),
            Stability::Unstable { spectral_abscissa } =>
                format!("spectral abscissa {} 1/s: UNSTABLE", fx(*spectral_abscissa)),
            Stability::Unverifiable { reason } => format!("UNVERIFIABLE: {reason}"),
        }
    );
    match sp.verification {
        Verification::ArgumentPrinciple { count } => {
            println!("complete: the argument principle counts {count} roots in the region ({} Chebyshev nodes)", sp.nodes)
        }
        Verification::Polynomial => println!("complete: delay-free, all polynomial roots"),
        Verification::Unverified { found, counted } => println!(
            "warning: found {found} roots but the argument principle {}; the list may be incomplete",
            match counted {
                Some(c) => format!("counted {c}"),
                None => "count could not be made".to_string(),
            }
        ),
    }
    Ok(())
}
