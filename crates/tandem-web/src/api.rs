//! The JSON API, as plain functions from a request body to a response body: the HTTP layer
//! ([`crate::router`]) only moves bytes. Every number comes from the same library call and the
//! same report struct as the CLI's `--json` output, printed by the same [`json_text`].
//!
//! Units: SI and radians throughout (k in (rad/s)/V, h and T in s, Kp in V/(rad/s), Ki in
//! V/rad, σ in 1/s).

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use tandem_ident::identify::Units;
use tandem_ident::pso::PsoOptions;
use tandem_ident::{identify, Bounds, Columns, Dataset, IdentOptions, Identification};
use tandem_plant::Fopdt;
use tandem_robot::engine::{OwnedSample, RobotSample};
use tandem_run::{Decimated, RunReport};
use tandem_scenario::{Scenario, ValidScenario};
use tandem_tuning::analysis::{Analysis, PlantContext};
use tandem_tuning::pipeline::{
    analyse_methods_until, default_region_levels, MethodsAnalysis, RegionReport, StepReport,
    TuneReport,
};
use tandem_tuning::{AnalysisOptions, FastestSpec, Method, TuningError};

use crate::ApiError;

/// Most points per curve in the responses of `/api/step`, `/api/simulate` and the fit of
/// `/api/identify?series=1`.
pub const MAX_CURVE_POINTS: usize = 2000;

/// Most decay levels in one `/api/region` request.
pub const MAX_LEVELS: usize = 32;

/// Most methods in one request.
pub const MAX_METHODS: usize = 16;

/// Most boundary points in one `/api/region` answer (levels × `points`): about 40 MB of JSON.
pub const MAX_REGION_VERTICES: usize = 1_000_000;

/// A report as the CLI prints it with `--json` and the API answers: pretty-printed with the
/// keys sorted at every level, and a final newline (the CLI's `println!`).
pub fn json_text<T: Serialize>(report: &T) -> Result<String, serde_json::Error> {
    let mut s = serde_json::to_string_pretty(&serde_json::to_value(report)?)?;
    s.push('\n');
    Ok(s)
}

fn bad(msg: impl std::fmt::Display) -> ApiError {
    ApiError::bad_request(msg.to_string())
}

fn internal(e: impl std::fmt::Display) -> ApiError {
    ApiError::internal(e.to_string())
}

/// Keys of the rule parameters ([`Rules`]) a tuning request may hold.
const RULE_KEYS: [&str; 7] = [
    "lambda",
    "tau_c",
    "kp",
    "ki",
    "max_overshoot",
    "max_ms",
    "gain_tolerance",
];

/// Parse a JSON object body into `T`, refusing keys outside `top` and [`RULE_KEYS`]; every
/// error is one line naming the field.
fn parse_json<T: DeserializeOwned>(body: &[u8], top: &[&str]) -> Result<T, ApiError> {
    if body.iter().all(u8::is_ascii_whitespace) {
        return Err(bad("empty body: send a JSON object"));
    }
    let v: serde_json::Value =
        serde_json::from_slice(body).map_err(|e| bad(format!("invalid JSON: {e}")))?;
    let Some(obj) = v.as_object() else {
        return Err(bad("the body must be a JSON object"));
    };
    if let Some(k) = obj
        .keys()
        .find(|k| !top.contains(&k.as_str()) && !RULE_KEYS.contains(&k.as_str()))
    {
        let mut all: Vec<&str> = top.to_vec();
        all.extend(RULE_KEYS);
        return Err(bad(format!(
            "unknown field '{k}': accepted {}",
            all.join(", ")
        )));
    }
    serde_json::from_value(v).map_err(|e| bad(format!("invalid request: {e}")))
}

