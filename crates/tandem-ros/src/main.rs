//! `tandem-ros`: tandem's robots and formation law on ROS 2 over Zenoh (rmw_zenoh wire
//! format). Parses, calls the library, prints.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};
use tandem_ros::formation_node::{run_formation, FormationEvent, FormationOptions};
use tandem_ros::robot_node::{run_sim_robot, RobotNodeOptions};
use tandem_ros::session::SessionOptions;
use tandem_ros::sim::SimRobot;
use tandem_ros::wire::rmw::Distro;
use tandem_ros::RosError;
use tandem_scenario::{Scenario, ValidScenario, DEFAULT_TOML};

#[derive(Parser)]
#[command(
    name = "tandem-ros",
    version,
    about = "tandem's simulated robots and formation law as ROS 2 nodes over Zenoh (rmw_zenoh_cpp wire format, ROS 2 Jazzy and later)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone)]
struct SessionArgs {
    /// Listen on this endpoint (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long = "listen", value_name = "EP")]
    listen: Vec<String>,
    /// Connect to this endpoint (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long = "connect", value_name = "EP")]
    connect: Vec<String>,
    /// Turn on zenoh multicast scouting (off by default).
    #[arg(long)]
    multicast: bool,
    /// ROS domain id (0..=232).
    #[arg(long, default_value_t = 0)]
    domain: u32,
    /// A zenoh configuration file (JSON5), applied before the flags above.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// ROS 2 distribution of the peers: jazzy, kilted or rolling.
    #[arg(long, default_value = "jazzy")]
    distro: String,
}

impl SessionArgs {
    fn options(&self) -> Result<SessionOptions, RosError> {
        let o = SessionOptions {
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            multicast: self.multicast,
            domain: self.domain,
            config_file: self.zenoh_config.clone(),
            distro: Distro::parse(&self.distro)?,
        };
        o.validate()?;
        Ok(o)
    }
}

#[derive(Subcommand)]
enum Command {
    /// A simulated differential robot in real time: subscribes /NAME/cmd_vel, publishes
    /// /NAME/odom.
    SimRobot {
        /// Robot name (as in the scenario).
        #[arg(long)]
        name: String,
        /// Scenario file (default: the built-in scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Override a scenario value, KEY=VALUE (repeatable), as `tandem simulate --set`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Start pose of the axle centre: X,Y,PHI (m, m, rad).
        #[arg(long, allow_hyphen_values = true)]
        pose: Option<String>,
        /// Odometry rate (Hz).
        #[arg(
            long = "odom-rate",
            default_value_t = 50.0,
            allow_negative_numbers = true
        )]
        odom_rate: f64,
        /// Stop when no command came for this long (s).
        #[arg(
            long = "cmd-timeout",
            default_value_t = 0.5,
            allow_negative_numbers = true
        )]
        cmd_timeout: f64,
        /// Exit after this long (s); default: until SIGINT.
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        #[command(flatten)]
        session: SessionArgs,
    },
    /// The formation law as a node on the robots' odometry; writes summary.json,
    /// timeseries.csv and report.html like `tandem simulate`.
    Formation {
        /// Scenario file (default: the built-in scenario).
        scenario: Option<PathBuf>,
        /// Override a scenario value, KEY=VALUE (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Run time (s) from the first odometry of both robots (default: simulation.duration).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Odometry older than this (s) stops every robot until it is fresh again.
        #[arg(
            long = "odom-timeout",
            default_value_t = 0.3,
            allow_negative_numbers = true
        )]
        odom_timeout: f64,
        /// Wait at most this long (s) for the robots' first odometry.
        #[arg(
            long = "start-timeout",
            default_value_t = 30.0,
            allow_negative_numbers = true
        )]
        start_timeout: f64,
        /// Output directory.
        #[arg(long, default_value = "tandem-out/live")]
        out: PathBuf,
        #[command(flatten)]
        session: SessionArgs,
    },
}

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

fn load(path: Option<&PathBuf>, set: &[String]) -> Result<(ValidScenario, String), RosError> {
    let (text, mut source) = match path {
        Some(p) => (tandem_run::read_scenario(p)?, p.display().to_string()),
        None => (DEFAULT_TOML.to_string(), "built-in default".to_string()),
    };
    if !set.is_empty() {
        source = format!("{source} --set {}", set.join(" --set "));
    }
    let scn = Scenario::parse_with_overrides(&text, set)?;
    Ok((scn.validate()?, source))
}

