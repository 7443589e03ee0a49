//! `tandem simulate` and `tandem scenario`: parse, call [`tandem_run`], print.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use tandem_run::monte_carlo::MonteCarloReport;
use tandem_run::{design_rows, inner_loop_words, OutputDir, RunReport};
use tandem_scenario::{Scenario, ValidScenario, DEFAULT_TOML};

use super::write_file;
use crate::table::render;

/// Arguments of `tandem simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario file (TOML); without one, the built-in default (`tandem scenario` prints it).
    scenario: Option<PathBuf>,
    /// Output directory, replaced atomically (a new, empty or earlier tandem output directory).
    #[arg(long, default_value = "tandem-out/formation")]
    out: PathBuf,
    /// Print the summary as JSON on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Override a scenario key, e.g. --set simulation.duration=20 --set robots.1.tuning=lambda
    /// (dotted path; arrays by index; the value in TOML syntax or a bare word). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Also run N perturbed copies (each wheel's simulated plant drawn from --uncertainty)
    /// and write monte_carlo.json and monte_carlo.svg.
    #[arg(long = "monte-carlo", value_name = "N")]
    monte_carlo: Option<usize>,
    /// How --monte-carlo draws the plants: a box, e.g. k=10%,h=20%,T=20% (uniform, relative to
    /// each actuator's design plant; h=0.07:0.1 is an absolute range); or, with --from
    /// ident.json, `cov` (a Gaussian with the identification's relative covariance) or `ci95`
    /// (the box of its 95 % intervals, as ratios to the estimate).
    #[arg(long, requires = "monte_carlo", allow_hyphen_values = true)]
    uncertainty: Option<String>,
    /// An identification (`tandem identify --json` output) for --uncertainty cov or ci95.
    #[arg(long, value_name = "IDENT_JSON", requires = "monte_carlo")]
    from: Option<PathBuf>,
    /// Seed of the Monte Carlo draws.
    #[arg(long, default_value_t = 1, requires = "monte_carlo")]
    seed: u64,
    /// Run a --monte-carlo study above the budget of 2e9 robot-steps (runs x robots x
    /// integration steps; about 75 s for the default pair on 2 cores).
    #[arg(long, requires = "monte_carlo")]
    force: bool,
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

/// Read, override and validate a scenario (the built-in default when `scenario` is `None`);
/// returns its description and the validated scenario.
pub fn load(scenario: Option<&Path>, sets: &[String]) -> Result<(String, ValidScenario)> {
    let (mut source, text) = match scenario {
        Some(p) => (
            p.display().to_string(),
            tandem_run::read_scenario(p).with_context(|| p.display().to_string())?,
        ),
        None => ("built-in default".to_string(), DEFAULT_TOML.to_string()),
    };
    let valid = Scenario::parse_with_overrides(&text, sets)
        .and_then(|s| s.validate())
        .with_context(|| source.clone())?;
    if !sets.is_empty() {
        source = format!("{source} with --set {}", sets.join(" --set "));
    }
    Ok((source, valid))
}

/// A progress bar on a terminal's stderr, updated with the simulated time.
pub fn progress(duration: f64) -> (Option<ProgressBar>, impl Fn(Option<&ProgressBar>, f64)) {
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template("simulating {bar:30} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let update = move |b: Option<&ProgressBar>, t: f64| {
        if let Some(b) = b {
            b.set_position((1000.0 * t / duration) as u64);
            b.set_message(format!("t = {t:.1} s of {duration:.1} s"));
        }
    };
    (bar, update)
}

