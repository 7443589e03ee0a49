//! `tandem-ros`: tandem's robots and formation law on ROS 2 over Zenoh (rmw_zenoh wire
//! format). Parses, calls the library, prints.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};
use tandem_ident::excitation::{Excitation, Plan, Waveform, Wheels};
use tandem_robot::kinds::RobotSetup;
use tandem_ros::autotune::{run_autotune, AutotuneEvent, AutotuneOptions};
use tandem_ros::experiment::{
    excitation_arg, run_experiment, ExperimentEvent, ExperimentOptions, Measure,
};
use tandem_ros::formation_node::{run_formation, FormationEvent, FormationOptions};
use tandem_ros::interface::{set_key, RobotInterface};
use tandem_ros::robot_node::{run_sim_robot, OdomOrigin, RobotEvent, RobotNodeOptions};
use tandem_ros::ros2_control::{
    default_joint_names, run_ros2_control_robot, Measurement, Ros2ControlOptions, WheelRig,
};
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

/// What `experiment` and `autotune` play on the robot, and the safety caps.
#[derive(Args, Clone)]
struct ExperimentArgs {
    /// Robot name (as in the scenario).
    #[arg(long)]
    robot: String,
    /// Scenario file (default: the built-in scenario).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Override a scenario value, KEY=VALUE (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Namespace of the robot's topics (default /NAME).
    #[arg(long)]
    namespace: Option<String>,
    /// The forward command controller that takes the wheel voltages: commands on
    /// NAMESPACE/CONTROLLER/commands (std_msgs/Float64MultiArray) (default: the robot's
    /// [robots.ros] controller, else forward_command_controller).
    #[arg(long)]
    controller: Option<String>,
    /// Wheel joint names in command order, comma-separated (default
    /// NAME_left_wheel_joint,NAME_right_wheel_joint).
    #[arg(long = "joints", value_name = "A,B")]
    joints: Option<String>,
    /// Excitation: step, prbs, multistep or chirp.
    #[arg(long, default_value = "prbs")]
    signal: String,
    /// Holding level (V) around which the signal plays.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    level: f64,
    /// Amplitude (V) of the signal around the level.
    #[arg(long, allow_negative_numbers = true)]
    amplitude: f64,
    /// Time the signal plays on each wheel (s).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    duration: f64,
    /// Time at the level before and after the signal (s).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    settle: f64,
    /// Expected time constant of the wheels (s), for the PRBS bit period and the chirp's
    /// band (default: the largest T of the robot's wheel plants in the scenario).
    #[arg(long = "time-constant", allow_negative_numbers = true)]
    time_constant: Option<f64>,
    /// PRBS bit period (s) (default: the expected time constant).
    #[arg(long = "bit-period", allow_negative_numbers = true)]
    bit_period: Option<f64>,
    /// Play on every wheel at once instead of one wheel at a time.
    #[arg(long = "all-wheels")]
    all_wheels: bool,
    /// Cap on every command (V); refused above the scenario's voltage_limit (default: it).
    #[arg(long = "max-command", allow_negative_numbers = true)]
    max_command: Option<f64>,
    /// Abort when a joint turns faster than this (rad/s) (default: 1.5 x the fastest wheel's
    /// |k| x voltage_limit).
    #[arg(long = "max-joint-speed", allow_negative_numbers = true)]
    max_joint_speed: Option<f64>,
    /// Command rate (Hz).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    rate: f64,
    /// Wait at most this long (s) for the first joint state.
    #[arg(
        long = "start-timeout",
        default_value_t = 10.0,
        allow_negative_numbers = true
    )]
    start_timeout: f64,
    /// Abort when no joint state came for this long (s).
    #[arg(
        long = "stale-timeout",
        default_value_t = 0.2,
        allow_negative_numbers = true
    )]
    stale_timeout: f64,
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
        /// ros2_control mode (differential robots): motor voltages (V) in, one per wheel
        /// joint, on NAMESPACE/forward_command_controller/commands
        /// (std_msgs/Float64MultiArray); NAMESPACE/joint_states out; the wheels open loop.
        #[arg(long = "ros2-control")]
        ros2_control: bool,
        /// The forward command controller of --ros2-control: commands on
        /// NAMESPACE/CONTROLLER/commands (default: the robot's [robots.ros] controller, else
        /// forward_command_controller).
        #[arg(long)]
        controller: Option<String>,
        /// Joint-state rate (Hz) of --ros2-control.
        #[arg(
            long = "joint-states-rate",
            default_value_t = 100.0,
            allow_negative_numbers = true
        )]
        joint_states_rate: f64,
        /// Standard deviation (rad/s) of white noise on the reported joint velocities
        /// (--ros2-control; seeded by the scenario's seed).
        #[arg(
            long = "velocity-noise",
            default_value_t = 0.0,
            allow_negative_numbers = true
        )]
        velocity_noise: f64,
        /// Encoder counts per wheel revolution (--ros2-control): positions quantised, velocities
        /// their finite differences (default: exact).
        #[arg(long = "encoder-cpr")]
        encoder_cpr: Option<u32>,
        /// Publish joint positions only, the velocity array empty (--ros2-control), as a
        /// hardware interface with position state interfaces only does.
        #[arg(long = "positions-only")]
        positions_only: bool,
        /// Wheel joint names LEFT,RIGHT in command order (--ros2-control; default
        /// NAME_left_wheel_joint,NAME_right_wheel_joint).
        #[arg(long = "joints", value_name = "LEFT,RIGHT")]
        joints: Option<String>,
        #[command(flatten)]
        session: SessionArgs,
    },
    /// An identification experiment on one robot's wheels (ros2_control forward command
    /// controller, voltages): plays an excitation, records commands and joint_states into
    /// OUT/rosbag and writes OUT/experiment.json.
    Experiment {
        #[command(flatten)]
        x: ExperimentArgs,
        /// Output directory (rosbag/ and experiment.json).
        #[arg(long, default_value = "tandem-out/experiment")]
        out: PathBuf,
        #[command(flatten)]
        session: SessionArgs,
    },
    /// Experiment, identification, robust fastest design per wheel, export (pid_controller
    /// YAML, C header) and a closed-loop verification step on the robot (the PI run by this
    /// node over the forward command controller); writes autotune.json and report.html.
    Autotune {
        #[command(flatten)]
        x: ExperimentArgs,
        /// Verification: the wheel-speed reference step (rad/s); 0: no verification.
        #[arg(
            long = "verify-step",
            default_value_t = 5.0,
            allow_negative_numbers = true
        )]
        verify_step: f64,
        /// Verification: how long the step is held (s).
        #[arg(
            long = "verify-duration",
            default_value_t = 2.0,
            allow_negative_numbers = true
        )]
        verify_duration: f64,
        /// Largest overshoot the fastest design allows (%), as `tandem tune --max-overshoot`.
        #[arg(
            long = "max-overshoot",
            default_value_t = 0.0,
            allow_negative_numbers = true
        )]
        max_overshoot: f64,
        /// Output directory.
        #[arg(long, default_value = "tandem-out/autotune")]
        out: PathBuf,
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