/// The plant of a request: `{"k": .., "h": .., "T": ..}` or `{"name": "seed-right"}`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSpec {
    /// A built-in plant: `seed-right` or `seed-left`.
    pub name: Option<String>,
    /// Static gain k \[(rad/s)/V\], finite and non-zero.
    pub k: Option<f64>,
    /// Dead time h \[s\], >= 0.
    pub h: Option<f64>,
    /// Time constant T \[s\], non-zero (T < 0: unstable plant).
    #[serde(rename = "T")]
    pub t: Option<f64>,
}

impl PlantSpec {
    /// The validated plant and its display name (`custom` for k, h, T, as the CLI says).
    pub fn resolve(&self) -> Result<(String, Fopdt), ApiError> {
        match (&self.name, self.k, self.h, self.t) {
            (Some(name), None, None, None) => Fopdt::builtin(name)
                .map(|p| (name.clone(), p))
                .map_err(|e| bad(format!("plant.name: {e}"))),
            (None, Some(k), Some(h), Some(t)) => Fopdt::new(k, h, t)
                .map(|p| ("custom".to_string(), p))
                .map_err(|e| bad(format!("invalid plant: {e}"))),
            _ => Err(bad(
                "plant: give {\"k\": K, \"h\": H, \"T\": T} (k != 0, h >= 0 s, T != 0 s) or \
                 {\"name\": \"seed-right\"|\"seed-left\"}",
            )),
        }
    }
}

/// Rule parameters shared by `/api/tune`, `/api/step` and `/api/region` (the CLI's flags of
/// the same names).
#[derive(Debug, Clone, Default, Deserialize)]
pub struct Rules {
    /// Lambda tuning's closed-loop time constant λ \[s\], > 0 (default 3T).
    pub lambda: Option<f64>,
    /// SIMC's closed-loop time constant τc \[s\], > 0 (default h).
    pub tau_c: Option<f64>,
    /// Manual proportional gain Kp \[V/(rad/s)\] (method manual).
    pub kp: Option<f64>,
    /// Manual integral gain Ki \[V/rad\] (method manual).
    pub ki: Option<f64>,
    /// Method fastest: largest overshoot allowed \[%\], >= 0 (default 0).
    pub max_overshoot: Option<f64>,
    /// Method fastest: largest Ms, > 1; method sigma: the largest decay with Ms at or below.
    pub max_ms: Option<f64>,
    /// Method fastest: gain tolerance \[%\] in [0, 50) (default 1).
    pub gain_tolerance: Option<f64>,
}

impl Rules {
    /// The methods named, as the CLI's `--method` list: `all` is the five rules (plus manual
    /// when gains are given), `fastest` must be named, and repeats anywhere in the list
    /// (after `all` is expanded) are dropped, the first kept.
    pub fn methods(&self, names: &[String], band: f64) -> Result<Vec<Method>, ApiError> {
        if names.len() > MAX_METHODS {
            return Err(bad(format!(
                "methods: at most {MAX_METHODS} names, got {}",
                names.len()
            )));
        }
        let gains = match (self.kp, self.ki) {
            (Some(kp), Some(ki)) => Some((kp, ki)),
            (None, None) => None,
            _ => return Err(bad("kp and ki go together: give both or neither")),
        };
        let spec = self.fastest_spec(band)?;
        let param = |m: Method| match m {
            Method::Lambda { .. } => Method::Lambda {
                lambda: self.lambda,
            },
            Method::Simc { .. } => Method::Simc { tau_c: self.tau_c },
            Method::Fastest(_) => Method::Fastest(spec),
            Method::Sigma => match self.max_ms {
                Some(max_ms) => Method::SigmaMs { max_ms },
                None => Method::Sigma,
            },
            m => m,
        };
        let mut out = Vec::new();
        for name in names.iter().map(|s| s.trim()).filter(|s| !s.is_empty()) {
            match name {
                "all" => {
                    out.extend(Method::all_rules().into_iter().map(param));
                    if let Some((kp, ki)) = gains {
                        out.push(Method::Manual { kp, ki });
                    }
                }
                "manual" => match gains {
                    Some((kp, ki)) => out.push(Method::Manual { kp, ki }),
                    None => {
                        return Err(bad(
                            "method 'manual' needs \"kp\" and \"ki\" (gains inside the stability region)",
                        ))
                    }
                },
                other => out.push(param(Method::parse_rule(other).map_err(bad)?)),
            }
        }
        if out.is_empty() {
            return Err(bad(
                "methods: none given: accepted sigma, lambda, haalman, simc, amigo, fastest, manual, all",
            ));
        }
        // Repeats anywhere in the list, after `all` is expanded, are one design each.
        Ok(tandem_tuning::dedup_methods(out))
    }

