//! `tandem region`: σ-stability regions in the (Kp, Ki) plane (the paper's Fig. 2).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use tandem_plant::Fopdt;
use tandem_report::line_plot_svg;
use tandem_tuning::pipeline::{default_region_levels, RegionReport, REGION_POINTS};
use tandem_tuning::region::{stability_region_with, RegionOptions};
use tandem_tuning::StabilityRegion;

use super::write_file;
use crate::figures::region_plot;
use crate::plant_args::{PlantArgs, RuleArgs};
use crate::table::{num, render};

/// Arguments of `tandem region`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    plant: PlantArgs,
    /// Comma-separated decay levels σ >= 0 [1/s]; default 0, 25, 50, 75 and 95 % of σ*.
    #[arg(long, allow_hyphen_values = true)]
    sigma: Option<String>,
    /// Designs to mark (sigma, lambda, haalman, simc, amigo, fastest, manual, all; "none" for
    /// none).
    #[arg(long, default_value = "all")]
    methods: String,
    #[command(flatten)]
    rules: RuleArgs,
    /// Points on each boundary arc, 8 to 100000.
    #[arg(long, default_value_t = 240)]
    points: usize,
    /// Write the regions as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Largest `--points` (each level then holds at most 1.6 MB of polygon).
pub const MAX_POINTS: usize = *REGION_POINTS.end();

/// Parse `--sigma`, or the default levels relative to σ*.
pub fn levels(spec: Option<&str>, plant: &Fopdt) -> Result<Vec<f64>> {
    match spec {
        Some(s) => s
            .split(',')
            .map(|x| {
                let v: f64 = x
                    .trim()
                    .parse()
                    .with_context(|| format!("--sigma: '{x}' is not a number"))?;
                if !(v.is_finite() && v >= 0.0) {
                    bail!(
                        "--sigma: decay levels must be finite and >= 0 (1/s), got {}",
                        tandem_json::Num(v)
                    );
                }
                Ok(v)
            })
            .collect(),
        None => Ok(default_region_levels(plant)),
    }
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
    if !REGION_POINTS.contains(&a.points) {
        bail!(
            "--points must be in 8..={MAX_POINTS} (memory bound), got {}",
            a.points
        );
    }
    let lv = levels(a.sigma.as_deref(), &plant)?;
    let methods = if a.methods == "none" {
        Vec::new()
    } else {
        a.rules.methods_for(&a.methods, 0.02, None)?
    };
    // One method named: its failure is the error; in a list, failures are left out.
    let single = a
        .methods
        .split(',')
        .filter(|x| !x.trim().is_empty())
        .count()
        == 1
        && a.methods.trim() != "all";
    let report = RegionReport::new(&name, &plant, &lv, a.points, &methods, single)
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