fn parse_pose(s: &str) -> Result<[f64; 3], RosError> {
    let bad = || RosError::Arg {
        flag: "--pose",
        why: format!("'{s}': accepted X,Y,PHI, three finite numbers (m, m, rad)"),
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|_| bad()))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y, phi] if v.iter().all(|a| a.is_finite()) => Ok([*x, *y, *phi]),
        _ => Err(bad()),
    }
}

fn stop_flag() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    // Without a handler SIGINT still ends the process (the robots time out and stop).
    let _ = ctrlc::set_handler(move || s.store(true, Ordering::Relaxed));
    stop
}

fn run(cli: Cli) -> Result<(), RosError> {
    match cli.command {
        Command::SimRobot {
            name,
            scenario,
            set,
            pose,
            odom_rate,
            cmd_timeout,
            duration,
            session,
        } => {
            let opts = RobotNodeOptions {
                odom_rate,
                cmd_timeout,
                duration,
            };
            opts.validate()?;
            let session = session.options()?;
            let pose = pose.as_deref().map(parse_pose).transpose()?;
            let (valid, _) = load(scenario.as_ref(), &set)?;
            let robot = SimRobot::from_scenario(&valid, &name, pose)?;
            let p = robot.state().pose;
            eprintln!(
                "sim-robot {name}: axle centre ({:.3}, {:.3}) m, heading {:.3} rad; /{name}/cmd_vel -> /{name}/odom at {odom_rate} Hz, domain {}",
                p.x, p.y, p.phi, session.domain
            );
            let stop = stop_flag();
            let r = run_sim_robot(&session, robot, &opts, &stop)?;
            println!(
                "sim-robot {name}: {} commands, {} odometry messages, {} late steps; final pose ({:.4}, {:.4}, {:.4})",
                r.commands, r.odometry, r.late_steps, r.state.pose.x, r.state.pose.y, r.state.pose.phi
            );
            Ok(())
        }
        Command::Formation {
            scenario,
            set,
            duration,
            odom_timeout,
            start_timeout,
            out,
            session,
        } => {
            let opts = FormationOptions {
                duration,
                odom_timeout,
                start_timeout,
                out,
            };
            tandem_ros::formation_node::check_options(&opts)?;
            let session = session.options()?;
            let (valid, source) = load(scenario.as_ref(), &set)?;
            let stop = stop_flag();
            let run = run_formation(&session, &valid, &source, &opts, &stop, |e| {
                match e {
                FormationEvent::Started => eprintln!("formation: odometry of every robot received, running"),
                FormationEvent::Stale { t, robot, age } => eprintln!(
                    "formation: t = {t:.2} s: odometry of {robot} is {age:.2} s old (timeout {odom_timeout} s): zero commands to all robots"
                ),
                FormationEvent::Resumed { t } => {
                    eprintln!("formation: t = {t:.2} s: odometry fresh again, control resumes")
                }
            }
            })?;
            let s = &run.report.summary;
            println!(
                "formation live run ({}): {:.1} s, {} control updates, {} stale periods; loop jitter p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
                run.report.scenario,
                run.live.run_time_s,
                run.live.control_updates,
                run.live.stale_periods,
                run.live.jitter.p50_s * 1e3,
                run.live.jitter.p99_s * 1e3,
                run.live.jitter.max_s * 1e3
            );
            if let Some(p) = s.pair() {
                let e = &p.errors;
                println!(
                    "max error after settling: x_C {:.3e} m, y_C {:.3e} m, D {:.3e} m, Phi_C {:.3e} rad",
                    e.xc.max_abs_after_settling,
                    e.yc.max_abs_after_settling,
                    e.distance.max_abs_after_settling,
                    e.bearing.max_abs_after_settling,
                );
            }
            for r in &s.robots {
                println!(
                    "  {}: max |P - P_d| after settling {:.3e} m, at the end {:.3e} m",
                    r.name, r.max_abs_after_settling, r.final_error_m
                );
            }
            println!(
                "min body distance {:.4} m{}",
                s.min_distance_m,
                if s.collision { " (COLLISION)" } else { "" }
            );
            for c in &s.checks {
                println!(
                    "  [{}] {}: {:.4e} (limit {:.4e})",
                    if c.pass { "pass" } else { "FAIL" },
                    c.name,
                    c.value,
                    c.limit
                );
            }
            println!("verdict: {}", s.verdict.name().to_uppercase());
            println!(
                "wrote {} files to {}: {}",
                run.files.len(),
                run.dir.display(),
                run.files.join(", ")
            );
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let cli = match parse() {
        Ok(c) => c,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