    fn fastest_spec(&self, band: f64) -> Result<FastestSpec, ApiError> {
        let max_overshoot = self.max_overshoot.unwrap_or(0.0);
        if !(max_overshoot.is_finite() && max_overshoot >= 0.0) {
            return Err(bad(format!(
                "max_overshoot must be a finite percentage >= 0, got {max_overshoot}"
            )));
        }
        let tol = self.gain_tolerance.unwrap_or(1.0);
        if !(tol.is_finite() && (0.0..50.0).contains(&tol)) {
            return Err(bad(format!(
                "gain_tolerance must be a percentage in [0, 50), got {tol}"
            )));
        }
        if let Some(m) = self.max_ms {
            if !(m.is_finite() && m > 1.0) {
                return Err(bad(format!("max_ms must be a finite number > 1, got {m}")));
            }
        }
        Ok(FastestSpec {
            max_overshoot_pct: max_overshoot,
            settling_band: band,
            max_ms: self.max_ms,
            gain_tolerance: tol / 100.0,
            uncertainty: None,
        })
    }
}

fn default_methods() -> Vec<String> {
    vec!["all".to_string()]
}

/// Body of `POST /api/tune` and `POST /api/step`.
#[derive(Debug, Clone, Deserialize)]
pub struct TuneRequest {
    /// The plant.
    pub plant: PlantSpec,
    /// Methods (default `["all"]`).
    #[serde(default = "default_methods")]
    pub methods: Vec<String>,
    /// Settling band, a fraction in (0, 1) (default 0.02).
    pub settling_band: Option<f64>,
    /// Rule parameters and manual gains.
    #[serde(flatten)]
    pub rules: Rules,
}

/// The analysis every tuning request shares: plant, options as the CLI's defaults, designs.
struct Analysed {
    name: String,
    ctx: PlantContext,
    opts: AnalysisOptions,
    m: MethodsAnalysis,
}

fn analyse_request(
    req: &TuneRequest,
    record: bool,
    stop: &AtomicBool,
) -> Result<Analysed, ApiError> {
    let (name, plant) = req.plant.resolve()?;
    let band = req.settling_band.unwrap_or(0.02);
    if !(band > 0.0 && band < 1.0) {
        return Err(bad(format!("settling_band must be in (0, 1), got {band}")));
    }
    let methods = req.rules.methods(&req.methods, band)?;
    // As the CLI without --duration/--dt/--control-period: 20 (h + |T|) at (h + |T|)/2000.
    let mut opts = AnalysisOptions {
        settling_band: band,
        record,
        ..AnalysisOptions::default()
    };
    opts.duration = Some(opts.effective(&plant).0);
    let ctx = PlantContext::new(&plant);
    let m = analyse_methods_until(&ctx, &methods, &opts, None, stop).map_err(tuning_error)?;
    Ok(Analysed { name, ctx, opts, m })
}

