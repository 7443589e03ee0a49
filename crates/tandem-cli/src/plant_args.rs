//! Plant and method selection shared by the subcommands: the library's request types
//! ([`tandem_request`]) flattened into clap, plus what only a CLI has (`--from FILE`).

use anyhow::{bail, Context, Result};
use clap::Args;
use tandem_ident::Identification;
use tandem_plant::{Fopdt, Uncertainty};
use tandem_request::split_list;
pub use tandem_request::{AnalysisRequest, DesignRequest, IdentifyRequest, PlantRequest};
use tandem_tuning::{Method, PlantBox};

/// `--plant NAME`, `--k K --h H --T T` (the library's [`PlantRequest`]), or `--from
/// ident.json`.
#[derive(Args, Debug, Clone)]
pub struct PlantArgs {
    #[command(flatten)]
    pub plant: PlantRequest,
    /// A saved identification (`tandem identify --json > ident.json`): uses its "plant".
    #[arg(long, conflicts_with_all = ["plant", "k", "h", "t"])]
    pub from: Option<std::path::PathBuf>,
}

impl PlantArgs {
    /// The validated plant, with its display name.
    pub fn resolve(&self) -> Result<(String, Fopdt)> {
        if let Some(path) = &self.from {
            return plant_from_json(path);
        }
        if !self.plant.is_given() {
            bail!(
                "no plant given: use --plant seed-right|seed-left, --k K --h H --T T \
                 (k != 0, h >= 0 s, T != 0 s), or --from ident.json"
            );
        }
        Ok(self.plant.resolve()?)
    }
}

/// Largest `--from` file read \[bytes\] (an identification JSON is a few kB).
const MAX_FROM_BYTES: u64 = 16 << 20;

/// The text of a `--from` file, read with a size cap (FIFOs and devices cannot exhaust
/// memory).
fn read_from_file(path: &std::path::Path) -> Result<String> {
    use std::io::Read;
    let f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut text = String::new();
    f.take(MAX_FROM_BYTES + 1)
        .read_to_string(&mut text)
        .with_context(|| format!("cannot read {} as UTF-8 text", path.display()))?;
    if text.len() as u64 > MAX_FROM_BYTES {
        bail!(
            "--from {}: larger than the bound of {MAX_FROM_BYTES} bytes ({} MiB) for an \
             identification JSON",
            path.display(),
            MAX_FROM_BYTES >> 20
        );
    }
    Ok(text)
}

/// The identification of `--from` (`tandem identify --json` output), read through its type
/// with a size cap (FIFOs and devices cannot exhaust memory).
pub fn read_identification(path: &std::path::Path) -> Result<Identification> {
    identification_of(path, &read_from_file(path)?)
}

/// The identification in `text`, read from `path`.
fn identification_of(path: &std::path::Path, text: &str) -> Result<Identification> {
    tandem_json::from_report::<Identification, tandem_ident::IdentificationSchema>(text)
        .with_context(|| {
            format!(
                "--from {}: not an identification (tandem identify --json output)",
                path.display()
            )
        })
}

/// What a `--from` file holds: one identification (`tandem identify --json`), or every
/// wheel of an experiment (`tandem identify DIR --experiment --json`, schema
/// `tandem.experiment-identification/1`).
pub enum FromFile {
    /// One wheel.
    One(Box<Identification>),
    /// Every wheel of an experiment.
    Wheels(tandem_ident::experiment::ExperimentIdentification),
}

/// Read a `--from` file once (a FIFO can only be read once), told by its schema tag.
pub fn read_from(path: &std::path::Path) -> Result<FromFile> {
    let text = read_from_file(path)?;
    #[derive(serde::Deserialize)]
    struct Tag {
        schema: Option<String>,
    }
    let id =
        <tandem_ident::experiment::ExperimentIdentificationSchema as tandem_json::SchemaId>::ID;
    if matches!(serde_json::from_str::<Tag>(&text), Ok(Tag { schema: Some(s) }) if s == id) {
        return tandem_json::from_report::<
            tandem_ident::experiment::ExperimentIdentification,
            tandem_ident::experiment::ExperimentIdentificationSchema,
        >(&text)
        .map(FromFile::Wheels)
        .with_context(|| format!("--from {}: not a valid {id} report", path.display()));
    }
    identification_of(path, &text).map(|i| FromFile::One(Box::new(i)))
}