/// The readable summary printed by `simulate` and `demo`: the pair's tables, or the
/// N-robot laws'.
pub fn summary_text(r: &RunReport) -> String {
    let s = &r.summary;
    let Some(pair) = s.pair() else {
        return fleet_text(r);
    };
    let mut out = format!(
        "formation run ({}): {} s at step {} s, control period {} s, inner loop {}; {} steps in {:.3} s (rows written in {:.3} s more)\n\n",
        r.scenario,
        r.duration_s,
        r.step_s,
        r.control_period_s,
        inner_loop_words(r.inner_loop),
        s.steps,
        r.compute_time_s,
        r.sink_time_s
    );
    out += &render(
        &["wheel", "tuning", "Kp", "Ki", "sigma* [1/s]"],
        &design_rows(r, false),
    );
    out.push('\n');
    let e = &pair.errors;
    let row = |name: &str, unit: &str, st: &tandem_robot::engine::ErrorStats| {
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
        pair.collision_distance_m,
        if s.collision {
            "COLLISION"
        } else {
            "no collision"
        }
    );
    out += &format!(
        "min point distance D {:.4} m; wheel voltage saturated {:.2} % of control periods, references scaled {:.2} %\n",
        pair.min_point_distance_m,
        100.0 * s.saturation_fraction,
        100.0 * s.reference_scaled_fraction
    );
    out += &verdict_text(&s.checks, s.verdict);
    out
}

/// Each check with its value and limit, then the verdict (both kinds of run).
fn verdict_text(
    checks: &[tandem_robot::engine::Check],
    verdict: tandem_robot::engine::Verdict,
) -> String {
    let mut out = String::new();
    for ch in checks {
        out += &format!(
            "  [{}] {}: {:.4e} (limit {:.4e})\n",
            if ch.pass { "pass" } else { "FAIL" },
            ch.name,
            ch.value,
            ch.limit
        );
    }
    out + &format!("verdict: {}\n", verdict.name().to_uppercase())
}

/// The readable summary of a Monte Carlo study.
pub fn monte_carlo_text(m: &MonteCarloReport) -> String {
    let row = |name: &str, p: &tandem_run::monte_carlo::Percentiles| {
        vec![
            name.to_string(),
            format!("{:.3e}", p.p50),
            format!("{:.3e}", p.p95),
            format!("{:.3e}", p.max),
        ]
    };
    let mut out = format!(
        "\nmonte carlo: {} runs, seed {}, plants {}; pass rate {:.1} %, collisions {:.1} %, closest approach {:.4} m; {:.2} s\n",
        m.runs,
        m.seed,
        m.distribution.describe(),
        100.0 * m.pass_rate,
        100.0 * m.collision_rate,
        m.closest_m,
        m.compute_time_s
    );
    out += &render(
        &["after settling", "p50", "p95", "max"],
        &tandem_run::monte_carlo::metric_rows(m)
            .iter()
            .map(|(name, p)| row(name, p))
            .collect::<Vec<_>>(),
    );
    out
}

/// The readable summary of an N-robot run.
fn fleet_text(r: &RunReport) -> String {
    let s = &r.summary;
    let mut out = format!(
        "{} formation of {} robots, {} law ({}): {} s at step {} s, control period {} s, inner loop {}, safety filter {}; {} steps in {:.3} s (rows written in {:.3} s more)\n\n",
        s.formation,
        s.robots.len(),
        s.law.name(),
        r.scenario,
        r.duration_s,
        r.step_s,
        r.control_period_s,
        inner_loop_words(r.inner_loop),
        tandem_run::safety_words(s),
        s.steps,
        r.compute_time_s,
        r.sink_time_s
    );
    let rows = tandem_run::robot_rows(s, "");
    let after = format!("max after {} s", s.settling_time_s);
    out += &render(
        &[
            "robot",
            "kind",
            "RMS |P-P_d| [m]",
            "max [m]",
            &after,
            "limits [%]",
            "filter [%]",
            "stalled",
        ],
        &rows,
    );
    out += &format!(
        "\nclosest bodies {} and {}: {:.4} m apart at t = {:.2} s, clearance {:.4} m: {}\n",
        s.closest_pair[0],
        s.closest_pair[1],
        s.min_distance_m,
        s.min_distance_time_s,
        s.min_clearance_m,
        if s.collision {
            "COLLISION"
        } else {
            "no collision"
        }
    );
    out += &format!(
        "safety filter active {:.2} % of control periods (largest correction {:.3e} m/s); voltage or steering limited {:.2} %, references scaled {:.2} %\n",
        100.0 * s.safety_active_fraction,
        s.safety_max_correction_mps,
        100.0 * s.saturation_fraction,
        100.0 * s.reference_scaled_fraction
    );
    if let Some(f) = &s.safety {
        out += &format!(
            "safety QP per period: {} inactive, {} solved, {} unconverged, {} infeasible (at most {} sweeps, {} barrier rows)\n",
            f.qp.inactive, f.qp.solved, f.qp.unconverged, f.qp.infeasible, f.max_sweeps, f.max_barrier_rows
        );
    }
    if !s.stall.stalled.is_empty() {
        out += &format!(
            "stalled (held by the filter without progress for {} s): {}\n",
            s.stall.stall_time_s,
            s.stall.stalled.join(", ")
        );
    }
    out += &verdict_text(&s.checks, s.verdict);
    out
}

