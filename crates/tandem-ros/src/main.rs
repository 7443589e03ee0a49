//! `tandem-ros`: tandem's robots and formation law on ROS 2 over Zenoh (rmw_zenoh wire
//! format). Parses, calls the library, prints.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};
use tandem_ros::formation_node::{run_formation, FormationEvent, FormationOptions};
use tandem_ros::interface::{set_key, RobotInterface};
use tandem_ros::robot_node::{run_sim_robot, OdomOrigin, RobotEvent, RobotNodeOptions};
use tandem_ros::session::{DropWarning, RouterCheck, SessionOptions};
use tandem_ros::sim::SimRobot;
use tandem_ros::wire::rmw::Distro;
use tandem_ros::{clean_line, RosError};
use tandem_scenario::{RobotRos, Scenario, ValidScenario, DEFAULT_TOML};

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
    /// Listen on this endpoint (repeatable), e.g. tcp/127.0.0.1:7447; makes the session a peer.
    #[arg(long = "listen", value_name = "EP")]
    listen: Vec<String>,
    /// Connect to this endpoint (repeatable); default: the router at tcp/localhost:7447.
    #[arg(long = "connect", value_name = "EP")]
    connect: Vec<String>,
    /// A routerless peer (listening on tcp/127.0.0.1:0 unless --listen) instead of a client
    /// of a router.
    #[arg(long)]
    peer: bool,
    /// Turn on zenoh multicast scouting (off by default).
    #[arg(long)]
    multicast: bool,
    /// ROS domain id (0..=232).
    #[arg(long, default_value_t = 0)]
    domain: u32,
    /// A zenoh configuration file (JSON5, at most 1 MiB), applied before the flags above
    /// (default: $ZENOH_SESSION_CONFIG_URI when set, as rmw_zenoh).
    #[arg(long = "zenoh-config", value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// ROS 2 distribution of the peers: humble, jazzy-0.2.3 (rmw_zenoh_cpp 0.2.0 to 0.2.3),
    /// jazzy, kilted or rolling.
    #[arg(long, default_value = "jazzy")]
    distro: String,
}

impl SessionArgs {
    fn options(&self) -> Result<SessionOptions, RosError> {
        let env = |k: &str| std::env::var(k).ok();
        let config_file = self.zenoh_config.clone().or_else(|| {
            env("ZENOH_SESSION_CONFIG_URI")
                .filter(|v| !v.trim().is_empty())
                .map(PathBuf::from)
        });
        let o = SessionOptions {
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            multicast: self.multicast,
            peer: self.peer,
            domain: self.domain,
            config_file,
            distro: Distro::parse(&self.distro)?,
            router_check: RouterCheck::from_env_value(
                env("ZENOH_ROUTER_CHECK_ATTEMPTS").as_deref(),
            )?,
        };
        o.validate()?;
        Ok(o)
    }
}