/// A library error as one line, constraints named by their JSON fields.
fn tuning_error(e: TuningError) -> ApiError {
    fn field(c: &'static str) -> &'static str {
        match c {
            "max_overshoot_pct" => "max_overshoot",
            other => other,
        }
    }
    let msg = match e {
        TuningError::Method { method, source } => match *source {
            TuningError::Infeasible { constraint, detail } => format!(
                "method '{method}': no stable PI meets the constraint {}: {detail}",
                field(constraint)
            ),
            other => format!("method '{method}': {other}"),
        },
        TuningError::Infeasible { constraint, detail } => format!(
            "no stable PI meets the constraint {}: {detail}",
            field(constraint)
        ),
        e @ TuningError::Cancelled { .. } => return cancelled(e),
        other => other.to_string(),
    };
    bad(msg)
}

/// A computation stopped by its flag (client gone, budget spent, server stopping): `503`.
/// The HTTP layer has usually answered already; this is for a direct caller.
fn cancelled(e: impl std::fmt::Display) -> ApiError {
    ApiError::new(503, format!("stopped before the end: {e}"))
}

/// `POST /api/tune`: what `tandem tune --json` prints for the same plant and methods.
pub fn tune(body: &[u8]) -> Result<String, ApiError> {
    tune_until(body, &AtomicBool::new(false))
}

/// [`tune`] that stops with `503` soon after `stop` is set.
pub fn tune_until(body: &[u8], stop: &AtomicBool) -> Result<String, ApiError> {
    let req: TuneRequest = parse_json(body, &["plant", "methods", "settling_band"])?;
    let a = analyse_request(&req, false, stop)?;
    let report = TuneReport::new(&a.name, &a.ctx, &a.m, &a.opts).map_err(tuning_error)?;
    json_text(&report).map_err(internal)
}

/// The decimated responses of one design in `/api/step`.
#[derive(Debug, Clone, Serialize)]
pub struct Series {
    /// Method name.
    pub method: tandem_tuning::rules::MethodName,
    /// Sample times \[s\] (a subset of the CLI's `step --csv` rows).
    pub t: Vec<f64>,
    /// Unit reference step: wheel speed \[rad/s\].
    pub y: Vec<f64>,
    /// Unit reference step: controller output \[V\].
    pub u: Vec<f64>,
    /// Unit load disturbance: wheel speed \[rad/s\].
    pub yd: Vec<f64>,
    /// Unit load disturbance: controller output \[V\].
    pub ud: Vec<f64>,
}

/// Every `stride`-th index of `0..n`, `stride` the smallest that keeps at most `max`.
fn stride_for(n: usize, max: usize) -> usize {
    n.div_ceil(max.max(1)).max(1)
}

fn series(a: &Analysis) -> Option<Series> {
    let n = a.servo.t.len().min(a.regulator.t.len());
    if n == 0 {
        return None;
    }
    let s = stride_for(n, MAX_CURVE_POINTS);
    let pick = |v: &[f64]| v[..n].iter().step_by(s).copied().collect::<Vec<_>>();
    Some(Series {
        method: a.report.method,
        t: pick(&a.servo.t),
        y: pick(&a.servo.y),
        u: pick(&a.servo.u),
        yd: pick(&a.regulator.y),
        ud: pick(&a.regulator.u),
    })
}

#[derive(Serialize)]
struct StepAnswer {
    #[serde(flatten)]
    report: StepReport,
    /// One entry per stable design.
    series: Vec<Series>,
}

/// `POST /api/step`: what `tandem step --json` prints, plus `series`: each stable design's
/// responses, at most [`MAX_CURVE_POINTS`] points per curve.
pub fn step(body: &[u8]) -> Result<String, ApiError> {
    step_until(body, &AtomicBool::new(false))
}

/// [`step`] that stops with `503` soon after `stop` is set.
pub fn step_until(body: &[u8], stop: &AtomicBool) -> Result<String, ApiError> {
    let req: TuneRequest = parse_json(body, &["plant", "methods", "settling_band"])?;
    let a = analyse_request(&req, true, stop)?;
    let report = StepReport::new(&a.name, &a.ctx.plant, &a.m);
    let series = a.m.analyses.iter().filter_map(series).collect();
    json_text(&StepAnswer { report, series }).map_err(internal)
}

/// Body of `POST /api/region`.
#[derive(Debug, Clone, Deserialize)]
pub struct RegionRequest {
    /// The plant.
    pub plant: PlantSpec,
    /// Decay levels σ >= 0 \[1/s\] (default 0, 25, 50, 75 and 95 % of σ*).
    pub sigma: Option<Vec<f64>>,
    /// Designs to mark (default `["all"]`; `[]` for none).
    #[serde(default = "default_methods")]
    pub methods: Vec<String>,
    /// Points on each boundary arc, 8 to 100000 (default 240).
    pub points: Option<usize>,
    /// Rule parameters and manual gains.
    #[serde(flatten)]
    pub rules: Rules,
}

/// `POST /api/region`: what `tandem region --json` prints.
pub fn region(body: &[u8]) -> Result<String, ApiError> {
    region_until(body, &AtomicBool::new(false))
}

/// [`region`] that stops with `503` soon after `stop` is set.
pub fn region_until(body: &[u8], stop: &AtomicBool) -> Result<String, ApiError> {
    let req: RegionRequest = parse_json(body, &["plant", "sigma", "methods", "points"])?;
    let (name, plant) = req.plant.resolve()?;
    let levels = match &req.sigma {
        Some(l) => {
            if l.is_empty() || l.len() > MAX_LEVELS {
                return Err(bad(format!(
                    "sigma: give 1 to {MAX_LEVELS} decay levels, got {}",
                    l.len()
                )));
            }
            if let Some(v) = l.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(bad(format!(
                    "sigma: decay levels must be finite and >= 0 (1/s), got {v}"
                )));
            }
            l.clone()
        }
        None => default_region_levels(&plant),
    };
    let points = req.points.unwrap_or(240);
    if levels.len().saturating_mul(points) > MAX_REGION_VERTICES {
        return Err(bad(format!(
            "points x levels = {} x {} is above the bound of {MAX_REGION_VERTICES} boundary \
             points per answer: ask for fewer points or levels",
            points,
            levels.len()
        )));
    }
    let names: Vec<String> = req
        .methods
        .iter()
        .filter(|s| !s.trim().is_empty())
        .cloned()
        .collect();
    let methods = if names.is_empty() {
        Vec::new()
    } else {
        req.rules.methods(&names, 0.02)?
    };
    let strict = names.len() == 1 && names[0].trim() != "all";
    let report = RegionReport::new_until(&name, &plant, &levels, points, &methods, strict, stop)
        .map_err(tuning_error)?;
    json_text(&report).map_err(internal)
}

