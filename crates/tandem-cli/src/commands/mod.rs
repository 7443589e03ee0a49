//! One module per subcommand, plus what they share.

pub mod demo;
pub mod identify;
pub mod region;
pub mod roots;
pub mod simulate;
pub mod step;
pub mod synth;
pub mod tune;

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use tandem_tuning::analysis::{analyse, Analysis, PlantContext};
use tandem_tuning::{AnalysisOptions, Method};

/// A method that could not be applied to this plant, and why.
#[derive(Debug, Clone, Serialize)]
pub struct Skipped {
    /// Method name.
    pub method: &'static str,
    /// The reason, as the library put it.
    pub reason: String,
}

/// Analyse each method. A single method that fails is an error; in a list, failures are
/// skipped with their reason (e.g. lambda on an unstable plant) unless all fail.
pub fn analyse_methods(
    ctx: &PlantContext,
    methods: &[Method],
    opts: &AnalysisOptions,
) -> Result<(Vec<Analysis>, Vec<Skipped>)> {
    let mut done = Vec::new();
    let mut skipped = Vec::new();
    for m in methods {
        match analyse(ctx, m, opts) {
            Ok(a) => done.push(a),
            Err(e) if methods.len() > 1 => skipped.push(Skipped {
                method: m.name(),
                reason: e.to_string(),
            }),
            Err(e) => return Err(e).with_context(|| format!("method '{}'", m.name())),
        }
    }
    if done.is_empty() {
        let why: Vec<String> = skipped
            .iter()
            .map(|s| format!("{}: {}", s.method, s.reason))
            .collect();
        bail!("no method could be applied: {}", why.join("; "));
    }
    Ok((done, skipped))
}

/// Write `text` to `path`, naming the file in any error.
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create directory {}", dir.display()))?;
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Responses of several designs as CSV: `t, r, y_<m>, u_<m>, …` for the reference step, then
/// `yd_<m>, ud_<m>, …` for the unit load disturbance. Unstable designs have no columns.
/// `period` \[s\] keeps one row per period (the nearest simulated samples); `None` keeps all.
pub fn responses_csv(analyses: &[Analysis], period: Option<f64>) -> Result<String> {
    let stable: Vec<&Analysis> = analyses.iter().filter(|a| !a.servo.t.is_empty()).collect();
    let Some(first) = stable.first() else {
        bail!("no stable design to write: every closed loop is unstable");
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec!["t".to_string(), "r".to_string()];
    for a in &stable {
        header.push(format!("y_{}", a.report.method));
        header.push(format!("u_{}", a.report.method));
    }
    for a in &stable {
        header.push(format!("yd_{}", a.report.method));
        header.push(format!("ud_{}", a.report.method));
    }
    w.write_record(&header)?;
    let n = stable
        .iter()
        .map(|a| a.servo.t.len().min(a.regulator.t.len()))
        .min()
        .unwrap_or(0);
    let dt = if n > 1 {
        first.servo.t[1] - first.servo.t[0]
    } else {
        1.0
    };
    let stride = match period {
        Some(p) if p.is_finite() && p > 0.0 => ((p / dt).round() as usize).max(1),
        Some(p) => bail!("--csv-period must be a finite number of seconds > 0, got {p}"),
        None => 1,
    };
    for i in (0..n).step_by(stride) {
        let mut rec = vec![fmt(first.servo.t[i]), fmt(first.servo.r[i])];
        for a in &stable {
            rec.push(fmt(a.servo.y[i]));
            rec.push(fmt(a.servo.u[i]));
        }
        for a in &stable {
            rec.push(fmt(a.regulator.y[i]));
            rec.push(fmt(a.regulator.u[i]));
        }
        w.write_record(&rec)?;
    }
    let bytes = w.into_inner().context("CSV buffer")?;
    String::from_utf8(bytes).context("CSV is not UTF-8")
}

fn fmt(v: f64) -> String {
    format!("{v:.9e}")
}

/// The design that settles fastest among those with overshoot at most `tol_pct` percent.
pub fn fastest_without_overshoot(analyses: &[Analysis], tol_pct: f64) -> Option<&Analysis> {
    analyses
        .iter()
        .filter(|a| {
            a.report
                .step
                .is_some_and(|s| s.overshoot_pct <= tol_pct && s.settling_time_s.is_some())
        })
        .min_by(|a, b| {
            let key = |x: &Analysis| {
                x.report
                    .step
                    .and_then(|s| s.settling_time_s)
                    .unwrap_or(f64::INFINITY)
            };
            key(a).total_cmp(&key(b))
        })
}