/// The Monte Carlo study of `simulate --monte-carlo`, before anything is written.
fn monte_carlo(a: &Args, n: usize) -> Result<MonteCarloReport> {
    let spec = a.uncertainty.as_deref().context(
        "--monte-carlo needs --uncertainty, e.g. --uncertainty k=10%,h=20%,T=20% (or cov or ci95 \
         with --from ident.json)",
    )?;
    if a.from.is_some() && !matches!(spec.trim(), "ci95" | "cov") {
        bail!("--from is used only with --uncertainty cov or ci95");
    }
    let spread = crate::plant_args::uncertainty(spec.trim(), a.from.as_deref())?;
    let text = match &a.scenario {
        Some(p) => tandem_run::read_scenario(p).with_context(|| p.display().to_string())?,
        None => DEFAULT_TOML.to_string(),
    };
    let scn = Scenario::parse_with_overrides(&text, &a.sets)?;
    tandem_run::monte_carlo::check_runs(n).context("--monte-carlo")?;
    let cost = tandem_run::monte_carlo::study_cost(&scn.validate()?, n);
    let budget = tandem_run::monte_carlo::BUDGET_ROBOT_STEPS;
    if cost > budget && !a.force {
        bail!(
            "--monte-carlo {n}: {n} runs x {} robot-steps = {cost:.2e} robot-steps, above the \
             budget of {budget:.0e} (about 75 s for the default pair on 2 cores); pass --force to \
             run it anyway, or use fewer runs",
            tandem_run::monte_carlo::study_cost(&scn.validate()?, 1)
        );
    }
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new(n as u64);
        b.set_style(
            ProgressStyle::with_template("monte carlo {bar:30} {pos}/{len} runs")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let r = tandem_run::monte_carlo::monte_carlo(&scn, n, a.seed, spread, |done| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
    })
    .context("--monte-carlo")?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(r)
}

/// `tandem simulate`.
pub fn run(a: &Args) -> Result<()> {
    let (source, valid) = load(a.scenario.as_deref(), &a.sets)?;
    let mc = a.monte_carlo.map(|n| monte_carlo(a, n)).transpose()?;
    let _staging = crate::interrupt::Staging::begin();
    let out = OutputDir::begin(&a.out)?;
    let (bar, update) = progress(valid.duration());
    let written = tandem_run::write_run_until(
        &valid,
        &source,
        out.path(),
        true,
        |t| {
            update(bar.as_ref(), t);
        },
        crate::interrupt::flag(),
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    crate::interrupt::check(&a.out)?;
    let written = written.with_context(|| format!("simulation of {source}"))?;
    let mut written = written;
    if let Some(mc) = &mc {
        let svg = tandem_run::monte_carlo::histogram_svg(mc)?;
        let dir = out.path();
        write_file(&dir.join("monte_carlo.json"), &super::json_text(mc)?)?;
        write_file(&dir.join("monte_carlo.svg"), &svg)?;
        let html = tandem_run::report_html_with(&written.report, &written.figures, |h| {
            tandem_run::monte_carlo::html_section(h, mc, &svg)
        });
        write_file(&dir.join("report.html"), &html)?;
        written.files.push("monte_carlo.json".into());
        written.files.push("monte_carlo.svg".into());
    }
    crate::interrupt::check(&a.out)?;
    out.commit()?;
    if a.json {
        print!("{}", super::json_text(&written.report)?);
    } else {
        print!("{}", summary_text(&written.report));
        if let Some(m) = &mc {
            print!("{}", monte_carlo_text(m));
        }
        println!(
            "wrote {} files to {}: {}",
            written.files.len(),
            a.out.display(),
            written.files.join(", ")
        );
    }
    Ok(())
}