/// Options of `POST /api/identify`, from the query string (the CLI's flags of the same
/// names).
#[derive(Debug, Clone, Default)]
pub struct IdentifyQuery {
    params: BTreeMap<String, String>,
}

impl IdentifyQuery {
    /// Parse `a=1&b=2` (percent-decoded, `+` as space); unknown keys are refused.
    pub fn parse(query: Option<&str>) -> Result<Self, ApiError> {
        const KNOWN: [&str; 12] = [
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
            "series",
        ];
        let mut params = BTreeMap::new();
        for pair in query.unwrap_or("").split('&').filter(|p| !p.is_empty()) {
            let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
            let (k, v) = (decode(k)?, decode(v)?);
            if !KNOWN.contains(&k.as_str()) {
                return Err(bad(format!(
                    "unknown query parameter '{k}': accepted {}",
                    KNOWN.join(", ")
                )));
            }
            if params.insert(k.clone(), v).is_some() {
                return Err(bad(format!("query parameter '{k}' given twice")));
            }
        }
        Ok(Self { params })
    }

    fn text(&self, key: &str, default: &str) -> String {
        self.params
            .get(key)
            .cloned()
            .unwrap_or_else(|| default.to_string())
    }

    fn number<T: std::str::FromStr>(&self, key: &str, default: T) -> Result<T, ApiError> {
        match self.params.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse()
                .map_err(|_| bad(format!("{key}: '{v}' is not a whole number"))),
        }
    }

    fn flag(&self, key: &str) -> Result<bool, ApiError> {
        match self.params.get(key).map(String::as_str) {
            None | Some("0" | "false") => Ok(false),
            Some("" | "1" | "true") => Ok(true),
            Some(v) => Err(bad(format!("{key}: '{v}' is not 1, 0, true or false"))),
        }
    }
}