/// The robot `name` of a validated scenario, or the error listing the names it has.
fn robot_setup<'a>(valid: &'a ValidScenario, name: &str) -> Result<&'a RobotSetup, RosError> {
    let cfg = valid.config();
    cfg.robots
        .iter()
        .find(|r| r.name() == name)
        .ok_or_else(|| RosError::UnknownRobot {
            name: name.to_string(),
            known: cfg.robots.iter().map(|r| r.name().to_string()).collect(),
        })
}

/// The robot's `[robots.ros]` table (empty when the scenario has none).
fn ros_table(scn: &Scenario, name: &str) -> RobotRos {
    scn.robots
        .iter()
        .find(|r| r.name == name)
        .and_then(|r| r.ros.clone())
        .unwrap_or_default()
}

/// One `sim-robot` event (either mode) as its stderr line.
fn say_robot_event(name: &str, e: &RobotEvent) {
    match e {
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
    }
}

/// `sim-robot --ros2-control`: the robot's wheels open loop on voltage commands.
fn sim_robot_ros2_control(
    name: &str,
    scenario: Option<&PathBuf>,
    set: &[String],
    namespace: Option<&str>,
    mut opts: Ros2ControlOptions,
    session: &SessionArgs,
) -> Result<(), RosError> {
    let (scn, valid, _) = load(scenario, set)?;
    // Empty: not given as flags; then the robot's [robots.ros], then the defaults.
    let table0 = ros_table(&scn, name);
    if opts.joints.is_empty() {
        opts.joints = table0
            .joints
            .clone()
            .unwrap_or_else(|| default_joint_names(name));
    }
    if opts.controller.is_empty() {
        opts.controller = table0
            .controller
            .clone()
            .unwrap_or_else(|| tandem_ros::ros2_control::DEFAULT_CONTROLLER.to_string());
    }
    opts.validate()?;
    let session = session.options()?;
    let cfg = valid.config();
    let setup = robot_setup(&valid, name)?;
    opts.measurement.seed = cfg.seed;
    let rig = WheelRig::new(setup, cfg.step)?;
    let mut table = ros_table(&scn, name);
    if let Some(ns) = namespace {
        set_key(&mut table, "--namespace", "namespace", ns)?;
    }
    let iface = RobotInterface::resolve(name, setup.kind(), &table, session.distro)?;
    eprintln!(
        "sim-robot {name} (ros2_control): joints {}, voltage limit {} V, joint_states at {} Hz, domain {}, {}, {}",
        opts.joints.join(", "),
        rig.voltage_limit(),
        opts.joint_states_rate,
        session.domain,
        session.distro.name(),
        session.describe()?
    );
    let stop = stop_flag();
    let r = run_ros2_control_robot(&session, name, &iface.namespace, rig, &opts, &stop, |e| {
        say_robot_event(name, e)
    })?;
    println!(
        "sim-robot {name}: {} commands ({} dropped, {} clamped to the voltage limit), {} joint states, {} late steps; final wheel speeds {:?} rad/s",
        r.commands, r.dropped, r.clamped, r.joint_states, r.late_steps, r.final_speeds
    );
    Ok(())
}

