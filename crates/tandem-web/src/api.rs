//! The JSON API, as plain functions from a request body to a response body: the HTTP layer
//! ([`crate::router`]) only moves bytes. Every number comes from the same library call and the
//! same report struct as the CLI's `--json` output, printed by the same [`json_text`].
//!
//! Units: SI and radians throughout (k in (rad/s)/V, h and T in s, Kp in V/(rad/s), Ki in
//! V/rad, σ in 1/s).

use std::sync::atomic::AtomicBool;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use tandem_ident::{identify, Dataset, Identification};
use tandem_request::{AnalysisRequest, DesignRequest, IdentifyRequest, PlantRequest, RequestError};
use tandem_robot::engine::{OwnedSample, RobotSample};
use tandem_run::{Decimated, RunReport};
use tandem_scenario::{Scenario, ValidScenario};
use tandem_tuning::analysis::{Analysis, PlantContext};
use tandem_tuning::pipeline::{
    analyse_methods_until, MethodsAnalysis, RegionReport, StepReport, TuneReport,
};
use tandem_tuning::{AnalysisOptions, Method, TuningError};

use crate::ApiError;

/// Most points per curve in the responses of `/api/step`, `/api/simulate` and the fit of
/// `/api/identify?series=1`.
pub const MAX_CURVE_POINTS: usize = 2000;

/// Most decay levels in one `/api/region` request.
pub use tandem_request::MAX_LEVELS;

/// Most methods in one request.
pub const MAX_METHODS: usize = 16;

/// Most boundary points in one `/api/region` answer (levels × `points`): about 40 MB of JSON.
pub use tandem_request::MAX_REGION_VERTICES;

/// A report as the CLI prints it with `--json` and the API answers: the one formatter,
/// [`tandem_json::to_text`] (pretty, keys sorted at every level, a final newline).
pub fn json_text<T: Serialize>(report: &T) -> Result<String, serde_json::Error> {
    tandem_json::to_text(report)
}

fn bad(msg: impl std::fmt::Display) -> ApiError {
    ApiError::bad_request(msg.to_string())
}

fn internal(e: impl std::fmt::Display) -> ApiError {
    ApiError::internal(e.to_string())
}

/// Parse a JSON object body into `T` (a leading BOM skipped, a key given twice refused),
/// refusing keys outside `top`, [`DesignRequest::KEYS`] and, with `analysis`,
/// [`AnalysisRequest::KEYS`]; every error is one line naming the field.
fn parse_json<T: DeserializeOwned>(
    body: &[u8],
    top: &[&str],
    analysis: bool,
) -> Result<T, ApiError> {
    if body.iter().all(u8::is_ascii_whitespace) {
        return Err(bad("empty body: send a JSON object"));
    }
    let text = std::str::from_utf8(body).map_err(|_| bad("the body is not UTF-8 text"))?;
    let v: serde_json::Value =
        tandem_json::from_text(text).map_err(|e| bad(format!("invalid JSON: {e}")))?;
    let Some(obj) = v.as_object() else {
        return Err(bad("the body must be a JSON object"));
    };
    let mut all: Vec<&str> = top.to_vec();
    all.extend(DesignRequest::KEYS);
    if analysis {
        all.extend(AnalysisRequest::KEYS);
    }
    if let Some(k) = obj.keys().find(|k| !all.contains(&k.as_str())) {
        return Err(bad(format!(
            "unknown field '{k}': accepted {}",
            all.join(", ")
        )));
    }
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if path == "." {
            bad(format!("invalid request: {inner}"))
        } else {
            bad(format!("{path}: {inner}"))
        }
    })
}

/// The plant of a request (the library's request type): `{"k": .., "h": .., "T": ..}` or
/// `{"name": "seed-right"}`.
pub type PlantSpec = PlantRequest;

fn request_error(e: RequestError) -> ApiError {
    bad(e.to_string())
}

fn default_methods() -> Vec<String> {
    vec!["all".to_string()]
}