fn decode(s: &str) -> Result<String, ApiError> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'+' => out.push(b' '),
            b'%' => {
                let hex = b
                    .get(i + 1..i + 3)
                    .and_then(|h| std::str::from_utf8(h).ok())
                    .and_then(|h| u8::from_str_radix(h, 16).ok())
                    .ok_or_else(|| bad("query: bad percent escape"))?;
                out.push(hex);
                i += 2;
            }
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8(out).map_err(|_| bad("query: not UTF-8"))
}

fn unit(key: &str, v: String) -> Result<String, ApiError> {
    if v.is_empty() || v.chars().count() > 32 || v.chars().any(char::is_control) {
        return Err(bad(format!(
            "{key}: a unit label must be 1 to 32 printable characters"
        )));
    }
    Ok(v)
}

/// Measured and model output of an identification, decimated (`/api/identify?series=1`).
#[derive(Debug, Clone, Serialize)]
pub struct FitSeries {
    /// Sample times \[time unit\].
    pub t: Vec<f64>,
    /// Input \[input unit\].
    pub u: Vec<f64>,
    /// Measured output \[output unit\].
    pub y: Vec<f64>,
    /// Model output \[output unit\].
    pub model: Vec<f64>,
}

#[derive(Serialize)]
struct IdentifyAnswer<'a> {
    #[serde(flatten)]
    id: &'a Identification,
    fit_series: FitSeries,
}

/// `POST /api/identify`: the CSV body identified as `tandem identify FILE --json` does (same
/// defaults; the query string takes the CLI's flags: `time_col`, `input_col`, `output_col`,
/// the three `*_unit`, `swarm`, `iterations`, `seed`, `bounds`, `no_refine`). With
/// `series=1` the answer also holds `fit_series`, the data and the model output decimated to
/// [`MAX_CURVE_POINTS`].
pub fn identify_csv(body: &[u8], query: Option<&str>) -> Result<String, ApiError> {
    let q = IdentifyQuery::parse(query)?;
    let cols = Columns {
        time: q.text("time_col", "time"),
        input: q.text("input_col", "input"),
        output: q.text("output_col", "output"),
    };
    let units = Units {
        time: unit("time_unit", q.text("time_unit", "s"))?,
        input: unit("input_unit", q.text("input_unit", "V"))?,
        output: unit("output_unit", q.text("output_unit", "rad/s"))?,
    };
    let bounds = match q.params.get("bounds") {
        Some(s) => Bounds::parse(s).map_err(|e| bad(format!("bounds: {e}")))?,
        None => Bounds::default(),
    };
    let defaults = PsoOptions::default();
    let opts = IdentOptions {
        pso: PsoOptions {
            swarm: q.number("swarm", defaults.swarm)?,
            iterations: q.number("iterations", defaults.iterations)?,
            seed: q.number("seed", defaults.seed)?,
            ..defaults
        },
        bounds,
        refine: !q.flag("no_refine")?,
        units,
    };
    let with_series = q.flag("series")?;
    tandem_ident::identify::check_swarm(&opts.pso, 10).map_err(|e| bad(format!("swarm: {e}")))?;
    cols.check().map_err(bad)?;
    let data = Dataset::from_csv_bytes(body, "request body", &cols).map_err(bad)?;
    let id = identify(&data, &opts, |_, _| {})
        .map_err(|e| bad(format!("identification failed: {e}")))?;
    if !with_series {
        return json_text(&id).map_err(internal);
    }
    let n = data.len().min(id.fitted.len());
    let s = stride_for(n, MAX_CURVE_POINTS);
    let pick = |v: &[f64]| v[..n].iter().step_by(s).copied().collect::<Vec<_>>();
    let fit_series = FitSeries {
        t: pick(data.t()),
        u: pick(data.u()),
        y: pick(data.y()),
        model: pick(&id.fitted),
    };
    json_text(&IdentifyAnswer {
        id: &id,
        fit_series,
    })
    .map_err(internal)
}

