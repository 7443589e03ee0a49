//! `tandem`: PI velocity-loop design and analysis for the wheels of mobile robots.
//!
//! The only crate of the workspace that prints or exits. Every error becomes one line on
//! stderr and exit status 2; results go to stdout or to the files the user names.

// Doc comments here are clap's help texts: `[s]` is a unit and `y_<m>` a column pattern.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

mod commands;
mod figures;
mod interrupt;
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
    /// Identify k, h, T of a FOPDT wheel plant from a measured CSV or ROS 2 bag (PSO + refinement).
    Identify(commands::identify::Args),
    /// Write synthetic input/output data of a known plant as CSV.
    Synth(commands::synth::Args),
    /// Simulate the two-robot formation cascade from a scenario file (or the built-in default).
    Simulate(commands::simulate::Args),
    /// Print the built-in default scenario (TOML) to start your own from.
    Scenario(commands::simulate::ScenarioArgs),
    /// Interactive tuner in the browser, and its JSON API (loopback only by default).
    Serve(commands::serve::Args),
    /// The whole paper on its seed plants (PI designs, identification, formation): HTML report, SVG, JSON, CSV.
    Demo(commands::demo::Args),
}

/// A reader that closed our stdout (`tandem ... | head`) has all it wants: `println!` panics
/// with "failed printing to stdout", and this hook turns that into a quiet exit 0. Every other
/// panic keeps the default report.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// Parse the command line; a usage error becomes one line (clap's first), help and version
/// print in full.
fn parse() -> Result<Cli, ExitCode> {
    Cli::try_parse().map_err(|e| {
        use clap::error::ErrorKind;
        if matches!(
            e.kind(),
            ErrorKind::DisplayHelp
                | ErrorKind::DisplayVersion
                | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
        ) {
            let _ = e.print();
            return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
        let text = e.render().to_string();
        let first = text
            .lines()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("error: invalid arguments")
            .trim();
        let first = first.strip_prefix("error: ").unwrap_or(first);
        eprintln!("error: {first} (see --help)");
        ExitCode::from(2)
    })
}

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    let cli = match parse() {
        Ok(c) => c,
        Err(code) => return code,
    };
    if matches!(cli.command, Command::Simulate(_) | Command::Demo(_)) {
        interrupt::install();
    }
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
        Command::Serve(a) => commands::serve::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the chain of contexts joined by ": ", newlines folded; a cause whose
            // text its context already ends with (a library error that prints its source)
            // is not repeated.
            let mut parts: Vec<String> = Vec::new();
            for c in e.chain() {
                let s = c.to_string();
                if parts.last().is_some_and(|l| l.ends_with(&s)) {
                    continue;
                }
                parts.push(s);
            }
            let msg = parts.join(": ");
            eprintln!(
                "error: {}",
                msg.split_whitespace().collect::<Vec<_>>().join(" ")
            );
            ExitCode::from(2)
        }
    }
}
