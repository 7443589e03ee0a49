//! `tandem region`: σ-stability regions in the (Kp, Ki) plane (the paper's Fig. 2).

use std::path::PathBuf;

use anyhow::{bail, Result};
use tandem_plant::Fopdt;
use tandem_report::line_plot_svg;
use tandem_request::{split_list, RegionRequest};
use tandem_tuning::pipeline::RegionReport;
use tandem_tuning::region::{stability_region_with, RegionOptions};
use tandem_tuning::StabilityRegion;

use super::write_file;
use crate::figures::region_plot;
use crate::plant_args::{self, DesignRequest, PlantArgs};
use crate::table::{num, render};

/// Arguments of `tandem region`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// Designs to mark (sigma, lambda, haalman, simc, amigo, fastest, manual, all; "none" for
    /// none).
    #[arg(long, default_value = "all")]
    methods: String,
    #[command(flatten)]
    rules: DesignRequest,
    #[command(flatten)]
    region: RegionRequest,
    /// Write the regions as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Regions for each level (`None` where empty).
pub fn regions(
    plant: &Fopdt,
    levels: &[f64],
    points: usize,
) -> Result<Vec<(f64, Option<StabilityRegion>)>> {
    let opts = RegionOptions {
        arc_points: points,
        ..RegionOptions::default()
    };
    levels
        .iter()
        .map(|&s| Ok((s, stability_region_with(plant, s, &opts)?)))
        .collect()
}

pub fn run(a: &Args) -> Result<()> {
    let (name, plant) = a.plant.resolve()?;
    let lv = a.region.levels(&plant)?;
    let methods = if a.methods == "none" {
        Vec::new()
    } else {
        plant_args::methods(&a.rules, &a.methods, 0.02, None)?
    };
    // One method named: its failure is the error; in a list, failures are left out.
    let single = split_list(&a.methods).len() == 1 && a.methods.trim() != "all";
    let report = RegionReport::new(&name, &plant, &lv, a.region.points, &methods, single)
        .map_err(super::explain)?;
    let marks: Vec<(&str, f64, f64)> = report
        .designs
        .iter()
        .map(|d| (d.method.name(), d.kp, d.ki))
        .collect();
    let found: Vec<StabilityRegion> = report.regions().cloned().collect();
    if let Some(path) = &a.svg {
        if found.is_empty() {
            let list: Vec<String> = lv.iter().map(|v| crate::table::sig(*v)).collect();
            bail!(
                "no region to draw: no PI controller achieves any of the decay levels [{}] 1/s",
                list.join(", ")
            );
        }
        let svg = line_plot_svg(&region_plot(
            &format!("Stability regions with decay levels, {name}"),
            &found,
            &marks,
        ))?;
        write_file(path, &svg)?;
    }
    if a.json {
        print!("{}", super::json_text(&report)?);
        return Ok(());
    }
    let star = report.sigma_star;
    let regs: Vec<(f64, Option<StabilityRegion>)> = report
        .levels
        .iter()
        .map(|l| (l.sigma, l.region.clone()))
        .collect();
    let rows: Vec<Vec<String>> = regs
        .iter()
        .map(|(s, r)| match r {
            Some(r) => {
                let (kp0, kp1) = r
                    .polygon
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q[0]), b.max(q[0])));
                let (ki0, ki1) = r
                    .polygon
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(a, b), q| (a.min(q[1]), b.max(q[1])));
                vec![
                    num(Some(*s), 3),
                    format!("{:.3e}", r.area),
                    format!("[{kp0:.4}, {kp1:.4}]"),
                    format!("[{ki0:.3}, {ki1:.3}]"),
                    format!("{:.3}", r.omega_range[1]),
                ]
            }
            None => vec![
                num(Some(*s), 3),
                "empty".into(),
                "-".into(),
                "-".into(),
                "-".into(),
            ],
        })
        .collect();
    println!(
        "plant {name}: sigma* = {} 1/s (PI-sigma optimum)\n",
        num(star, 4)
    );
    print!(
        "{}",
        render(
            &[
                "sigma [1/s]",
                "area",
                "Kp range",
                "Ki range",
                "arc end w [rad/s]"
            ],
            &rows
        )
    );
    if !marks.is_empty() {
        println!();
        for (m, kp, ki) in &marks {
            let inside: Vec<String> = found
                .iter()
                .filter(|r| r.contains(*kp, *ki))
                .map(|r| format!("{:.2}", r.sigma))
                .collect();
            println!(
                "{m:>8}: Kp = {kp:.4}, Ki = {ki:.3}  inside the levels sigma = [{}]",
                inside.join(", ")
            );
        }
    }
    if let Some(p) = &a.svg {
        println!("wrote svg: {}", p.display());
    }
    Ok(())
}
