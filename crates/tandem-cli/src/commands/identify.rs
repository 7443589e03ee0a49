//! `tandem identify`: FOPDT models from measured data.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{anyhow, bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use tandem_bag::{Limits, SeriesSpec, TimeSource};
use tandem_ident::experiment::{ExperimentRecord, BAG_DIR, EXPERIMENT_JSON};
use tandem_ident::{identify, Columns, Dataset, IdentError, Identification};
use tandem_report::stacked_svg;
use tandem_tuning::analysis::PlantContext;

use super::{analyse_methods, write_file};
use crate::figures::fit_plots;
use crate::plant_args::{self, AnalysisRequest, DesignRequest, IdentifyRequest};
use crate::table::render;

/// Arguments of `tandem identify`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// CSV file with a header row, or a ROS 2 bag (MCAP, told by its magic bytes or a .mcap
    /// name), or with --experiment the directory `tandem-ros experiment` wrote.
    file: PathBuf,
    /// FILE is an experiment directory (experiment.json and rosbag/ of `tandem-ros
    /// experiment`): identify every wheel from the topics and joints it records.
    #[arg(long)]
    experiment: bool,
    /// Bag: the input series, /topic:field, e.g. /motor_cmd:data.
    #[arg(long, value_name = "/TOPIC:FIELD")]
    input: Option<String>,
    /// Bag: the output series, /topic:field, e.g. /joint_states:velocity[1] or /odom:twist.twist.linear.x.
    #[arg(long, value_name = "/TOPIC:FIELD")]
    output: Option<String>,
    /// Bag: sample times from the MCAP log time, or from header.stamp (log time for types without a header) [default: log].
    #[arg(long, value_enum)]
    time_source: Option<TimeSourceArg>,
    #[command(flatten)]
    ident: IdentifyRequest,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Write measured vs model output and the residuals as SVG.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Also tune the identified plant with this method (or a list, or all).
    #[arg(long)]
    tune: Option<String>,
    #[command(flatten)]
    rules: DesignRequest,
    #[command(flatten)]
    sim: AnalysisRequest,
}

/// What `identify --json` prints: the identification (`tandem.identification/1`), and what
/// the bag reader saw and the designs of `--tune` when there are some.
#[derive(serde::Serialize)]
struct IdentifyReport<'a> {
    #[serde(flatten)]
    identification: &'a Identification,
    #[serde(skip_serializing_if = "Option::is_none")]
    bag: Option<&'a BagReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    designs: Option<Vec<&'a tandem_tuning::analysis::DesignReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    skipped: Option<&'a [tandem_tuning::pipeline::Skipped]>,
}

/// Where a bag's sample times come from.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum TimeSourceArg {
    /// When the recorder received each message.
    Log,
    /// The message's header.stamp.
    Header,
}

/// What the bag reader reported, for the JSON output.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct BagReport {
    input: String,
    output: String,
    time_source: &'static str,
    input_type: String,
    output_type: String,
    input_samples: usize,
    output_samples: usize,
    dropped_before_input: usize,
    /// How late the input, held onto the output's times, shows its changes on average
    /// \[s\]: added to the fitted `h` and its interval (`plant.h` is the delay on time).
    input_lag_s: f64,
    warnings: Vec<String>,
}

/// Load the data: a ROS 2 bag (MCAP) with `--input`/`--output`, or a CSV file.
fn load(a: &Args, cols: &Columns) -> Result<(Dataset, Option<BagReport>)> {
    let name = a.file.display().to_string();
    if !tandem_bag::is_mcap(&a.file)? {
        if a.input.is_some() || a.output.is_some() || a.time_source.is_some() {
            bail!("--input/--output/--time-source select series in a ROS 2 bag (MCAP) and {name} is not one (for a CSV file: --time-col, --input-col, --output-col)");
        }
        return Ok((Dataset::from_csv(&a.file, cols)?, None));
    }
    for (flag, given) in [
        ("--time-col", &a.ident.time_col),
        ("--input-col", &a.ident.input_col),
        ("--output-col", &a.ident.output_col),
    ] {
        if given.is_some() {
            bail!("{flag} names a CSV column and {name} is a ROS 2 bag: select its series with --input /topic:field and --output /topic:field");
        }
    }
    let (Some(input), Some(output)) = (&a.input, &a.output) else {
        bail!("{name} is a ROS 2 bag: give --input /topic:field and --output /topic:field, e.g. --input /motor_cmd:data --output /joint_states:velocity[1]");
    };
    let input = SeriesSpec::parse(input).context("--input")?;
    let output = SeriesSpec::parse(output).context("--output")?;
    let time = match a.time_source.unwrap_or(TimeSourceArg::Log) {
        TimeSourceArg::Log => TimeSource::Log,
        TimeSourceArg::Header => TimeSource::Header,
    };
    let s = tandem_bag::read_series(&a.file, &input, &output, time, &Limits::default())?;
    let data = Dataset::new(
        s.time,
        s.input,
        s.output,
        &format!("{name} ({input} -> {output})"),
    )?;
    let report = BagReport {
        input: input.to_string(),
        output: output.to_string(),
        time_source: match time {
            TimeSource::Header => "header",
            _ => "log",
        },
        input_type: s.input_type,
        output_type: s.output_type,
        input_samples: s.input_samples,
        output_samples: s.output_samples,
        dropped_before_input: s.dropped_before_input,
        input_lag_s: if s.input_lag_s.is_finite() && s.input_lag_s > 0.0 {
            s.input_lag_s
        } else {
            0.0
        },
        warnings: s.warnings,
    };
    Ok((data, Some(report)))
}

