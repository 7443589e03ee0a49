//! Monte Carlo studies (`tandem simulate --monte-carlo N`'s `monte_carlo.json`), whole or in
//! shards of run indices that any executor can run and [`monte_carlo_assemble`] joins into
//! the same report.

use anyhow::{bail, Context};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tandem_plant::Uncertainty;
use tandem_run::monte_carlo::{McShard, BUDGET_ROBOT_STEPS};
use tandem_scenario::{Scenario, ValidScenario};

use crate::options::Kw;
use crate::{interruptible, report_to_py, scenario_text};

/// A study's inputs, checked as `simulate --monte-carlo` checks them.
struct Study {
    scenario: Scenario,
    nominal: ValidScenario,
    spread: Uncertainty,
    runs: usize,
    seed: u64,
}

/// What `options` hold: `uncertainty` (required), `from` (an identification JSON, for `cov`
/// and `ci95`), `force` (above the budget).
struct StudyOptions {
    uncertainty: Option<String>,
    from: Option<std::path::PathBuf>,
    force: bool,
}

fn study_options(options: &Bound<'_, PyDict>) -> PyResult<StudyOptions> {
    let mut kw = Kw::new(options)?;
    let o = StudyOptions {
        uncertainty: kw.string("uncertainty")?,
        from: kw.string("from")?.map(Into::into),
        force: kw.bool("force")?.unwrap_or(false),
    };
    kw.finish()?;
    Ok(o)
}

/// The CLI's `monte_carlo` checks (commands/simulate.rs), in its words.
fn study(
    kind: &str,
    payload: &str,
    sets: &[String],
    runs: usize,
    seed: u64,
    o: &StudyOptions,
) -> anyhow::Result<Study> {
    let spec = o.uncertainty.as_deref().context(
        "--monte-carlo needs --uncertainty, e.g. --uncertainty k=10%,h=20%,T=20% (or cov or ci95 \
         with --from ident.json)",
    )?;
    if o.from.is_some() && !matches!(spec.trim(), "ci95" | "cov") {
        bail!("--from is used only with --uncertainty cov or ci95");
    }
    let spread = crate::plant_args::uncertainty(spec.trim(), o.from.as_deref())?;
    let (_, text) = scenario_text(kind, payload)?;
    let scenario = Scenario::parse_with_overrides(&text, sets)?;
    tandem_run::monte_carlo::check_runs(runs).context("--monte-carlo")?;
    let nominal = scenario.validate()?;
    let cost = tandem_run::monte_carlo::study_cost(&nominal, runs);
    if cost > BUDGET_ROBOT_STEPS && !o.force {
        bail!(
            "--monte-carlo {runs}: {runs} runs x {} robot-steps = {cost:.2e} robot-steps, above the \
             budget of {BUDGET_ROBOT_STEPS:.0e} (about 75 s for the default pair on 2 cores); pass --force to \
             run it anyway, or use fewer runs",
            tandem_run::monte_carlo::study_cost(&nominal, 1)
        );
    }
    Ok(Study {
        scenario,
        nominal,
        spread,
        runs,
        seed,
    })
}

/// The whole study: `monte_carlo.json` of `tandem simulate --monte-carlo RUNS --seed SEED`.
#[pyfunction]
#[pyo3(signature = (kind, payload, sets, runs, seed, options))]
fn monte_carlo<'py>(
    py: Python<'py>,
    kind: &str,
    payload: &str,
    sets: Vec<String>,
    runs: usize,
    seed: u64,
    options: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyAny>> {
    let o = study_options(options)?;
    let (kind, payload) = (kind.to_string(), payload.to_string());
    let r = interruptible(py, move |stop| {
        let s = study(&kind, &payload, &sets, runs, seed, &o)?;
        tandem_run::monte_carlo::monte_carlo_until(
            &s.scenario,
            s.runs,
            s.seed,
            s.spread,
            |_| {},
            stop,
        )
        .context("--monte-carlo")
    })?;
    report_to_py(py, &r)
}

/// The runs `start..end` of the study (a dict: `per_run`, `redrawn`).
#[pyfunction]
#[pyo3(signature = (kind, payload, sets, runs, seed, options, start, end))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo_shard<'py>(
    py: Python<'py>,
    kind: &str,
    payload: &str,
    sets: Vec<String>,
    runs: usize,
    seed: u64,
    options: &Bound<'py, PyDict>,
    start: usize,
    end: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let o = study_options(options)?;
    let (kind, payload) = (kind.to_string(), payload.to_string());
    let shard = interruptible(py, move |stop| {
        let s = study(&kind, &payload, &sets, runs, seed, &o)?;
        tandem_run::monte_carlo::monte_carlo_shard_until(
            &s.scenario,
            start..end,
            s.runs,
            s.seed,
            &s.spread,
            |_| {},
            stop,
        )
        .context("--monte-carlo")
    })?;
    report_to_py(py, &shard)
}

/// The study's report from the shards (JSON text of a list of shard dicts) that hold every
/// run once; `compute_time_s` is the wall time the caller measured.
#[pyfunction]
#[pyo3(signature = (kind, payload, sets, runs, seed, options, shards_json, compute_time_s))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo_assemble<'py>(
    py: Python<'py>,
    kind: &str,
    payload: &str,
    sets: Vec<String>,
    runs: usize,
    seed: u64,
    options: &Bound<'py, PyDict>,
    shards_json: &str,
    compute_time_s: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let o = study_options(options)?;
    let (kind, payload, shards_json) = (
        kind.to_string(),
        payload.to_string(),
        shards_json.to_string(),
    );
    let r = interruptible(py, move |_| {
        let s = study(&kind, &payload, &sets, runs, seed, &o)?;
        let shards: Vec<McShard> =
            serde_json::from_str(&shards_json).context("monte carlo shards")?;
        tandem_run::monte_carlo::assemble(
            &s.nominal,
            s.runs,
            s.seed,
            s.spread,
            shards,
            compute_time_s,
        )
        .context("--monte-carlo")
    })?;
    report_to_py(py, &r)
}

/// Add this module's functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo_shard, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo_assemble, m)?)?;
    Ok(())
}