#[derive(Subcommand)]
enum Command {
    /// A simulated robot of any kind in real time: subscribes its command topic
    /// (/NAME/cmd_vel), publishes its odometry (/NAME/odom), /tf and joint_states.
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
        /// Namespace of the robot's topics (default /NAME).
        #[arg(long)]
        namespace: Option<String>,
        /// Command topic (default cmd_vel, in the namespace).
        #[arg(long = "cmd-topic")]
        cmd_topic: Option<String>,
        /// Odometry topic (default odom, in the namespace).
        #[arg(long = "odom-topic")]
        odom_topic: Option<String>,
        /// Command type: twist_stamped (default for jazzy, kilted, rolling), twist (humble),
        /// ackermann_drive_stamped (steered robots).
        #[arg(long = "cmd-type")]
        cmd_type: Option<String>,
        /// Odometry origin: start (its own odom frame, (0, 0, 0) where it starts) or world.
        #[arg(long = "odom-origin", default_value = "start")]
        odom_origin: String,
        /// The world frame's id (odometry with --odom-origin world, --publish-pose).
        #[arg(long = "world-frame")]
        world_frame: Option<String>,
        /// Also publish the true world pose (geometry_msgs/PoseStamped), as motion capture.
        #[arg(long = "publish-pose")]
        publish_pose: bool,
        /// Topic of --publish-pose (default pose, in the namespace).
        #[arg(long = "pose-topic")]
        pose_topic: Option<String>,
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
        /// Real-time priority of the control loop's thread: SCHED_FIFO at 1 to 99 (as
        /// ros2_control's controller_manager asks, 50 by default), 0 for normal scheduling.
        /// Refused by the system without the privilege (CAP_SYS_NICE or an rtprio limit):
        /// the loop then runs at normal priority and says so.
        #[arg(long = "rt-priority", default_value_t = 50)]
        rt_priority: u8,
        /// Output directory.
        #[arg(long, default_value = "tandem-out/live")]
        out: PathBuf,
        /// A robot's ROS interface, NAME.KEY=VALUE (repeatable; over its [robots.ros]):
        /// namespace, cmd_topic, odom_topic, pose_topic, cmd_type, pose_source, world_frame.
        #[arg(long = "ros", value_name = "NAME.KEY=VALUE")]
        ros: Vec<String>,
        /// Command type of every robot whose interface does not say: twist_stamped, twist,
        /// ackermann_drive_stamped (default: the distribution's).
        #[arg(long = "cmd-type")]
        cmd_type: Option<String>,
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

fn load(
    path: Option<&PathBuf>,
    set: &[String],
) -> Result<(Scenario, ValidScenario, String), RosError> {
    let (text, mut source) = match path {
        Some(p) => (tandem_run::read_scenario(p)?, p.display().to_string()),
        None => (DEFAULT_TOML.to_string(), "built-in default".to_string()),
    };
    if !set.is_empty() {
        source = format!("{source} --set {}", set.join(" --set "));
    }
    let scn = Scenario::parse_with_overrides(&text, set)?;
    let valid = scn.validate()?;
    Ok((scn, valid, source))
}

/// Each robot's interface: its `[robots.ros]`, then `--cmd-type` where the table has no
/// `cmd_type`, then the `--ros NAME.KEY=VALUE` flags.
fn interfaces(
    scn: &Scenario,
    valid: &ValidScenario,
    ros: &[String],
    cmd_type: Option<&str>,
    distro: Distro,
) -> Result<Vec<RobotInterface>, RosError> {
    let names: Vec<String> = scn.robots.iter().map(|r| r.name.clone()).collect();
    let mut tables: Vec<RobotRos> = scn
        .robots
        .iter()
        .map(|r| r.ros.clone().unwrap_or_default())
        .collect();
    if let Some(t) = cmd_type {
        for table in &mut tables {
            if table.cmd_type.is_none() {
                set_key(table, "--cmd-type", "cmd_type", t)?;
            }
        }
    }
    for item in ros {
        let bad = |why: String| RosError::Arg { flag: "--ros", why };
        let (lhs, value) = item
            .split_once('=')
            .ok_or_else(|| bad(format!("'{item}': accepted NAME.KEY=VALUE")))?;
        let (name, key) = lhs
            .split_once('.')
            .ok_or_else(|| bad(format!("'{item}': accepted NAME.KEY=VALUE")))?;
        let i = names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| RosError::UnknownRobot {
                name: name.to_string(),
                known: names.clone(),
            })?;
        set_key(&mut tables[i], "--ros", key, value)?;
    }
    valid
        .config()
        .robots
        .iter()
        .zip(&tables)
        .map(|(r, t)| RobotInterface::resolve(r.name(), r.kind(), t, distro))
        .collect()
}

