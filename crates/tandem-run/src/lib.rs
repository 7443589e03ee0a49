//! The formation run pipeline, for every front end (the `tandem` CLI, a web server, a ROS 2
//! node):
//!
//! ```text
//! scenario text ──Scenario::parse_with_overrides──▶ Scenario ──validate──▶ ValidScenario
//!   ──run──▶ samples stream to a SampleSink (CsvSink, Decimated, your own) + RunReport
//!   ──write_run──▶ timeseries.csv, summary.json, SVG figures, report.html,
//!                  staged and committed atomically by OutputDir
//! ```
//!
//! **Memory.** Rows stream to their sinks and are never collected: a run needs a fixed
//! amount of memory (a few MiB: the configuration, [`PLOT_ROWS`] decimated rows for the
//! figures and the SVG texts) whatever its length; the output's size is the CSV's, about
//! 300 bytes a row, at most [`tandem_robot::engine::MAX_ROWS`] rows. Scenario files are
//! read with a cap of [`tandem_scenario::MAX_SCENARIO_BYTES`].
//!
//! ```no_run
//! use tandem_scenario::Scenario;
//!
//! let scn = Scenario::parse(&tandem_run::read_scenario("my.toml".as_ref())?)?;
//! let valid = scn.validate()?;
//! let out = tandem_run::OutputDir::begin("runs/my".as_ref())?;
//! let written = tandem_run::write_run(&valid, "my.toml", out.path(), true, |_| {})?;
//! out.commit()?;
//! println!("verdict {}, files {:?}", written.report.verdict(), written.files);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod figures;
mod html;
pub mod monte_carlo;
pub mod outdir;
mod report;
pub mod sinks;

use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::Path;

use thiserror::Error;

pub use figures::Figure;
pub use html::{
    checks_table, design_rows, html_section, report_html, report_html_with, robot_rows,
    safety_words,
};
pub use outdir::{OutputDir, OutputError};
pub use report::{inner_loop_words, run, run_until, RunReport};
pub use sinks::{fleet_header, timeseries_header, CsvSink, Decimated};

use tandem_robot::engine::Tee;
use tandem_scenario::{ValidScenario, MAX_SCENARIO_BYTES};

/// Rows kept for the figures and previews (decimated evenly from the whole run), at most.
pub const PLOT_ROWS: usize = 4000;

/// Robot rows (rows × robots) kept for the figures, at most: about 22 MB.
pub const PLOT_ROBOT_ROWS: usize = 200_000;

/// Rows kept for the figures of a run of `robots` robots: [`PLOT_ROWS`], fewer for large
/// fleets so that rows × robots stays within [`PLOT_ROBOT_ROWS`] (never below 500; the
/// figures draw at most 1500 points a curve and 400 animation frames).
#[must_use]
pub fn plot_rows(robots: usize) -> usize {
    (PLOT_ROBOT_ROWS / robots.max(1)).clamp(500, PLOT_ROWS)
}

/// Why a run could not be made or written.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scenario is not valid.
    #[error(transparent)]
    Scenario(#[from] tandem_scenario::ScenarioError),
    /// The simulation failed (diverged, or a sink failed).
    #[error(transparent)]
    Simulation(#[from] tandem_robot::RobotError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Figure(#[from] tandem_report::ReportError),
    /// The output directory could not be prepared or committed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A file could not be read or written.
    #[error("{what} {path}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The file.
        path: String,
        /// The system's error.
        source: std::io::Error,
    },
    /// The summary could not be encoded.
    #[error("summary.json: {0}")]
    Json(#[from] serde_json::Error),
    /// A Monte Carlo study that cannot be made.
    #[error("monte carlo: {0}")]
    MonteCarlo(String),
}

fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> RunError + 'a {
    move |source| RunError::Io {
        what,
        path: path.display().to_string(),
        source,
    }
}

/// Read a scenario file, refusing more than [`MAX_SCENARIO_BYTES`] (so a device or FIFO
/// such as `/dev/zero` cannot exhaust memory) and text that is not UTF-8.
pub fn read_scenario(path: &Path) -> Result<String, RunError> {
    let f = File::open(path).map_err(io("cannot read", path))?;
    let mut bytes = Vec::new();
    f.take(MAX_SCENARIO_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io("cannot read", path))?;
    if bytes.len() as u64 > MAX_SCENARIO_BYTES {
        return Err(tandem_scenario::ScenarioError::TooLarge {
            max: MAX_SCENARIO_BYTES,
        }
        .into());
    }
    String::from_utf8(bytes).map_err(|e| RunError::Io {
        what: "cannot read",
        path: path.display().to_string(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e.utf8_error()),
    })
}

/// A run written to a directory.
#[derive(Debug, Clone)]
pub struct WrittenRun {
    /// `summary.json`'s content.
    pub report: RunReport,
    /// The figures (empty when not drawn), for reuse in other reports.
    pub figures: Vec<Figure>,
    /// Names of the files written, in order.
    pub files: Vec<String>,
}

/// Run `valid` and write `timeseries.csv` (streamed), `summary.json`, the figures (when
/// `draw`) and `report.html` into `dir` (an [`OutputDir`]'s staging path, so that nothing
/// is visible at the target before [`OutputDir::commit`]).
pub fn write_run(
    valid: &ValidScenario,
    source: &str,
    dir: &Path,
    draw: bool,
    progress: impl FnMut(f64),
) -> Result<WrittenRun, RunError> {
    write_run_until(
        valid,
        source,
        dir,
        draw,
        progress,
        &std::sync::atomic::AtomicBool::new(false),
    )
}

/// [`write_run`] whose simulation stops with [`tandem_robot::RobotError::Cancelled`] soon
/// after `stop` is set ([`run_until`]); the files then written are incomplete, and
/// the caller drops its [`OutputDir`] to remove them.
pub fn write_run_until(
    valid: &ValidScenario,
    source: &str,
    dir: &Path,
    draw: bool,
    progress: impl FnMut(f64),
    stop: &std::sync::atomic::AtomicBool,
) -> Result<WrittenRun, RunError> {
    let csv_path = dir.join("timeseries.csv");
    let file = File::create(&csv_path).map_err(io("cannot write", &csv_path))?;
    let out = BufWriter::with_capacity(1 << 16, file);
    let write = |name: &str, text: &str| -> Result<(), RunError> {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(io("cannot write", &p))
    };
    let mut files = vec!["timeseries.csv".to_string(), "summary.json".to_string()];
    let mut csv = CsvSink::new(out, valid.config());
    let mut plot = Decimated::new(plot_rows(valid.config().robots.len()));
    let report = run_until(valid, source, &mut Tee(&mut csv, &mut plot), progress, stop)?;
    csv.finish()?
        .flush()
        .map_err(io("cannot write", &csv_path))?;
    let figures = if draw {
        figures::figures(valid.config(), &plot.into_samples())?
    } else {
        Vec::new()
    };
    let html = report_html(&report, &figures);
    write("summary.json", &tandem_json::to_text(&report)?)?;
    for f in &figures {
        write(&f.file, &f.svg)?;
        files.push(f.file.clone());
    }
    write("report.html", &html)?;
    files.push("report.html".into());
    Ok(WrittenRun {
        report,
        figures,
        files,
    })
}