/// One robot's decimated path in `/api/simulate`.
#[derive(Debug, Clone, Serialize)]
pub struct RobotPath {
    /// Robot name.
    pub name: String,
    /// Point P x \[m\].
    pub x: Vec<f64>,
    /// Point P y \[m\].
    pub y: Vec<f64>,
    /// Heading \[rad\].
    pub phi: Vec<f64>,
    /// Desired point x \[m\] (fleets; empty for a pair, whose reference is the formation's).
    pub x_d: Vec<f64>,
    /// Desired point y \[m\] (fleets).
    pub y_d: Vec<f64>,
}

/// One error curve in `/api/simulate`.
#[derive(Debug, Clone, Serialize)]
pub struct ErrorCurve {
    /// What it is, e.g. `x_C` or a robot's name.
    pub name: String,
    /// Its unit (`m` or `rad`).
    pub unit: &'static str,
    /// Values, one per time sample.
    pub values: Vec<f64>,
}

/// The decimated timeseries of a run (at most [`MAX_CURVE_POINTS`] samples).
#[derive(Debug, Clone, Serialize)]
pub struct Timeseries {
    /// Sample times \[s\].
    pub t: Vec<f64>,
    /// Each robot's path.
    pub robots: Vec<RobotPath>,
    /// Tracking errors: `x_C, y_C, D` \[m\] and `Phi_C` \[rad\] for a pair, `|P_d − P|` \[m\]
    /// per robot for a fleet.
    pub errors: Vec<ErrorCurve>,
}

#[derive(Serialize)]
struct SimulateAnswer {
    summary: RunReport,
    timeseries: Timeseries,
}

fn pair_series(names: &[String], rows: &[OwnedSample]) -> Timeseries {
    let robot = |i: usize| RobotPath {
        name: names
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("robot {i}")),
        x: rows.iter().map(|s| s.robots[i].x).collect(),
        y: rows.iter().map(|s| s.robots[i].y).collect(),
        phi: rows.iter().map(|s| s.robots[i].phi).collect(),
        x_d: Vec::new(),
        y_d: Vec::new(),
    };
    let err = |j: usize, name: &str, unit| ErrorCurve {
        name: name.to_string(),
        unit,
        values: rows
            .iter()
            .map(|s| s.pair.map_or(0.0, |p| p.error[j]))
            .collect(),
    };
    Timeseries {
        t: rows.iter().map(|s| s.t).collect(),
        robots: vec![robot(0), robot(1)],
        errors: vec![
            err(0, "x_C", "m"),
            err(1, "y_C", "m"),
            err(2, "D", "m"),
            err(3, "Phi_C", "rad"),
        ],
    }
}

fn fleet_series(names: &[String], rows: &[OwnedSample]) -> Timeseries {
    let n = rows.first().map_or(0, |r| r.robots.len());
    let name = |i: usize| {
        names
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("robot {i}"))
    };
    let col = |i: usize, f: fn(&RobotSample) -> f64| {
        rows.iter()
            .map(|r| r.robots.get(i).map_or(0.0, f))
            .collect::<Vec<_>>()
    };
    Timeseries {
        t: rows.iter().map(|r| r.t).collect(),
        robots: (0..n)
            .map(|i| RobotPath {
                name: name(i),
                x: col(i, |r| r.x),
                y: col(i, |r| r.y),
                phi: col(i, |r| r.phi),
                x_d: col(i, |r| r.x_d),
                y_d: col(i, |r| r.y_d),
            })
            .collect(),
        errors: (0..n)
            .map(|i| ErrorCurve {
                name: name(i),
                unit: "m",
                values: col(i, |r| (r.x_d - r.x).hypot(r.y_d - r.y)),
            })
            .collect(),
    }
}

