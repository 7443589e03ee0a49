//! One module per subcommand, plus what they share. Pipeline logic lives in
//! `tandem_tuning::pipeline`; what is here only adapts it to the CLI (flag names, files).

pub mod demo;
pub mod identify;
pub mod region;
pub mod roots;
pub mod serve;
pub mod simulate;
pub mod step;
pub mod synth;
pub mod tune;

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use tandem_tuning::analysis::{Analysis, PlantContext};
use tandem_tuning::{AnalysisOptions, Method};

pub use tandem_tuning::pipeline::Skipped;

/// [`tandem_tuning::pipeline::analyse_methods`] without an uncertainty box.
pub fn analyse_methods(
    ctx: &PlantContext,
    methods: &[Method],
    opts: &AnalysisOptions,
) -> Result<(Vec<Analysis>, Vec<Skipped>)> {
    let m = tandem_tuning::pipeline::analyse_methods(ctx, methods, opts, None).map_err(explain)?;
    Ok((m.analyses, m.skipped))
}

/// A JSON report as the CLI prints it (and `tandem serve` answers): [`tandem_json::to_text`],
/// pretty-printed, keys sorted at every level, a final newline.
pub fn json_text<T: serde::Serialize>(report: &T) -> Result<String> {
    Ok(tandem_json::to_text(report)?)
}

/// Write `bytes` to `path` atomically: into a temporary file in the same directory, then
/// renamed over the target, so a reader sees the old file or the new one, never a part.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => {
            std::fs::create_dir_all(d)
                .with_context(|| format!("cannot create directory {}", d.display()))?;
            d.to_path_buf()
        }
        None => std::path::PathBuf::from("."),
    };
    if path.is_dir() {
        anyhow::bail!("cannot write {}: it is a directory", path.display());
    }
    // 0666 minus the umask, as `std::fs::write` would create it (a bare temporary file is
    // 0600, and the report could then not be served or shared without a chmod).
    let mut builder = tempfile::Builder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(&dir)
        .with_context(|| format!("cannot write in {}", dir.display()))?;
    tmp.write_all(bytes)
        .and_then(|()| tmp.flush())
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Write `text` to `path` atomically ([`write_bytes`]), naming the file in any error.
pub fn write_file(path: &Path, text: &str) -> Result<()> {
    write_bytes(path, text.as_bytes())
}

/// Responses of several designs as CSV text ([`tandem_tuning::pipeline::responses_csv`]).
pub fn responses_csv(analyses: &[Analysis], period: Option<f64>) -> Result<String> {
    if let Some(p) = period {
        if !(p.is_finite() && p > 0.0) {
            anyhow::bail!(
                "--csv-period must be a finite number of seconds > 0, got {}",
                tandem_json::Num(p)
            );
        }
    }
    let mut buf = Vec::new();
    tandem_tuning::pipeline::responses_csv(analyses, period, &mut buf)?;
    String::from_utf8(buf).context("CSV is not UTF-8")
}

pub use tandem_tuning::pipeline::fastest_without_overshoot;

/// A library error in the CLI's words: constraints named by their flags.
pub fn explain(e: tandem_tuning::TuningError) -> anyhow::Error {
    use tandem_tuning::TuningError as E;
    fn flag(c: &'static str) -> &'static str {
        match c {
            "max_overshoot_pct" => "--max-overshoot",
            "max_ms" => "--max-ms",
            "uncertainty" => "--uncertainty",
            "gain_tolerance" => "--gain-tolerance",
            "settling_band" => "--settling-band",
            other => other,
        }
    }
    match e {
        E::Method { method, source } => match *source {
            E::Infeasible { constraint, detail } => anyhow::anyhow!(
                "method '{method}': no stable PI meets the constraint {}: {detail}",
                flag(constraint)
            ),
            // A cause that names its method already is not prefixed a second time.
            other if other.to_string().starts_with(&format!("method '{method}'")) => other.into(),
            other => anyhow::anyhow!("method '{method}': {other}"),
        },
        E::Infeasible { constraint, detail } => anyhow::anyhow!(
            "no stable PI meets the constraint {}: {detail}",
            flag(constraint)
        ),
        other => other.into(),
    }
}
