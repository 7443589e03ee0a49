//! `tandem simulate` and `tandem scenario`: the formation cascade from a scenario file.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use tandem_report::HtmlReport;
use tandem_robot::cascade::{simulate, Outcome, Sample, Summary};
use tandem_robot::CascadeConfig;
use tandem_scenario::{Scenario, WheelDesign, DEFAULT_TOML};

use super::write_file;
use crate::formation_figures::{figures, Figure};
use crate::table::render;

/// Arguments of `tandem simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario file (TOML); without one, the built-in default (`tandem scenario` prints it).
    scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "tandem-out/formation")]
    out: PathBuf,
    /// Print the summary as JSON on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Override a scenario key, e.g. --set simulation.duration=20 --set robots.1.tuning=lambda
    /// (dotted path; arrays by index; the value in TOML syntax or a bare word). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

/// Arguments of `tandem scenario`.
#[derive(clap::Args, Debug)]
pub struct ScenarioArgs {
    /// Write the default scenario to this file instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Print (or write) the built-in default scenario.
pub fn run_scenario(a: &ScenarioArgs) -> Result<()> {
    match &a.out {
        Some(p) => {
            write_file(p, DEFAULT_TOML)?;
            println!("wrote the default scenario to {}", p.display());
        }
        None => print!("{DEFAULT_TOML}"),
    }
    Ok(())
}

/// A finished formation run, with its files' contents.
pub struct FormationRun {
    /// Where the scenario came from.
    pub source: String,
    /// The validated configuration.
    pub config: CascadeConfig,
    /// Each wheel's PI design.
    pub designs: Vec<WheelDesign>,
    /// Simulation result.
    pub outcome: Outcome,
    /// Wall time of the simulation alone \[s\].
    pub compute_s: f64,
    /// `summary.json`.
    pub summary_json: serde_json::Value,
    /// SVG figures.
    pub figures: Vec<Figure>,
}

/// Load, validate, simulate, draw. Nothing is written here, so a failure leaves no files.
pub fn run_formation(
    scenario: Option<&Path>,
    sets: &[String],
    progress: bool,
) -> Result<FormationRun> {
    let (mut source, text) = match scenario {
        Some(p) => (
            p.display().to_string(),
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?,
        ),
        None => ("built-in default".to_string(), DEFAULT_TOML.to_string()),
    };
    let scn = Scenario::parse_with_overrides(&text, sets).with_context(|| source.clone())?;
    if !sets.is_empty() {
        source = format!("{source} with --set {}", sets.join(" --set "));
    }
    run_loaded(source, &scn, progress, true)
}

/// [`run_formation`] for a scenario already in memory; `draw = false` skips the figures
/// (for a run that only feeds a comparison).
pub fn run_loaded(
    source: String,
    scn: &Scenario,
    progress: bool,
    draw: bool,
) -> Result<FormationRun> {
    let (config, designs) = scn.build().with_context(|| source.clone())?;
    let bar = (progress && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template("simulating {bar:30} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let start = Instant::now();
    let outcome = simulate(&config, |t| {
        if let Some(b) = &bar {
            b.set_position((1000.0 * t / config.duration) as u64);
            b.set_message(format!("t = {t:.1} s of {:.1} s", config.duration));
        }
    })
    .with_context(|| format!("simulation of {source}"))?;
    let compute_s = start.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let mut summary_json = serde_json::to_value(&outcome.summary)?;
    summary_json["scenario"] = json!(source);
    summary_json["inner_loop"] = json!(config.inner_loop);
    summary_json["duration_s"] = json!(config.duration);
    summary_json["step_s"] = json!(config.step);
    summary_json["control_period_s"] = json!(config.control_period);
    summary_json["compute_time_s"] = json!(compute_s);
    summary_json["robots"] = json!(config
        .robots
        .iter()
        .map(|r| r.name.clone())
        .collect::<Vec<_>>());
    summary_json["wheel_designs"] = json!(designs);
    let figures = if draw {
        figures(&config, &outcome)?
    } else {
        Vec::new()
    };
    Ok(FormationRun {
        source,
        config,
        designs,
        outcome,
        compute_s,
        summary_json,
        figures,
    })
}

/// Write the run's files into `dir`; returns their names.
pub fn write_formation(run: &FormationRun, dir: &Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    write_file(
        &dir.join("timeseries.csv"),
        &timeseries_csv(&run.outcome.samples)?,
    )?;
    names.push("timeseries.csv".to_string());
    write_file(
        &dir.join("summary.json"),
        &serde_json::to_string_pretty(&run.summary_json)?,
    )?;
    names.push("summary.json".to_string());
    for f in &run.figures {
        write_file(&dir.join(&f.file), &f.svg)?;
        names.push(f.file.clone());
    }
    write_file(&dir.join("report.html"), &report_html(run))?;
    names.push("report.html".to_string());
    Ok(names)
}

/// The columns of `timeseries.csv` (a contract: scripts read them by name).
pub fn timeseries_header() -> Vec<String> {
    let mut h: Vec<String> = [
        "t",
        "xc",
        "yc",
        "distance",
        "bearing",
        "xc_d",
        "yc_d",
        "distance_d",
        "bearing_d",
        "e_xc",
        "e_yc",
        "e_distance",
        "e_bearing",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    for i in 1..=2 {
        for c in [
            "x",
            "y",
            "phi",
            "v",
            "w",
            "wr_ref",
            "wl_ref",
            "wr",
            "wl",
            "ur",
            "ul",
            "saturated",
        ] {
            h.push(format!("{c}_{i}"));
        }
    }
    h
}

fn timeseries_csv(samples: &[Sample]) -> Result<String> {
    use std::fmt::Write;
    let mut s = timeseries_header().join(",");
    s.push('\n');
    for r in samples {
        let mut first = true;
        let mut put = |v: f64| {
            if !first {
                s.push(',');
            }
            first = false;
            let _ = write!(s, "{v}");
        };
        for v in [
            r.t,
            r.actual.xc,
            r.actual.yc,
            r.actual.distance,
            r.actual.bearing,
            r.desired.xc,
            r.desired.yc,
            r.desired.distance,
            r.desired.bearing,
            r.error[0],
            r.error[1],
            r.error[2],
            r.error[3],
        ] {
            put(v);
        }
        for b in &r.robots {
            for v in [
                b.x,
                b.y,
                b.phi,
                b.v,
                b.w,
                b.wr_ref,
                b.wl_ref,
                b.wr,
                b.wl,
                b.ur,
                b.ul,
                f64::from(u8::from(b.saturated)),
            ] {
                put(v);
            }
        }
        s.push('\n');
    }
    Ok(s)
}

/// One row per wheel: name, (design plant,) tuning, Kp, Ki, σ*.
fn design_rows(run: &FormationRun, with_plant: bool) -> Vec<Vec<String>> {
    run.designs
        .iter()
        .map(|d| {
            let mut r = vec![format!("{} {}", d.robot, d.wheel)];
            if with_plant {
                r.push(format!(
                    "k = {}, h = {} s, T = {} s",
                    d.plant.k, d.plant.h, d.plant.t
                ));
            }
            r.extend([
                d.method.to_string(),
                format!("{:.4}", d.kp),
                format!("{:.4}", d.ki),
                d.sigma_star.map_or("-".into(), |x| format!("{x:.3}")),
            ]);
            r
        })
        .collect()
}

fn inner_loop_words(l: tandem_robot::InnerLoop) -> &'static str {
    match l {
        tandem_robot::InnerLoop::Pi => "pi (digital PI on FOPDT wheels)",
        tandem_robot::InnerLoop::Ideal => "ideal (wheel speeds = references)",
    }
}

/// The readable summary printed by `simulate` and `demo`.
pub fn summary_text(run: &FormationRun) -> String {
    let s = &run.outcome.summary;
    let c = &run.config;
    let mut out = format!(
        "formation run ({}): {} s at step {} s, control period {} s, inner loop {}; {} steps in {:.3} s\n\n",
        run.source,
        c.duration,
        c.step,
        c.control_period,
        inner_loop_words(c.inner_loop),
        s.steps,
        run.compute_s
    );
    let drows = design_rows(run, false);
    out += &render(&["wheel", "tuning", "Kp", "Ki", "sigma* [1/s]"], &drows);
    out.push('\n');
    let e = &s.errors;
    let row = |name: &str, unit: &str, st: &tandem_robot::cascade::ErrorStats| {
        vec![
            name.to_string(),
            unit.to_string(),
            format!("{:.3e}", st.rms),
            format!("{:.3e}", st.max_abs),
            format!("{:.3e}", st.rms_after_settling),
            format!("{:.3e}", st.max_abs_after_settling),
        ]
    };
    let rows = vec![
        row("x_C", "m", &e.xc),
        row("y_C", "m", &e.yc),
        row("D", "m", &e.distance),
        row("Phi_C", "rad", &e.bearing),
    ];
    let settle = format!("RMS after {} s", s.settling_time_s);
    let settle_max = format!("max after {} s", s.settling_time_s);
    out += &render(
        &["error", "unit", "RMS", "max |e|", &settle, &settle_max],
        &rows,
    );
    out += &format!(
        "\nmin body distance {:.4} m at t = {:.2} s (collision below {:.3} m): {}\n",
        s.min_distance_m,
        s.min_distance_time_s,
        s.collision_distance_m,
        if s.collision {
            "COLLISION"
        } else {
            "no collision"
        }
    );
    out += &format!(
        "min point distance D {:.4} m; wheel voltage saturated {:.2} % of control periods, references scaled {:.2} %\n",
        s.min_point_distance_m,
        100.0 * s.saturation_fraction,
        100.0 * s.reference_scaled_fraction
    );
    for ch in &s.checks {
        out += &format!(
            "  [{}] {}: {:.4e} (limit {:.4e})\n",
            if ch.pass { "pass" } else { "FAIL" },
            ch.name,
            ch.value,
            ch.limit
        );
    }
    out += &format!("verdict: {}\n", s.verdict.to_uppercase());
    out
}

/// The run's tables, verdict and figures in a report; `ideal`, when given, adds a column with
/// the same run on ideal wheels; figure links get `prefix`.
pub fn html_section(
    html: &mut HtmlReport,
    run: &FormationRun,
    ideal: Option<&FormationRun>,
    prefix: &str,
) {
    let s = &run.outcome.summary;
    let designs = design_rows(run, true);
    html.table(
        &[
            "wheel",
            "design plant",
            "tuning",
            "Kp",
            "Ki",
            "sigma* [1/s]",
        ],
        &designs,
    );
    let pick = |o: &Summary| {
        [
            ("x_C [m]", o.errors.xc),
            ("y_C [m]", o.errors.yc),
            ("D [m]", o.errors.distance),
            ("Phi_C [rad]", o.errors.bearing),
        ]
    };
    let ideal_rows = ideal.map(|i| pick(&i.outcome.summary));
    let rows: Vec<Vec<String>> = pick(s)
        .iter()
        .enumerate()
        .map(|(k, (n, p))| {
            let mut r = vec![
                (*n).to_string(),
                format!("{:.3e}", p.rms),
                format!("{:.3e}", p.max_abs),
                format!("{:.3e}", p.rms_after_settling),
                format!("{:.3e}", p.max_abs_after_settling),
            ];
            if let Some(ir) = &ideal_rows {
                r.push(format!("{:.3e}", ir[k].1.max_abs_after_settling));
            }
            r
        })
        .collect();
    let rms_after = format!("RMS after {} s", s.settling_time_s);
    let after = format!("max |e| after {} s", s.settling_time_s);
    let after_ideal = format!("ideal wheels: max |e| after {} s", s.settling_time_s);
    let mut header = vec![
        "error",
        "RMS",
        "max |e|",
        rms_after.as_str(),
        after.as_str(),
    ];
    if ideal.is_some() {
        header.push(after_ideal.as_str());
    }
    html.table(&header, &rows);
    html.paragraph(&format!(
        "Verdict: {}. Minimum distance between the robot bodies {:.3} m (collision below {:.3} m); \
         wheel voltages saturated in {:.2} % of the control periods, references scaled in {:.2} %.",
        s.verdict.to_uppercase(),
        s.min_distance_m,
        s.collision_distance_m,
        100.0 * s.saturation_fraction,
        100.0 * s.reference_scaled_fraction
    ));
    let checks: Vec<Vec<String>> = s
        .checks
        .iter()
        .map(|c| {
            vec![
                c.name.clone(),
                format!("{:.4e}", c.value),
                format!("{:.4e}", c.limit),
                if c.pass { "pass" } else { "FAIL" }.to_string(),
            ]
        })
        .collect();
    html.table(&["check", "value", "limit", "result"], &checks);
    for f in &run.figures {
        html.figure(&f.svg, &f.caption, Some(&format!("{prefix}{}", f.file)));
    }
}

/// `report.html` of a `simulate` run: what was run, then [`html_section`].
fn report_html(run: &FormationRun) -> String {
    let c = &run.config;
    let mut html = HtmlReport::new("tandem simulate: two-robot formation");
    html.paragraph(&format!(
        "Scenario: {}. {} s at a {} s step, control period {} s, inner loop {}, formation \
         gains K = diag({:?}) 1/s; robots {} and {}. Simulated in {:.3} s. Units: m, s, rad, \
         rad/s, V.",
        run.source,
        c.duration,
        c.step,
        c.control_period,
        inner_loop_words(c.inner_loop),
        c.gains.diagonal(),
        c.robots[0].name,
        c.robots[1].name,
        run.compute_s
    ));
    html_section(&mut html, run, None, "");
    html.render()
}

/// `tandem simulate`.
pub fn run(a: &Args) -> Result<()> {
    let run = run_formation(a.scenario.as_deref(), &a.sets, true)?;
    let names = write_formation(&run, &a.out)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&run.summary_json)?);
    } else {
        print!("{}", summary_text(&run));
        println!(
            "wrote {} files to {}: {}",
            names.len(),
            a.out.display(),
            names.join(", ")
        );
    }
    Ok(())
}