/// The experiment `x` asks for, on the robot of its scenario, written to `out`.
fn experiment_options(
    x: &ExperimentArgs,
    out: PathBuf,
    distro: Distro,
) -> Result<ExperimentOptions, RosError> {
    let (scn, valid, _) = load(x.scenario.as_ref(), &x.set)?;
    let setup = robot_setup(&valid, &x.robot)?;
    let wheels = setup.actuators();
    let voltage_limit = setup.voltage_limit();
    let time_constant = x.time_constant.unwrap_or_else(|| {
        wheels
            .iter()
            .map(|w| w.design.t().abs())
            .fold(0.0, f64::max)
    });
    let waveform = Waveform::with_defaults(&x.signal, time_constant, x.duration, x.bit_period)
        .map_err(excitation_arg)?;
    let mut table = ros_table(&scn, &x.robot);
    // The flags over the robot's [robots.ros], over the defaults.
    let joints = match (&x.joints, &table.joints) {
        (Some(j), _) => j.split(',').map(|s| s.trim().to_string()).collect(),
        (None, Some(j)) => j.clone(),
        (None, None) => default_joint_names(&x.robot),
    };
    let controller = x
        .controller
        .clone()
        .or_else(|| table.controller.clone())
        .unwrap_or_else(|| tandem_ros::ros2_control::DEFAULT_CONTROLLER.to_string());
    if let Some(ns) = &x.namespace {
        set_key(&mut table, "--namespace", "namespace", ns)?;
    }
    let iface = RobotInterface::resolve(&x.robot, setup.kind(), &table, distro)?;
    let fastest = wheels
        .iter()
        .map(|w| w.design.k().abs() * voltage_limit)
        .fold(0.0, f64::max);
    let opts = ExperimentOptions {
        robot: x.robot.clone(),
        namespace: iface.namespace.clone(),
        controller,
        plan: Plan {
            excitation: Excitation {
                waveform,
                level: x.level,
                amplitude: x.amplitude,
                duration: x.duration,
                settle: x.settle,
            },
            joints: joints.len(),
            wheels: if x.all_wheels {
                Wheels::All
            } else {
                Wheels::OneAtATime
            },
        },
        joints,
        max_command: x.max_command.unwrap_or(voltage_limit),
        voltage_limit,
        max_joint_speed: x.max_joint_speed.unwrap_or(1.5 * fastest),
        rate: x.rate,
        start_timeout: x.start_timeout,
        stale_timeout: x.stale_timeout,
        out,
    };
    opts.validate()?;
    Ok(opts)
}

