//! `tandem`: PI velocity-loop design and analysis for the wheels of mobile robots.
//!
//! The only crate of the workspace that prints or exits. Every error becomes one line on
//! stderr and exit status 2; results go to stdout or to the files the user names.

// Doc comments here are clap's help texts: `[s]` is a unit and `y_<m>` a column pattern.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

mod commands;
mod figures;
mod plant_args;
mod table;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Fastest-with-no-overshoot PI design for wheeled robots (SI units, radians).
#[derive(Parser, Debug)]
#[command(name = "tandem", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Tune PI controllers for a FOPDT wheel plant and analyse each design exactly.
    Tune(commands::tune::Args),
    /// Stability regions in the (Kp, Ki) plane with decay-rate level curves (D-partition).
    Region(commands::region::Args),
    /// Step and load-disturbance responses of several designs, compared.
    Step(commands::step::Args),
    /// Rightmost closed-loop roots for given gains (exact in the delay).
    Roots(commands::roots::Args),
    /// Identify k, h, T of a FOPDT wheel plant from a measured CSV (PSO + refinement).
    Identify(commands::identify::Args),
    /// Write synthetic input/output data of a known plant as CSV.
    Synth(commands::synth::Args),
    /// Simulate the two-robot formation cascade from a scenario file (or the built-in default).
    Simulate(commands::simulate::Args),
    /// Print the built-in default scenario (TOML) to start your own from.
    Scenario(commands::simulate::ScenarioArgs),
    /// The whole paper on its seed plants (PI designs, identification, formation): HTML report, SVG, JSON, CSV.
    Demo(commands::demo::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Tune(a) => commands::tune::run(&a),
        Command::Region(a) => commands::region::run(&a),
        Command::Step(a) => commands::step::run(&a),
        Command::Roots(a) => commands::roots::run(&a),
        Command::Identify(a) => commands::identify::run(&a),
        Command::Synth(a) => commands::synth::run(&a),
        Command::Simulate(a) => commands::simulate::run(&a),
        Command::Scenario(a) => commands::simulate::run_scenario(&a),
        Command::Demo(a) => commands::demo::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the chain of contexts joined by ": ".
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