/// The library's structured errors, with the request field they are about.
fn flagged(e: IdentError) -> anyhow::Error {
    match tandem_request::ident_field(&e) {
        Some(f) => anyhow!(e).context(f.to_string()),
        None => anyhow!(e),
    }
}

pub fn run(a: &Args) -> Result<()> {
    // Options first (cheap), then the data.
    let (cols, opts) = a.ident.resolve()?;
    if a.experiment {
        return run_experiment(a, &opts);
    }
    let (data, bag) = load(a, &cols)?;
    if let Some(b) = &bag {
        for w in &b.warnings {
            eprintln!("warning: {w}");
        }
    }
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new(a.ident.iterations as u64);
        b.set_style(
            ProgressStyle::with_template("identifying {bar:30} {pos}/{len} swarm iterations")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let mut id = identify(&data, &opts, |i, _| {
        if let Some(b) = &bar {
            b.set_position(i as u64);
        }
    })
    .map_err(flagged)
    .with_context(|| format!("identification of {} failed", a.file.display()))?;

    if let Some(b) = bar {
        b.finish_and_clear();
    }
    for w in &id.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(path) = &a.svg {
        let name = a
            .file
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        write_file(path, &stacked_svg(&fit_plots(&name, &data, &id))?)?;
    }
    // The fit (and its plot, above) is to the input as held; the plant is the delay on time.
    if let Some(b) = &bag {
        tandem_ident::experiment::shift_dead_time(&mut id, b.input_lag_s).map_err(flagged)?;
    }
    let designs = match &a.tune {
        Some(list) => {
            let ctx = PlantContext::new(&id.plant);
            let (an, skipped) = analyse_methods(
                &ctx,
                &plant_args::methods(&a.rules, list, a.sim.settling_band, None)?,
                &a.sim.options_for(&id.plant, false)?,
            )?;
            Some((an, skipped))
        }
        None => None,
    };
    if a.json {
        let report = IdentifyReport {
            identification: &id,
            bag: bag.as_ref(),
            designs: designs
                .as_ref()
                .map(|(an, _)| an.iter().map(|x| &x.report).collect()),
            skipped: designs.as_ref().map(|(_, s)| s.as_slice()),
        };
        print!("{}", tandem_json::to_text(&report)?);
        return Ok(());
    }
    print_identification(data.source(), &id);
    if let Some(b) = bag.as_ref().filter(|b| b.input_lag_s > 0.0) {
        println!(
            "h includes {:.3} ms the held input lagged the output by (input_lag_s)",
            1e3 * b.input_lag_s
        );
    }
    if let Some((an, skipped)) = designs {
        println!();
        print!("{}", super::tune::design_table(&an));
        for s in &skipped {
            println!("{}: skipped: {}", s.method, s.reason);
        }
    }
    if let Some(p) = &a.svg {
        println!("wrote svg: {}", p.display());
    }
    Ok(())
}

fn print_identification(src: &str, id: &Identification) {
    let u = &id.units;
    println!(
        "{src}: {} samples ({} grid), u0 = {} {} (first input sample)\n",
        id.samples,
        if id.uniform_sampling {
            "uniform"
        } else {
            "non-uniform"
        },
        id.offsets.u0,
        u.u0
    );
    let p = id.plant;
    let se = id.std_errors;
    let ci = id.ci95;
    let row = |name: &str, v: f64, s: Option<f64>, c: Option<[f64; 2]>, unit: &str| {
        let clipped = id.ci95_clipped.iter().any(|p| p.symbol() == name);
        vec![
            name.to_string(),
            format!("{v:.6}"),
            s.map_or("-".into(), |s| format!("{s:.2e}")),
            c.map_or("-".into(), |c| {
                format!(
                    "[{:.6}, {:.6}]{}",
                    c[0],
                    c[1],
                    if clipped { " (clipped)" } else { "" }
                )
            }),
            unit.to_string(),
        ]
    };
    let rows = vec![
        row("k", p.k(), se.map(|s| s.k), ci.map(|c| c.k), &u.k),
        row("h", p.h(), se.map(|s| s.h), ci.map(|c| c.h), &u.h),
        row("T", p.t(), se.map(|s| s.t), ci.map(|c| c.t), &u.t),
        row(
            "y0",
            id.offsets.y0,
            se.map(|s| s.y0),
            ci.map(|c| c.y0),
            &u.y0,
        ),
    ];
    print!(
        "{}",
        render(
            &[
                "parameter",
                "estimate",
                "std error",
                "95 % interval",
                "unit"
            ],
            &rows
        )
    );
    println!(
        "\nfit {:.3} % (NRMSE), RMSE {:.4e} {}; residuals: mean {:.2e}, std {:.3e}, max |e| {:.3e} {}, lag-1 autocorrelation {:.3}",
        id.fit_percent,
        id.rmse,
        u.output,
        id.residuals.mean,
        id.residuals.std,
        id.residuals.max_abs,
        u.output,
        id.residuals.lag1_autocorrelation
    );
    let s = &id.search;
    println!(
        "optimum: {} ({}); profile scan {} x {} cells on {} samples{}",
        if s.optimum_established {
            "established"
        } else {
            "NOT established"
        },
        s.established_by,
        s.scan_h_points,
        s.scan_t_points,
        s.search_samples,
        if s.decimation > 1 {
            format!(
                " (decimated by {}), refined on all {} ({:.3} s + {:.3} s)",
                s.decimation, id.samples, s.global_time_s, s.full_refine_time_s
            )
        } else {
            String::new()
        }
    );
    let status = if id.pso.converged {
        "converged".to_string()
    } else if id.pso.stopped_by_tolerance {
        format!(
            "stopped by tolerance, {:.3e} % above the optimum",
            s.swarm_excess_percent
        )
    } else {
        "iteration limit".to_string()
    };
    println!(
        "PSO: {} particles, {} iterations ({status}), {} model evaluations, seed {}, SSE {:.6e}",
        id.pso.swarm, id.pso.iterations, id.pso.evaluations, id.pso.seed, id.pso.cost
    );
    if let Some(r) = id.refinement {
        println!(
            "Levenberg-Marquardt: {} iterations, SSE {:.6e} -> {:.6e} ({:.3} % lower)",
            r.iterations, r.cost_before, r.cost_after, r.improvement_pct
        );
    }
    println!(
        "time {:.3} s; uncertainty: {}",
        id.time_s, id.uncertainty_method
    );
    for w in &id.warnings {
        println!("warning: {w}");
    }
}

/// The experiment's record, read through its type with a size cap.
fn read_experiment(dir: &std::path::Path) -> Result<ExperimentRecord> {
    use std::io::Read;
    let path = dir.join(EXPERIMENT_JSON);
    let f = std::fs::File::open(&path).with_context(|| {
        format!(
            "--experiment: cannot read {} (is {} a directory written by tandem-ros experiment?)",
            path.display(),
            dir.display()
        )
    })?;
    let mut text = String::new();
    f.take(1 << 20)
        .read_to_string(&mut text)
        .with_context(|| format!("cannot read {} as UTF-8 text", path.display()))?;
    let r: ExperimentRecord = tandem_json::from_report::<
        ExperimentRecord,
        tandem_ident::experiment::ExperimentSchema,
    >(&text)
    .with_context(|| format!("{}: not an experiment record", path.display()))?;
    r.validate()
        .with_context(|| format!("{}", path.display()))?;
    Ok(r)
}

/// `identify DIR --experiment`: every wheel of the experiment, each from its own window.
fn run_experiment(a: &Args, opts: &tandem_ident::IdentOptions) -> Result<()> {
    if a.input.is_some() || a.output.is_some() || a.time_source.is_some() {
        bail!("--experiment reads the topics and joints from experiment.json: leave out --input, --output and --time-source");
    }
    for (flag, given) in [
        ("--time-col", &a.ident.time_col),
        ("--input-col", &a.ident.input_col),
        ("--output-col", &a.ident.output_col),
    ] {
        if given.is_some() {
            bail!("{flag} names a CSV column: --experiment reads a bag");
        }
    }
    if a.tune.is_some() || a.svg.is_some() {
        bail!("--tune and --svg take one wheel: with --experiment, tune the wheels with tandem tune --from IDENT.json");
    }
    let rec = read_experiment(&a.file)?;
    if let Some(why) = &rec.aborted {
        eprintln!("warning: the experiment was aborted ({why}): identifying what was recorded");
    }
    let bag = a.file.join(BAG_DIR);
    let report = tandem_ident::experiment::identify_experiment(
        &rec,
        &a.file.display().to_string(),
        opts,
        |input, output| tandem_ident::experiment::read_wheel_series(&bag, input, output),
    )
    .map_err(flagged)
    .with_context(|| format!("experiment {}", a.file.display()))?;
    for w in &report.wheels {
        for x in w.series_warnings.iter().chain(&w.identification.warnings) {
            eprintln!("warning: {}: {x}", w.joint);
        }
    }
    if a.json {
        print!("{}", tandem_json::to_text(&report)?);
        return Ok(());
    }
    for w in &report.wheels {
        println!(
            "== {} ({} -> {}, window [{:.3}, {:.3}] s)",
            w.joint, w.input, w.output, w.window_s[0], w.window_s[1]
        );
        print_identification(&w.joint, &w.identification);
        if w.input_lag_s > 0.0 {
            println!(
                "h includes {:.3} ms the held commands lagged the joint states by (input_lag_s)",
                1e3 * w.input_lag_s
            );
        }
        println!();
    }
    Ok(())
}
