//! tandem for people who embed it: every library under one name, and a [`prelude`].
//!
//! | module | crate | what |
//! |---|---|---|
//! | [`pi`] | `tandem-pi` | PI gains and the digital PI (no_std) |
//! | [`plant`] | `tandem-plant` | FOPDT plants `k e^{-hs}/(Ts+1)`, exact-delay responses, uncertainty |
//! | [`spectrum`] | `tandem-spectrum` | roots of quasi-polynomials, argument principle |
//! | [`tuning`] | `tandem-tuning` | PI-sigma, lambda, Haalman, SIMC, AMIGO, fastest, regions, margins |
//! | [`ident`] | `tandem-ident` | identification from measured data (scan, PSO, LM) |
//! | [`bag`] | `tandem-bag` | ROS 2 bags (MCAP): read and write, CDR |
//! | [`robot`] | `tandem-robot` | robot kinds, formation laws, safety filter, the engine |
//! | [`scenario`] | `tandem-scenario` | scenario files and their validation |
//! | [`run`] | `tandem-run` | runs, sinks, reports, figures, Monte Carlo |
//! | [`report`] | `tandem-report` | SVG plots and HTML |
//! | [`json`] | `tandem-json` | the JSON text of reports: schema tags, formatter, strict reading |
//!
//! Units are SI and radians everywhere: volts in, rad/s out, seconds, metres.
//!
//! Identify a wheel from a step record, tune its PI and fly the built-in pair on it (the
//! `quickstart` example, `cargo run -p tandem --example quickstart`):
//!
//! ```
//! use tandem::prelude::*;
//!
//! let truth = Fopdt::seed_right();
//! let data = synthesize(&SynthSpec { noise: 0.01, ..SynthSpec::step(truth) })?;
//! let id = identify(&data, &IdentOptions::default(), |_, _| {})?;
//! let design = tune(&id.plant, &Method::Sigma)?;
//! assert!((id.plant.h() - truth.h()).abs() < 2e-3 && design.gains.kp() > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub use tandem_bag as bag;
pub use tandem_ident as ident;
pub use tandem_json as json;
pub use tandem_pi as pi;
pub use tandem_plant as plant;
pub use tandem_report as report;
pub use tandem_robot as robot;
pub use tandem_run as run;
pub use tandem_scenario as scenario;
pub use tandem_spectrum as spectrum;
pub use tandem_tuning as tuning;

/// The names most programs need: plants and gains, identification, tuning, scenarios, runs.
pub mod prelude {
    pub use tandem_ident::synth::{synthesize, SynthSpec};
    pub use tandem_ident::{identify, Columns, Dataset, IdentOptions, Identification};
    pub use tandem_pi::PiGains;
    pub use tandem_plant::{BoxSpread, Fopdt, PlantBox, Uncertainty, UncertaintySpec};
    pub use tandem_robot::engine::Discard;
    pub use tandem_robot::{FormationController, LawName, Summary};
    pub use tandem_run::monte_carlo::{monte_carlo, MonteCarloReport};
    pub use tandem_run::{run, RunReport};
    pub use tandem_scenario::{RobotKind, Scenario, ValidScenario};
    pub use tandem_tuning::analysis::{analyse, AnalysisOptions, PlantContext};
    pub use tandem_tuning::pipeline::TuneReport;
    pub use tandem_tuning::rules::{tune, MethodName};
    pub use tandem_tuning::Method;
}