/// Body of `POST /api/tune` and `POST /api/step`: the library's request types, as the CLI
/// flattens them into its flags.
#[derive(Debug, Clone, Deserialize)]
pub struct TuneRequest {
    /// The plant.
    pub plant: PlantRequest,
    /// Methods (default `["all"]`).
    #[serde(default = "default_methods")]
    pub methods: Vec<String>,
    /// Rule parameters, manual gains, constraints and uncertainty.
    #[serde(flatten)]
    pub design: DesignRequest,
    /// Horizon, recording, settling band and control period.
    #[serde(flatten)]
    pub analysis: AnalysisRequest,
}

impl TuneRequest {
    /// The methods asked for, the box-free `fastest` constraints applied (for admission).
    pub fn methods(&self) -> Result<Vec<Method>, RequestError> {
        let names: Vec<&str> = self.methods.iter().map(String::as_str).collect();
        check_method_count(names.len())?;
        self.design
            .methods(&names, self.analysis.settling_band, None)
    }
}

/// A method list longer than [`MAX_METHODS`] is refused before it is expanded.
fn check_method_count(n: usize) -> Result<(), RequestError> {
    if n > MAX_METHODS {
        return Err(tandem_request::METHODS.error(format!("at most {MAX_METHODS} names, got {n}")));
    }
    Ok(())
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
    let (name, plant) = req.plant.resolve().map_err(request_error)?;
    let mut opts = req
        .analysis
        .options_for(&plant, record)
        .map_err(request_error)?;
    opts.round_digits = req.design.round_digits;
    let names: Vec<&str> = req.methods.iter().map(String::as_str).collect();
    check_method_count(names.len()).map_err(request_error)?;
    let pbox = req.design.plant_box(&plant, None).map_err(request_error)?;
    let methods = req
        .design
        .methods(&names, opts.settling_band, pbox)
        .map_err(request_error)?;
    let ctx = PlantContext::new(&plant);
    let m =
        analyse_methods_until(&ctx, &methods, &opts, pbox.as_ref(), stop).map_err(tuning_error)?;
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
    let req: TuneRequest = parse_json(body, &["plant", "methods"], true)?;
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
    let req: TuneRequest = parse_json(body, &["plant", "methods"], true)?;
    let a = analyse_request(&req, true, stop)?;
    let report = StepReport::new(&a.name, &a.ctx.plant, &a.m);
    let series = a.m.analyses.iter().filter_map(series).collect();
    json_text(&StepAnswer { report, series }).map_err(internal)
}

/// Body of `POST /api/region`.
#[derive(Debug, Clone, Deserialize)]
pub struct RegionRequest {
    /// The plant.
    pub plant: PlantRequest,
    /// Designs to mark (default `["all"]`; `[]` for none).
    #[serde(default = "default_methods")]
    pub methods: Vec<String>,
    /// Decay levels `sigma` \[1/s\] and `points` per boundary arc.
    #[serde(flatten)]
    pub region: tandem_request::RegionRequest,
    /// Rule parameters and manual gains.
    #[serde(flatten)]
    pub design: DesignRequest,
}

impl RegionRequest {
    /// The designs to mark (none for an empty list).
    pub fn methods(&self) -> Result<Vec<Method>, RequestError> {
        let names: Vec<&str> = self
            .methods
            .iter()
            .map(String::as_str)
            .filter(|s| !s.trim().is_empty())
            .collect();
        check_method_count(names.len())?;
        if names.is_empty() {
            return Ok(Vec::new());
        }
        self.design.methods(&names, 0.02, None)
    }
}

/// `POST /api/region`: what `tandem region --json` prints.
pub fn region(body: &[u8]) -> Result<String, ApiError> {
    region_until(body, &AtomicBool::new(false))
}

