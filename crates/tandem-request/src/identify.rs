//! What an identification asks for: the record's columns and units, the swarm, the bounds.

use serde::Deserialize;
use tandem_ident::identify::{check_swarm, Units};
use tandem_ident::pso::PsoOptions;
use tandem_ident::{Bounds, Columns, IdentError, IdentOptions};

use crate::lenient;
use crate::{Field, RequestError};

const TIME_UNIT: Field = Field::new("--time-unit", "time_unit");
const INPUT_UNIT: Field = Field::new("--input-unit", "input_unit");
const OUTPUT_UNIT: Field = Field::new("--output-unit", "output_unit");
const SWARM: Field = Field::new("--swarm", "swarm");
const ITERATIONS: Field = Field::new("--iterations", "iterations");
const SWARM_WORK: Field = Field::new("--swarm/--iterations", "swarm/iterations");
const BOUNDS: Field = Field::new("--bounds", "bounds");
const COLUMNS: Field = Field::new(
    "--time-col/--input-col/--output-col",
    "time_col/input_col/output_col",
);

fn time() -> String {
    "time".into()
}
fn input() -> String {
    "input".into()
}
fn output() -> String {
    "output".into()
}
fn seconds() -> String {
    "s".into()
}
fn volts() -> String {
    "V".into()
}
fn rad_s() -> String {
    "rad/s".into()
}
fn swarm() -> usize {
    PsoOptions::default().swarm
}
fn iterations() -> usize {
    PsoOptions::default().iterations
}
fn seed() -> u64 {
    1
}

/// The options of an identification of a record `(t, u, y)` by PSO and Levenberg–Marquardt
/// (the CLI's `identify` flags; the server's `/api/identify` query parameters, same names
/// with `_`). Numbers may be given as JSON numbers or text (query strings).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct IdentifyRequest {
    /// CSV: name of the time column [default: time] (refused for a bag, whose series
    /// are named by topic and field).
    #[cfg_attr(feature = "clap", arg(long))]
    #[serde(default)]
    pub time_col: Option<String>,
    /// CSV: name of the input column [default: input] (refused for a bag, whose series
    /// are named by topic and field).
    #[cfg_attr(feature = "clap", arg(long))]
    #[serde(default)]
    pub input_col: Option<String>,
    /// CSV: name of the output column [default: output] (refused for a bag, whose series
    /// are named by topic and field).
    #[cfg_attr(feature = "clap", arg(long))]
    #[serde(default)]
    pub output_col: Option<String>,
    /// Unit of the time column (labels tables, JSON and SVG axes; the fit is unit-agnostic).
    #[cfg_attr(feature = "clap", arg(long, default_value = "s"))]
    #[serde(default = "seconds")]
    pub time_unit: String,
    /// Unit of the input column.
    #[cfg_attr(feature = "clap", arg(long, default_value = "V"))]
    #[serde(default = "volts")]
    pub input_unit: String,
    /// Unit of the output column.
    #[cfg_attr(feature = "clap", arg(long, default_value = "rad/s"))]
    #[serde(default = "rad_s")]
    pub output_unit: String,
    /// Particles in the swarm (2 to 4096).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = swarm()))]
    #[serde(default = "swarm", deserialize_with = "lenient::number")]
    pub swarm: usize,
    /// Maximum swarm iterations (1 to 100000; particles x (iterations + 1) x searched samples
    /// <= 2e10).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = iterations()))]
    #[serde(default = "iterations", deserialize_with = "lenient::number")]
    pub iterations: usize,
    /// Seed: the same seed gives the same result.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = seed()))]
    #[serde(default = "seed", deserialize_with = "lenient::number")]
    pub seed: u64,
    /// Search bounds, e.g. k=0.5:2,h=0:0.2,T=0.01:1 (default: derived from the data).
    #[cfg_attr(feature = "clap", arg(long, allow_hyphen_values = true))]
    #[serde(default)]
    pub bounds: Option<String>,
    /// Skip the Levenberg-Marquardt refinement (the best scan cell or swarm position, k and
    /// y0 projected).
    #[cfg_attr(feature = "clap", arg(long))]
    #[serde(default, deserialize_with = "lenient::flag")]
    pub no_refine: bool,
}

