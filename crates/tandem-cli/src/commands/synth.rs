//! `tandem synth`: synthetic records of a known plant.

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use tandem_ident::synth::{synthesize, to_csv, Signal, SynthSpec};
use tandem_ident::IdentError;

use super::write_file;
use crate::plant_args::PlantArgs;

/// Arguments of `tandem synth`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// Excitation: step, steps (8 random levels) or prbs.
    #[arg(long, default_value = "step")]
    signal: String,
    /// Record length [s].
    #[arg(long, default_value_t = 1.5, allow_negative_numbers = true)]
    duration: f64,
    /// Sample period [s].
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    sample_period: f64,
    /// Input amplitude [V] around --u0.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    amplitude: f64,
    /// Input operating point [V].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    u0: f64,
    /// Output offset [rad/s].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    y0: f64,
    /// Standard deviation of white Gaussian output noise [rad/s].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    noise: f64,
    /// Seed for noise, levels and jitter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sample-time jitter, fraction of the period in [0, 0.45] (non-uniform grids).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    jitter: f64,
    /// Time of the first input change [s] (default 10 % of the duration).
    #[arg(long, allow_negative_numbers = true)]
    step_time: Option<f64>,
    /// PRBS decision period [s], >= --sample-period (default 2 % of the duration).
    #[arg(long, allow_negative_numbers = true)]
    prbs_period: Option<f64>,
    /// Output CSV (columns time,input,output).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: &Args) -> Result<()> {
    let (name, plant) = a.plant.resolve()?;
    let spec = SynthSpec {
        plant,
        signal: a.signal.parse::<Signal>().map_err(flagged)?,
        duration: a.duration,
        sample_period: a.sample_period,
        amplitude: a.amplitude,
        u0: a.u0,
        y0: a.y0,
        noise: a.noise,
        seed: a.seed,
        jitter: a.jitter,
        step_time: a.step_time,
        prbs_period: a.prbs_period,
    };
    let d = synthesize(&spec).map_err(flagged)?;
    write_file(&a.out, &to_csv(&d))?;
    println!(
        "wrote {} samples ({} s, {} signal, noise std {} rad/s) of plant {name} (k = {}, h = {} s, T = {} s) to {}",
        d.len(),
        a.duration,
        a.signal,
        a.noise,
        plant.k(),
        plant.h(),
        plant.t(),
        a.out.display()
    );
    Ok(())
}

/// The library's structured errors, with this command's flag names.
fn flagged(e: IdentError) -> anyhow::Error {
    match &e {
        IdentError::SynthParam {
            field,
            value,
            accepted,
        } => {
            let flag = if *field == "T" {
                "T".to_string()
            } else {
                field.replace('_', "-")
            };
            anyhow!("--{flag} {value}: {accepted}")
        }
        IdentError::UnknownSignal { .. } => anyhow!(e).context("--signal"),
        _ => anyhow!(e).context("cannot synthesise"),
    }
}