/// Where a scenario sent in a request body came from, in `summary.scenario`.
pub const SCENARIO_SOURCE: &str = "request body";

/// `POST /api/simulate`: the scenario TOML body run as `tandem simulate FILE --json` runs it
/// (`summary`: the same report, `scenario` = [`SCENARIO_SOURCE`]), plus `timeseries`, at most
/// [`MAX_CURVE_POINTS`] samples. Nothing is written anywhere.
pub fn simulate(body: &[u8]) -> Result<String, ApiError> {
    simulate_until(body, |_| Ok(()), &AtomicBool::new(false))
}

/// [`simulate`] that first asks `admit` whether the validated scenario may run (the server's
/// cost caps, [`crate::guard`]) and stops with `503` soon after `stop` is set.
pub fn simulate_until(
    body: &[u8],
    admit: impl FnOnce(&ValidScenario) -> Result<(), ApiError>,
    stop: &AtomicBool,
) -> Result<String, ApiError> {
    let text = std::str::from_utf8(body).map_err(|_| bad("the scenario is not UTF-8 text"))?;
    let valid = Scenario::parse(text)
        .and_then(|s| s.validate())
        .map_err(|e| bad(format!("scenario: {e}")))?;
    admit(&valid)?;
    let sim_err = |e: tandem_run::RunError| match e {
        tandem_run::RunError::Simulation(tandem_robot::RobotError::Cancelled { .. }) => {
            cancelled(e)
        }
        e => bad(format!("simulation failed: {e}")),
    };
    // Thinned keeps `capacity` rows plus the last.
    let cap = MAX_CURVE_POINTS - 1;
    let mut plot = Decimated::new(cap);
    let summary =
        tandem_run::run_until(&valid, SCENARIO_SOURCE, &mut plot, |_| {}, stop).map_err(sim_err)?;
    let names: Vec<String> = summary
        .summary
        .robots
        .iter()
        .map(|b| b.name.clone())
        .collect();
    let rows = plot.into_samples();
    let timeseries = if summary.summary.pair().is_some() {
        pair_series(&names, &rows)
    } else {
        fleet_series(&names, &rows)
    };
    json_text(&SimulateAnswer {
        summary,
        timeseries,
    })
    .map_err(internal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stride_keeps_at_most_max_points() {
        for n in [1, 2, 1999, 2000, 2001, 40001, 1_000_000] {
            let s = stride_for(n, MAX_CURVE_POINTS);
            let kept = (0..n).step_by(s).count();
            assert!(
                kept <= MAX_CURVE_POINTS && kept >= MAX_CURVE_POINTS.min(n) / 2,
                "{n}"
            );
        }
    }

    #[test]
    fn query_is_decoded_and_checked() {
        let q = IdentifyQuery::parse(Some("time_col=t+s&output_col=w%2Fr&series=1")).unwrap();
        assert_eq!(q.text("time_col", ""), "t s");
        assert_eq!(q.text("output_col", ""), "w/r");
        assert!(q.flag("series").unwrap());
        assert!(IdentifyQuery::parse(Some("nope=1")).is_err());
        assert!(IdentifyQuery::parse(Some("seed=1&seed=2")).is_err());
        assert!(IdentifyQuery::parse(Some("seed=%G1")).is_err());
    }

    #[test]
    fn plant_spec_names_the_problem() {
        let p: PlantSpec = serde_json::from_str(r#"{"k": 1, "h": -1, "T": 1}"#).unwrap();
        let e = p.resolve().unwrap_err();
        assert!(e.message.contains("h"), "{}", e.message);
        let p: PlantSpec = serde_json::from_str(r#"{"name": "seed-right"}"#).unwrap();
        assert_eq!(p.resolve().unwrap().0, "seed-right");
        let p: PlantSpec = serde_json::from_str(r#"{"k": 1}"#).unwrap();
        assert!(p.resolve().is_err());
    }
}