/// [`region`] that stops with `503` soon after `stop` is set.
pub fn region_until(body: &[u8], stop: &AtomicBool) -> Result<String, ApiError> {
    let req: RegionRequest = parse_json(body, &["plant", "sigma", "methods", "points"], false)?;
    let (name, plant) = req.plant.resolve().map_err(request_error)?;
    let levels = req.region.levels(&plant).map_err(request_error)?;
    let points = req.region.points;
    let methods = req.methods().map_err(request_error)?;
    let names: Vec<&str> = req
        .methods
        .iter()
        .map(|s| s.trim())
        .filter(|s| !s.is_empty())
        .collect();
    let strict = names.len() == 1 && names[0] != "all";
    let report = RegionReport::new_until(&name, &plant, &levels, points, &methods, strict, stop)
        .map_err(tuning_error)?;
    json_text(&report).map_err(internal)
}

/// Options of `POST /api/identify`, from the query string through `serde_urlencoded`: the
/// library's [`IdentifyRequest`] (the CLI's flags of the same names) and `series`.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct IdentifyQuery {
    /// The identification options.
    #[serde(flatten)]
    pub options: IdentifyRequest,
    /// Also answer the data and the model output, decimated (`fit_series`).
    #[serde(default, deserialize_with = "tandem_request::lenient::flag")]
    pub series: bool,
}

impl IdentifyQuery {
    /// Parse `a=1&b=2` (percent-decoded, `+` as space); unknown and repeated keys are
    /// refused.
    pub fn parse(query: Option<&str>) -> Result<Self, ApiError> {
        let q = query.unwrap_or("");
        let pairs: Vec<(String, String)> =
            serde_urlencoded::from_str(q).map_err(|e| bad(format!("query: {e}")))?;
        let mut seen: Vec<&str> = Vec::new();
        for (k, _) in &pairs {
            if !IdentifyRequest::KEYS.contains(&k.as_str()) && k != "series" {
                return Err(bad(format!(
                    "unknown query parameter '{k}': accepted {}, series",
                    IdentifyRequest::KEYS.join(", ")
                )));
            }
            if seen.contains(&k.as_str()) {
                return Err(bad(format!("query parameter '{k}' given twice")));
            }
            seen.push(k);
            // Each value on its own first, so that an error names its parameter (the
            // flattened options are read from a buffer that keeps no path).
            let one = serde_urlencoded::to_string([(k, &pairs[seen.len() - 1].1)])
                .map_err(|e| bad(format!("query: {e}")))?;
            serde_urlencoded::from_str::<Self>(&one).map_err(|e| bad(format!("{k}: {e}")))?;
        }
        serde_urlencoded::from_str(q).map_err(|e| bad(format!("query: {e}")))
    }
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
    let (cols, opts) = q.options.resolve().map_err(request_error)?;
    let with_series = q.series;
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
        let q =
            IdentifyQuery::parse(Some("time_col=t+s&output_col=w%2Fr&series=1&swarm=16")).unwrap();
        assert_eq!(q.options.time_col, Some("t s".into()));
        assert_eq!(q.options.output_col, Some("w/r".into()));
        assert_eq!(q.options.swarm, 16);
        assert!(q.series);
        assert!(!IdentifyQuery::parse(None).unwrap().series);
        assert!(IdentifyQuery::parse(Some("swarm=x")).is_err());
        assert!(IdentifyQuery::parse(Some("nope=1")).is_err());
        assert!(IdentifyQuery::parse(Some("seed=1&seed=2")).is_err());
        assert!(IdentifyQuery::parse(Some("seed=%G1")).is_err());
    }

    #[test]
    fn plant_spec_names_the_problem() {
        let p: PlantSpec = serde_json::from_str(r#"{"k": 1, "h": -1, "T": 1}"#).unwrap();
        let e = p.resolve().unwrap_err().to_string();
        assert!(e.contains("--h / plant.h"), "{e}");
        let p: PlantSpec = serde_json::from_str(r#"{"name": "seed-right"}"#).unwrap();
        assert_eq!(p.resolve().unwrap().0, "seed-right");
        let p: PlantSpec = serde_json::from_str(r#"{"k": 1}"#).unwrap();
        assert!(p.resolve().is_err());
    }
}
