//! `tandem step`: responses of several designs compared (the paper's Fig. 5).

use std::path::PathBuf;

use anyhow::Result;
use tandem_report::line_plot_svg;
use tandem_tuning::analysis::PlantContext;

use super::{responses_csv, write_file};
use crate::figures::{disturbance_plot, step_plot};
use crate::plant_args::{self, AnalysisRequest, DesignRequest, PlantArgs};

/// Arguments of `tandem step`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// Comma-separated methods (sigma, lambda, haalman, simc, amigo, fastest, manual, all).
    #[arg(long, default_value = "all")]
    methods: String,
    #[command(flatten)]
    rules: DesignRequest,
    #[command(flatten)]
    sim: AnalysisRequest,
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
    let record = a.svg.is_some() || a.disturbance_svg.is_some() || a.csv.is_some();
    let plant_args::Resolved {
        name,
        plant,
        opts,
        pbox,
        methods,
    } = plant_args::resolve_design(&a.plant, &a.rules, &a.sim, &a.methods, record)?;
    if let Some(p) = a.csv_period {
        if !(p.is_finite() && p > 0.0) {
            anyhow::bail!(
                "--csv-period must be a finite number of seconds > 0, got {}",
                tandem_json::Num(p)
            );
        }
    }
    let ctx = PlantContext::new(&plant);
    let m = tandem_tuning::pipeline::analyse_methods(&ctx, &methods, &opts, pbox.as_ref())
        .map_err(super::explain)?;
    let (analyses, skipped) = (&m.analyses, &m.skipped);
    // Everything is computed before anything is written.
    let mut files: Vec<(&PathBuf, String)> = Vec::new();
    if let Some(path) = &a.svg {
        let svg = line_plot_svg(&step_plot(
            &format!("Unit reference step, {name}"),
            analyses,
        ))?;
        files.push((path, svg));
    }
    if let Some(path) = &a.disturbance_svg {
        let svg = line_plot_svg(&disturbance_plot(
            &format!("Unit load disturbance, {name}"),
            analyses,
        ))?;
        files.push((path, svg));
    }
    if let Some(path) = &a.csv {
        files.push((path, responses_csv(analyses, a.csv_period)?));
    }
    for (path, text) in &files {
        write_file(path, text)?;
    }
    if a.json {
        let report = tandem_tuning::pipeline::StepReport::new(&name, &plant, &m);
        print!("{}", super::json_text(&report)?);
    } else {
        print!("{}", super::tune::design_table(analyses));
        if analyses.iter().any(|x| x.report.robust.is_some()) {
            println!();
            print!("{}", super::tune::robust_table(analyses));
        }
        for s in skipped {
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
