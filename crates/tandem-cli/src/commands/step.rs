//! `tandem step`: responses of several designs compared (the paper's Fig. 5).

use std::path::PathBuf;

use anyhow::Result;
use serde_json::json;
use tandem_report::line_plot_svg;
use tandem_tuning::analysis::PlantContext;

use super::{analyse_methods, responses_csv, write_file};
use crate::figures::{disturbance_plot, step_plot};
use crate::plant_args::{PlantArgs, RuleArgs, SimArgs};

/// Arguments of `tandem step`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// Comma-separated methods (sigma, lambda, haalman, simc, amigo, manual, all).
    #[arg(long, default_value = "all")]
    methods: String,
    #[command(flatten)]
    rules: RuleArgs,
    #[command(flatten)]
    sim: SimArgs,
    /// Write the reference-step comparison as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Write the load-disturbance comparison as SVG.
    #[arg(long)]
    disturbance_svg: Option<PathBuf>,
    /// Write all responses as CSV (t, r, y_<m>, u_<m>, ..., yd_<m>, ud_<m>, ...).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Keep one CSV row per this many seconds (default: every simulated sample).
    #[arg(long, allow_negative_numbers = true)]
    csv_period: Option<f64>,
    /// Print the metrics as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(a: &Args) -> Result<()> {
    let (name, plant) = a.plant.resolve()?;
    let methods = a.rules.methods(&a.methods)?;
    let opts = a.sim.options()?;
    let ctx = PlantContext::new(&plant);
    let (analyses, skipped) = analyse_methods(&ctx, &methods, &opts)?;
    if let Some(path) = &a.svg {
        let svg = line_plot_svg(&step_plot(
            &format!("Unit reference step, {name}"),
            &analyses,
        ))?;
        write_file(path, &svg)?;
    }
    if let Some(path) = &a.disturbance_svg {
        let svg = line_plot_svg(&disturbance_plot(
            &format!("Unit load disturbance, {name}"),
            &analyses,
        ))?;
        write_file(path, &svg)?;
    }
    if let Some(path) = &a.csv {
        write_file(path, &responses_csv(&analyses, a.csv_period)?)?;
    }
    if a.json {
        let rows: Vec<_> = analyses
            .iter()
            .map(|x| {
                json!({"method": x.report.method, "kp": x.report.kp, "ki": x.report.ki,
                           "step": x.report.step, "disturbance": x.report.disturbance})
            })
            .collect();
        let v = json!({"plant": {"name": name, "k": plant.k(), "h": plant.h(), "T": plant.t()},
                       "responses": rows, "skipped": skipped});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", super::tune::design_table(&analyses));
        for s in &skipped {
            println!("{}: skipped: {}", s.method, s.reason);
        }
        for (label, p) in [
            ("svg", &a.svg),
            ("disturbance svg", &a.disturbance_svg),
            ("csv", &a.csv),
        ] {
            if let Some(p) = p {
                println!("wrote {label}: {}", p.display());
            }
        }
    }
    Ok(())
}