/// The plant of a JSON file written by `tandem identify --json`, named by its path.
pub fn plant_from_json(path: &std::path::Path) -> Result<(String, Fopdt)> {
    Ok((path.display().to_string(), read_identification(path)?.plant))
}

/// `--uncertainty SPEC` (with `--from FILE` for `ci95` and `cov`) as the one uncertainty
/// model.
pub fn uncertainty(spec: &str, from: Option<&std::path::Path>) -> Result<Uncertainty> {
    let req = DesignRequest {
        uncertainty: Some(spec.to_string()),
        ..DesignRequest::default()
    };
    let ident = identification_for(&req, from)?;
    req.uncertainty(ident.as_ref())?
        .context("--uncertainty: no uncertainty given")
}

/// The identification of `--from` when the request's uncertainty is taken from one.
fn identification_for(
    req: &DesignRequest,
    from: Option<&std::path::Path>,
) -> Result<Option<Identification>> {
    if !req.needs_identification()? {
        return Ok(None);
    }
    let Some(path) = from else {
        bail!(
            "--uncertainty {} needs --from ident.json (from tandem identify --json)",
            req.uncertainty.as_deref().unwrap_or_default()
        );
    };
    read_identification(path).map(Some)
}

/// The methods of the comma-separated `list`, through the library's one parser.
pub fn methods(
    rules: &DesignRequest,
    list: &str,
    band: f64,
    plant_box: Option<PlantBox>,
) -> Result<Vec<Method>> {
    Ok(rules.methods(&split_list(list), band, plant_box)?)
}

/// A design request resolved for analysis: the plant and its name, the options, the box and
/// the methods of the comma-separated `list`.
pub struct Resolved {
    /// Display name of the plant.
    pub name: String,
    /// The plant.
    pub plant: Fopdt,
    /// Analysis options, the horizon filled in and the rounding asked for.
    pub opts: tandem_tuning::AnalysisOptions,
    /// The uncertainty box, if any.
    pub pbox: Option<PlantBox>,
    /// The methods, `fastest` set up for the band and the box.
    pub methods: Vec<Method>,
}

/// Resolve what `tune` and `step` (CLI and Python) ask for, in one order: plant, analysis
/// options, design checks, uncertainty box, methods; `record` keeps the responses.
pub fn resolve_design(
    plant: &PlantArgs,
    rules: &DesignRequest,
    sim: &AnalysisRequest,
    list: &str,
    record: bool,
) -> Result<Resolved> {
    let (name, p) = plant.resolve()?;
    let ident = identification_for(rules, plant.from.as_deref())?;
    resolved(name, p, ident.as_ref(), rules, sim, list, record)
}

/// [`resolve_design`] for an identification already read (one wheel of an experiment, or
/// a `--from` file): it gives the plant and, for `--uncertainty from-ident`, the
/// uncertainty.
pub fn resolve_wheel_design(
    name: &str,
    ident: &Identification,
    rules: &DesignRequest,
    sim: &AnalysisRequest,
    list: &str,
) -> Result<Resolved> {
    let ident_used = rules.needs_identification()?.then_some(ident);
    resolved(
        name.to_string(),
        ident.plant,
        ident_used,
        rules,
        sim,
        list,
        false,
    )
}

fn resolved(
    name: String,
    p: Fopdt,
    ident: Option<&Identification>,
    rules: &DesignRequest,
    sim: &AnalysisRequest,
    list: &str,
    record: bool,
) -> Result<Resolved> {
    let mut opts = sim.options_for(&p, record)?;
    opts.round_digits = rules.round_digits;
    rules.check()?;
    let pbox = rules.plant_box(&p, ident)?;
    let methods = methods(rules, list, opts.settling_band, pbox)?;
    Ok(Resolved {
        name,
        plant: p,
        opts,
        pbox,
        methods,
    })
}