impl Default for IdentifyRequest {
    fn default() -> Self {
        Self {
            time_col: None,
            input_col: None,
            output_col: None,
            time_unit: seconds(),
            input_unit: volts(),
            output_unit: rad_s(),
            swarm: swarm(),
            iterations: iterations(),
            seed: seed(),
            bounds: None,
            no_refine: false,
        }
    }
}

/// A unit label: 1 to 32 printable characters.
fn unit(field: Field, v: &str) -> Result<String, RequestError> {
    if v.is_empty() || v.chars().count() > 32 || v.chars().any(char::is_control) {
        return Err(field.error("a unit label must be 1 to 32 printable characters"));
    }
    Ok(v.to_string())
}

/// An identification error on the request field it is about, if it is about one.
pub fn ident_field(e: &IdentError) -> Option<Field> {
    Some(match e {
        IdentError::SwarmSize { .. } => SWARM,
        IdentError::Iterations { .. } => ITERATIONS,
        IdentError::SwarmWork { .. } => SWARM_WORK,
        IdentError::Bounds(_) => BOUNDS,
        IdentError::SameColumn { .. } => COLUMNS,
        _ => return None,
    })
}

fn flagged(e: IdentError) -> RequestError {
    match ident_field(&e) {
        Some(f) => f.error(e.to_string()),
        None => RequestError::Request(e.to_string()),
    }
}

impl IdentifyRequest {
    /// Every key a JSON (or query-string) identification request may hold.
    pub const KEYS: [&'static str; 11] = [
        "time_col",
        "input_col",
        "output_col",
        "time_unit",
        "input_unit",
        "output_unit",
        "swarm",
        "iterations",
        "seed",
        "bounds",
        "no_refine",
    ];

    /// The columns and estimator options, validated (the swarm's work is checked against a
    /// 10-sample record here; [`tandem_ident::identify()`] checks it on the real one).
    pub fn resolve(&self) -> Result<(Columns, IdentOptions), RequestError> {
        let col = |c: &Option<String>, default: fn() -> String| c.clone().unwrap_or_else(default);
        let cols = Columns {
            time: col(&self.time_col, time),
            input: col(&self.input_col, input),
            output: col(&self.output_col, output),
        };
        let units = Units {
            time: unit(TIME_UNIT, &self.time_unit)?,
            input: unit(INPUT_UNIT, &self.input_unit)?,
            output: unit(OUTPUT_UNIT, &self.output_unit)?,
        };
        let bounds = match &self.bounds {
            Some(s) => Bounds::parse(s).map_err(|e| flagged(e.into()))?,
            None => Bounds::default(),
        };
        let opts = IdentOptions {
            pso: PsoOptions {
                swarm: self.swarm,
                iterations: self.iterations,
                seed: self.seed,
                ..PsoOptions::default()
            },
            bounds,
            refine: !self.no_refine,
            units,
        };
        check_swarm(&opts.pso, 10).map_err(flagged)?;
        cols.check().map_err(flagged)?;
        Ok((cols, opts))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_library_defaults() {
        let r: IdentifyRequest = serde_json::from_str("{}").unwrap();
        assert_eq!(r, IdentifyRequest::default());
        let (cols, opts) = r.resolve().unwrap();
        assert_eq!(cols.time, "time");
        assert_eq!(opts.pso.swarm, PsoOptions::default().swarm);
        assert!(opts.refine);
    }

    #[test]
    fn text_numbers_read_as_numbers() {
        let a: IdentifyRequest =
            serde_json::from_str(r#"{"swarm": "16", "seed": "7", "no_refine": "1"}"#).unwrap();
        let b: IdentifyRequest =
            serde_json::from_str(r#"{"swarm": 16, "seed": 7, "no_refine": true}"#).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn bad_options_name_their_field() {
        for (json, needle) in [
            (r#"{"swarm": 1}"#, "--swarm / swarm"),
            (r#"{"iterations": 0}"#, "--iterations / iterations"),
            (r#"{"bounds": "k=2:1"}"#, "--bounds / bounds"),
            (r#"{"time_unit": ""}"#, "--time-unit / time_unit"),
            (
                r#"{"input_col": "time"}"#,
                "--time-col/--input-col/--output-col",
            ),
        ] {
            let r: IdentifyRequest = serde_json::from_str(json).unwrap();
            let e = r.resolve().unwrap_err().to_string();
            assert!(e.starts_with(needle), "{json}: {e}");
        }
    }
}