fn say_dropped(who: &str, w: &DropWarning) {
    eprintln!(
        "{who}: warning: dropped {} message(s) on {} ({} so far): {}",
        w.dropped,
        w.topic,
        w.total,
        clean_line(&w.reason)
    );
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
    // SIGINT and SIGTERM (the `termination` feature): stop cleanly, zero commands first.
    // Without a handler they still end the process (the robots time out and stop).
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
            namespace,
            cmd_topic,
            odom_topic,
            cmd_type,
            odom_origin,
            world_frame,
            publish_pose,
            pose_topic,
            session,
        } => {
            let opts = RobotNodeOptions {
                odom_rate,
                cmd_timeout,
                duration,
                odom_origin: OdomOrigin::parse(&odom_origin)?,
                publish_pose,
            };
            opts.validate()?;
            let session = session.options()?;
            let pose = pose.as_deref().map(parse_pose).transpose()?;
            let (scn, valid, _) = load(scenario.as_ref(), &set)?;
            let robot = SimRobot::from_scenario(&valid, &name, pose)?;
            let mut table = scn
                .robots
                .iter()
                .find(|r| r.name == name)
                .and_then(|r| r.ros.clone())
                .unwrap_or_default();
            for (flag, key, v) in [
                ("--namespace", "namespace", &namespace),
                ("--cmd-topic", "cmd_topic", &cmd_topic),
                ("--odom-topic", "odom_topic", &odom_topic),
                ("--cmd-type", "cmd_type", &cmd_type),
                ("--world-frame", "world_frame", &world_frame),
                ("--pose-topic", "pose_topic", &pose_topic),
            ] {
                if let Some(v) = v {
                    set_key(&mut table, flag, key, v)?;
                }
            }
            let iface = RobotInterface::resolve(&name, robot.kind(), &table, session.distro)?;
            let described = session.describe()?;
            let p = robot.state().pose;
            eprintln!(
                "sim-robot {name}: axle centre ({:.3}, {:.3}) m, heading {:.3} rad; {} [{}] -> {} at {odom_rate} Hz, domain {}, {}, {}",
                p.x,
                p.y,
                p.phi,
                iface.cmd_topic,
                tandem_ros::interface::cmd_type_name(iface.cmd_type),
                iface.odom_topic,
                session.domain,
                session.distro.name(),
                described
            );
            let stop = stop_flag();
            let r = run_sim_robot(&session, robot, &iface, &opts, &stop, |e| match e {
                RobotEvent::Interface {
                    publishes,
                    subscribes,
                } => eprintln!(
                    "sim-robot {name}: publishes {}; subscribes {}",
                    publishes.join(", "),
                    subscribes.join(", ")
                ),
                RobotEvent::WaitingForRouter { attempts, why } => eprintln!(
                    "sim-robot {name}: waiting for a zenoh router ({attempts} attempt(s)): {}",
                    clean_line(why)
                ),
                RobotEvent::Dropped(w) => say_dropped(&format!("sim-robot {name}"), w),
            })?;
            println!(
                "sim-robot {name}: {} commands ({} dropped, {} clamped to the actuators' reach), {} odometry messages, {} late steps; final pose ({:.4}, {:.4}, {:.4})",
                r.commands,
                r.dropped,
                r.clamped,
                r.odometry,
                r.late_steps,
                r.state.pose.x,
                r.state.pose.y,
                r.state.pose.phi
            );
            Ok(())
        }
        Command::Formation {
            scenario,
            set,
            duration,
            odom_timeout,
            start_timeout,
            rt_priority,
            out,
            ros,
            cmd_type,
            session,
        } => {
            let opts = FormationOptions {
                duration,
                odom_timeout,
                start_timeout,
                rt_priority,
                out,
            };
            tandem_ros::formation_node::check_options(&opts)?;
            let session = session.options()?;
            let (scn, valid, source) = load(scenario.as_ref(), &set)?;
            let ifaces = interfaces(&scn, &valid, &ros, cmd_type.as_deref(), session.distro)?;
            eprintln!(
                "formation: {} robots, {}, {}",
                ifaces.len(),
                session.distro.name(),
                session.describe()?
            );
            let stop = stop_flag();
            let run = run_formation(&session, &valid, &ifaces, &source, &opts, &stop, |e| {
                match e {
                FormationEvent::Interface { robot, publishes, subscribes } => eprintln!(
                    "formation: {robot}: publishes {}; subscribes {}",
                    publishes.join(", "),
                    subscribes.join(", ")
                ),
                FormationEvent::WaitingForRouter { attempts, why } => eprintln!(
                    "formation: waiting for a zenoh router ({attempts} attempt(s)): {}",
                    clean_line(why)
                ),
                FormationEvent::Started => eprintln!("formation: odometry of every robot received, running"),
                FormationEvent::Scheduling(how) => eprintln!("formation: control loop scheduling: {how}"),
                FormationEvent::Stale { t, robot, age } => eprintln!(
                    "formation: t = {t:.2} s: odometry of {robot} is {age:.2} s old (timeout {odom_timeout} s): zero commands to all robots"
                ),
                FormationEvent::Resumed { t } => {
                    eprintln!("formation: t = {t:.2} s: odometry fresh again, control resumes")
                }
                FormationEvent::Dropped(w) => say_dropped("formation", w),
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
    // A panic (a bug) still stops the robots: zero commands, one line, exit 2.
    std::panic::set_hook(Box::new(|info| {
        tandem_ros::formation_node::emergency_stop();
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".into());
        eprintln!(
            "error: internal error (a bug; zero commands sent): {}",
            clean_line(&msg)
        );
        std::process::exit(2);
    }));
    let cli = match parse() {
        Ok(c) => c,
        Err(code) => return code,
    };
    // Fault injection for the tests of the panic path: a panic this many seconds in.
    if let Some(s) = std::env::var("TANDEM_ROS_TEST_PANIC_AFTER")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0 && *s < 1e6)
    {
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_secs_f64(s));
            panic!("injected by TANDEM_ROS_TEST_PANIC_AFTER");
        });
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", clean_line(&e.to_string()));
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