fn say_experiment(e: &ExperimentEvent) {
    match e {
        ExperimentEvent::WaitingForRouter { attempts, why } => eprintln!(
            "experiment: waiting for a zenoh router ({attempts} attempt(s)): {}",
            clean_line(why)
        ),
        ExperimentEvent::Started { measurement, total } => eprintln!(
            "experiment: joint states received (speeds from {}), playing {total:.1} s",
            match measurement {
                Measure::Velocity => "velocity",
                Measure::PositionDifference => "the finite difference of position",
            }
        ),
        ExperimentEvent::Aborted(why) => eprintln!("experiment: ABORTED: {}", clean_line(why)),
    }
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
            ros2_control,
            controller,
            joint_states_rate,
            velocity_noise,
            encoder_cpr,
            positions_only,
            joints,
            session,
        } => {
            if ros2_control {
                return sim_robot_ros2_control(
                    &name,
                    scenario.as_ref(),
                    &set,
                    namespace.as_deref(),
                    Ros2ControlOptions {
                        joint_states_rate,
                        cmd_timeout,
                        duration,
                        joints: joints
                            .map(|j| j.split(',').map(|s| s.trim().to_string()).collect())
                            .unwrap_or_default(),
                        measurement: Measurement {
                            velocity_noise,
                            encoder_cpr,
                            positions_only,
                            seed: 0,
                        },
                        controller: controller.unwrap_or_default(),
                    },
                    &session,
                );
            }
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
            let mut table = ros_table(&scn, &name);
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
            let r = run_sim_robot(&session, robot, &iface, &opts, &stop, |e| {
                say_robot_event(&name, e)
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
        Command::Experiment { x, out, session } => {
            let session = session.options()?;
            let opts = experiment_options(&x, out, session.distro)?;
            let robot = opts.robot.clone();
            eprintln!(
                "experiment {robot}: {} on {} ({}), level {} V, amplitude {} V, {:.1} s, commands capped at {} V, abort above {:.2} rad/s; {}, {}",
                opts.plan.excitation.waveform.name(),
                opts.joints.join(", "),
                if opts.plan.wheels == Wheels::All { "all wheels at once" } else { "one wheel at a time" },
                opts.plan.excitation.level,
                opts.plan.excitation.amplitude,
                opts.plan.total(),
                opts.max_command,
                opts.max_joint_speed,
                session.distro.name(),
                session.describe()?
            );
            let stop = stop_flag();
            let r = run_experiment(&session, &opts, &stop, say_experiment)?;
            let rc = &r.record;
            println!(
                "experiment {robot}: {} commands sent, {} joint states received ({} dropped), {} messages in the bag{}; wrote {}",
                rc.commands_sent,
                rc.joint_states_received,
                rc.joint_states_dropped,
                r.bag_messages,
                rc.aborted
                    .as_ref()
                    .map_or(String::new(), |a| format!("; aborted: {a}")),
                r.dir.display()
            );
            if let Some(a) = &rc.aborted {
                return Err(RosError::Aborted(a.clone()));
            }
            Ok(())
        }
        Command::Autotune {
            x,
            verify_step,
            verify_duration,
            max_overshoot,
            out,
            session,
        } => {
            let session = session.options()?;
            let opts = AutotuneOptions {
                experiment: experiment_options(&x, out.join("experiment"), session.distro)?,
                out,
                ident: tandem_ident::IdentOptions::default(),
                max_overshoot,
                verify_step,
                verify_duration,
            };
            eprintln!(
                "autotune {}: {} on {}, then a {verify_step} rad/s verification step; {}, {}",
                opts.experiment.robot,
                opts.experiment.plan.excitation.waveform.name(),
                opts.experiment.joints.join(", "),
                session.distro.name(),
                session.describe()?
            );
            let stop = stop_flag();
            let run = run_autotune(&session, &opts, &stop, |e| match e {
                AutotuneEvent::Experiment(e) => say_experiment(e),
                AutotuneEvent::Stage(s) => eprintln!("autotune: {s}"),
            })?;
            let r = &run.report;
            println!(
                "{:<24} {:>9} {:>8} {:>8} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
                "joint",
                "k",
                "h [s]",
                "T [s]",
                "Kp",
                "Ki",
                "OS pred %",
                "OS loop %",
                "OS meas %",
                "ts pred s",
                "ts loop s",
                "ts meas s"
            );
            let ts = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
            for w in &r.wheels {
                println!(
                    "{:<24} {:>9.4} {:>8.4} {:>8.4} {:>9.4} {:>9.3} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
                    w.joint,
                    w.plant.k(),
                    w.plant.h(),
                    w.plant.t(),
                    w.kp,
                    w.ki,
                    w.predicted
                        .map_or("-".into(), |p| format!("{:.2}", p.overshoot_pct)),
                    w.predicted_loop
                        .map_or("-".into(), |p| format!("{:.2}", p.overshoot_pct)),
                    w.measured
                        .map_or("-".into(), |p| format!("{:.2}", p.overshoot_pct)),
                    w.predicted.map_or("-".into(), |p| ts(p.settling_time_s)),
                    w.predicted_loop.map_or("-".into(), |p| ts(p.settling_time_s)),
                    w.measured.map_or("-".into(), |p| ts(p.settling_time_s)),
                );
            }
            if let Some(l) = &r.verification_loop {
                println!(
                    "verification loop: clocked by {}, joint states at {:.1} Hz, mean age {:.2} ms (predicted for the loop as run with it added to h), {} joint states skipped, {} late updates",
                    match l.clock {
                        tandem_ros::autotune::LoopClock::JointStates => "the joint states",
                        tandem_ros::autotune::LoopClock::Timer => "a timer",
                    },
                    l.joint_states_rate_hz,
                    1e3 * l.measurement_age_s,
                    l.skipped_joint_states,
                    l.late_updates
                );
            }
            if let Some(a) = &r.verification_aborted {
                println!("verification aborted: {a}");
            }
            println!(
                "wrote {} files to {}: {}",
                r.files.len(),
                run.dir.display(),
                r.files.join(", ")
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
        tandem_ros::experiment::emergency_stop();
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
