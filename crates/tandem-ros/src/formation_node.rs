//! The formation controller as a node: each robot's measured pose in, each robot's command
//! out at the scenario's control period, and the same `timeseries.csv`, `summary.json` and
//! `report.html` as `tandem simulate`, from the measured poses. Any scenario `simulate` runs
//! runs here (any number of robots, any kinds, either law, the safety filter): the node
//! feeds the measured poses to the library's [`FormationController`] and sends its
//! commands; nothing of the law or the robots' models is kept here.
//!
//! **Each robot's interface** ([`RobotInterface`]): its command topic and type
//! (`TwistStamped`, `Twist` or `AckermannDriveStamped`), and where its world pose comes
//! from: its odometry composed with its scenario start pose (`odom`, the default: a real
//! robot's odometry starts at (0, 0, 0)), a world-frame `PoseStamped` (`pose`), or odometry
//! already in the world frame (`odom_in_world`, its `frame_id` checked).
//!
//! **Never dies on input.** A measurement that does not decode, is not finite, is outside
//! the physical range or in the wrong frame is dropped and counted, with at most one
//! warning per topic per second. Every exit path sends zero commands to every robot: the end,
//! an error (a guard), a stop request (SIGINT, SIGTERM), a panic ([`emergency_stop`] from
//! the binary's panic hook); a robot whose measurements go stale stops the fleet until they
//! are fresh again, and a robot lost for good, or stale periods above
//! [`MAX_STALE_FRACTION`], fail the verdict, naming the robot and the time.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use tandem_robot::engine::{live_rows, Evaluator, RobotSample, Sample, SampleSink, Tee};
use tandem_robot::kinematics::{CachedPose, Pose};
use tandem_robot::{Command, FormationController, RobotError};
use tandem_run::{CsvSink, Decimated, OutputDir, RunReport};
use tandem_scenario::ValidScenario;

use tandem_robot::engine::{Check, CheckCode, Verdict};
use tandem_robot::RobotSetup;
use tandem_scenario::{CmdType, PoseSource};

use crate::interface::{cmd_type_name, RobotInterface};
use crate::recording::{RecordTopic, Recording};
use crate::robot_node::{compose, now_stamp};
use crate::session::{
    DropWarning, RosNode, RosPublisher, RosSubscription, SessionOptions, TopicHealth,
};
use crate::sim::check_physical;
use crate::wire::msg::{
    AckermannDrive, AckermannDriveStamped, Header, Odometry, PoseStamped, RosMessage, Twist,
    TwistStamped, Vector3,
};
use crate::RosError;

/// A formation run on measured robots, one control update at a time: the controller, the
/// evaluator and the recorded rows, independent of how the poses arrive and the commands
/// leave (Zenoh in [`run_formation`], an in-process loop in tests).
pub struct LiveFormation<'a> {
    valid: &'a ValidScenario,
    ctl: FormationController<'a>,
    eval: Evaluator,
    poses: Vec<CachedPose>,
    rows: Vec<RobotSample>,
    flags: Vec<(bool, bool)>,
    per_sample: usize,
    recorded: usize,
}

impl<'a> LiveFormation<'a> {
    /// At rest, for a checked scenario.
    #[must_use]
    pub fn new(valid: &'a ValidScenario) -> Self {
        let cfg = valid.config();
        let n = cfg.robots.len();
        Self {
            valid,
            ctl: FormationController::new(valid.formation()),
            eval: Evaluator::new(valid.formation()),
            poses: Vec::with_capacity(n),
            rows: vec![RobotSample::default(); n],
            flags: vec![(false, false); n],
            per_sample: ((cfg.sample_period / cfg.control_period).round() as usize).max(1),
            recorded: 0,
        }
    }

    /// One control update at run time `t` \[s\]: each robot's pose (of its kinematic centre)
    /// and measured twist `(v, ω)`, in scenario order. Records the update (and a row every
    /// sample period into `sink`) and returns each robot's command; a non-finite pose is an
    /// error.
    pub fn update(
        &mut self,
        t: f64,
        poses: &[Pose],
        twists: &[(f64, f64)],
        sink: &mut (impl SampleSink + ?Sized),
    ) -> Result<&[Command], RobotError> {
        self.poses.clear();
        self.poses.extend(poses.iter().map(|p| CachedPose::new(*p)));
        self.ctl.update(t, &self.poses, twists)?;
        self.eval.record(t, &self.ctl, &self.poses);
        // The robots' own limits are not measured here: no flags.
        self.flags.resize(poses.len(), (false, false));
        self.eval.commanded(&self.ctl, &self.flags);
        if (self.eval.updates() - 1).is_multiple_of(self.per_sample) {
            self.row(t, twists, sink)?;
        }
        Ok(self.ctl.commands())
    }

    /// The last instant of a run at `t` \[s\]: the robots' final state is measured (errors,
    /// distances, a row if it falls on the sample period) and no command is sent, as the
    /// simulator ends its runs.
    pub fn finish_at(
        &mut self,
        t: f64,
        poses: &[Pose],
        twists: &[(f64, f64)],
        sink: &mut (impl SampleSink + ?Sized),
    ) -> Result<(), RobotError> {
        self.poses.clear();
        self.poses.extend(poses.iter().map(|p| CachedPose::new(*p)));
        self.ctl.update(t, &self.poses, twists)?;
        self.eval.record(t, &self.ctl, &self.poses);
        if self.eval.updates().is_multiple_of(self.per_sample) {
            self.row(t, twists, sink)?;
        }
        Ok(())
    }

    fn row(
        &mut self,
        t: f64,
        twists: &[(f64, f64)],
        sink: &mut (impl SampleSink + ?Sized),
    ) -> Result<(), RobotError> {
        let (centroid, centroid_d) = live_rows(&self.ctl, &self.poses, twists, &mut self.rows);
        let s = Sample {
            t,
            centroid,
            centroid_d,
            robots: &self.rows,
            pair: self.ctl.pair_state(),
        };
        if s.is_finite() {
            sink.record(&s)?;
            self.recorded += 1;
        }
        Ok(())
    }

    /// Control updates so far.
    #[must_use]
    pub fn updates(&self) -> usize {
        self.eval.updates()
    }

    /// Rows recorded so far.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.recorded
    }

    /// Period of the recorded rows \[s\].
    #[must_use]
    pub fn sample_period(&self) -> f64 {
        self.valid.config().control_period * self.per_sample as f64
    }

    /// `summary.json` of the run so far, with the run's time `run_time` \[s\].
    #[must_use]
    pub fn report(&self, source: &str, run_time: f64) -> RunReport {
        let cfg = self.valid.config();
        RunReport {
            schema: tandem_json::Schema::default(),
            summary: self.eval.finish(self.eval.updates()),
            scenario: source.to_string(),
            inner_loop: cfg.inner_loop,
            duration_s: run_time,
            step_s: cfg.step,
            control_period_s: cfg.control_period,
            sample_period_s: self.sample_period(),
            rows: self.recorded,
            formation_gains: cfg.law.gains(),
            wheel_designs: self.valid.designs().to_vec(),
            compute_time_s: run_time,
            sink_time_s: 0.0,
        }
    }
}

/// Index of a robot's topic in the recording: its commands, odometry and poses.
fn rec_topic(robot: usize, which: usize) -> usize {
    3 * robot + which
}

/// The rosbag2 recording of a live run: every topic the node used (each robot's commands
/// as sent, its odometry and poses as accepted), indexed by [`rec_topic`].
fn start_recording(
    dir: &Path,
    distro: &str,
    ifaces: &[RobotInterface],
) -> Result<Arc<Recording>, RosError> {
    let mut topics: Vec<Option<RecordTopic>> = vec![None; 3 * ifaces.len()];
    for (i, f) in ifaces.iter().enumerate() {
        topics[rec_topic(i, 0)] = Some(match f.cmd_type {
            CmdType::Twist => RecordTopic::of::<Twist>(&f.cmd_topic),
            CmdType::TwistStamped => RecordTopic::of::<TwistStamped>(&f.cmd_topic),
            CmdType::AckermannDriveStamped => {
                RecordTopic::of::<AckermannDriveStamped>(&f.cmd_topic)
            }
        });
        topics[rec_topic(i, 1)] = Some(RecordTopic::of::<Odometry>(&f.odom_topic));
        if f.pose_source == PoseSource::Pose {
            topics[rec_topic(i, 2)] = Some(RecordTopic::of::<PoseStamped>(&f.pose_topic));
        }
    }
    Recording::start(dir, distro, topics)
}

/// Most stale control periods a run may have, as a share of all, for the verdict to pass.
pub const MAX_STALE_FRACTION: f64 = 0.01;

/// Options of the formation node.
#[derive(Debug, Clone, PartialEq)]
pub struct FormationOptions {
    /// Run time \[s\] from the first fresh odometry of every robot (none: the scenario's
    /// `simulation.duration`).
    pub duration: Option<f64>,
    /// Odometry older than this \[s\] stops the fleet (zero commands) until it is fresh.
    pub odom_timeout: f64,
    /// Wait at most this long \[s\] for the first odometry of every robot.
    pub start_timeout: f64,
    /// `SCHED_FIFO` priority (1 to 99) of the control loop's thread, 0 for normal
    /// scheduling (see [`RealtimeScheduling`]).
    pub rt_priority: u8,
    /// Output directory (replaced atomically at the end).
    pub out: PathBuf,
}

/// Something the node wants its user to know (the library does not print).
#[derive(Debug, Clone, PartialEq)]
pub enum FormationEvent {
    /// A robot's interface: the data keys the node publishes to and subscribes from.
    Interface {
        /// The robot.
        robot: String,
        /// Keys published (commands).
        publishes: Vec<String>,
        /// Keys subscribed (odometry, poses).
        subscribes: Vec<String>,
    },
    /// No router yet: still trying.
    WaitingForRouter {
        /// Attempts so far.
        attempts: u64,
        /// Why the last failed.
        why: String,
    },
    /// Every robot's odometry arrived: the run's clock starts.
    Started,
    /// How the control loop's thread is scheduled (what [`RealtimeScheduling`] got).
    Scheduling(String),
    /// A robot's odometry is older than the timeout (or never came): zero commands to all.
    Stale {
        /// Run time \[s\].
        t: f64,
        /// The robot.
        robot: String,
        /// Age of its last odometry \[s\].
        age: f64,
    },
    /// Odometry is fresh again: control resumes.
    Resumed {
        /// Run time \[s\].
        t: f64,
    },
    /// Measurements were dropped (at most one event per topic per second).
    Dropped(DropWarning),
}

/// Timing of the control loop: lateness of each wake-up after its deadline \[s\].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Jitter {
    /// Loop iterations measured.
    pub samples: usize,
    /// Median lateness \[s\].
    pub p50_s: f64,
    /// 99th percentile \[s\].
    pub p99_s: f64,
    /// Largest \[s\].
    pub max_s: f64,
}

impl Jitter {
    /// From lateness values \[s\] (sorted in place).
    #[must_use]
    pub fn from_lateness(v: &mut [f64]) -> Self {
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[(((v.len() - 1) as f64) * p).round() as usize];
        Self {
            samples: v.len(),
            p50_s: q(0.5),
            p99_s: q(0.99),
            max_s: v[v.len() - 1],
        }
    }
}

/// A robot whose measurements were stale at the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LostRobot {
    /// The robot.
    pub robot: String,
    /// Run time since which it was stale \[s\].
    pub since_s: f64,
}

tandem_json::schema!(
    /// The schema tag of a [`LiveReport`].
    pub LiveSchema = "tandem.live/1"
);

/// What the live run did, beyond `summary.json` (written as `live.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveReport {
    /// Schema tag, `"tandem.live/1"`.
    pub schema: tandem_json::Schema<LiveSchema>,
    /// Run time \[s\] from the start of the clock.
    pub run_time_s: f64,
    /// Control periods with fresh odometry (commands from the law).
    pub control_updates: usize,
    /// Control periods with stale odometry (zero commands).
    pub stale_periods: usize,
    /// Commands published to each robot.
    pub commands_published: Vec<i64>,
    /// Odometry messages received (accepted) from each robot.
    pub odometry_received: Vec<u64>,
    /// Loop timing.
    pub jitter: Jitter,
    /// How the loop's thread was scheduled: `SCHED_FIFO <priority>`, or `normal` (with why,
    /// when real-time scheduling was asked for and refused).
    pub scheduling: String,
    /// The run ended on a stop request (SIGINT, SIGTERM), not at the end of its duration.
    pub interrupted: bool,
    /// Stale control periods / all control periods.
    pub stale_fraction: f64,
    /// Control periods in which each robot's measurements were stale.
    pub stale_periods_by_robot: Vec<usize>,
    /// Measurements dropped from each robot (did not decode, not finite, outside the
    /// physical range, wrong frame).
    pub measurements_dropped: Vec<u64>,
    /// Robots stale at the end of the run.
    pub lost_robots: Vec<LostRobot>,
    /// The distribution whose wire format was spoken.
    pub distro: String,
    /// Messages in the run's rosbag2 recording (`rosbag/`).
    pub rosbag_messages: u64,
    /// Messages the recording could not keep (its queue full, or its size cap reached).
    pub rosbag_dropped: u64,
}

/// A finished live run.
#[derive(Debug, Clone)]
pub struct LiveRun {
    /// `summary.json`.
    pub report: RunReport,
    /// `live.json`.
    pub live: LiveReport,
    /// The committed output directory.
    pub dir: PathBuf,
    /// Files written.
    pub files: Vec<String>,
}

#[derive(Debug, Clone, Copy)]
struct Measured {
    pose: Pose,
    v: f64,
    w: f64,
    at: Instant,
}

#[derive(Default)]
struct Latest {
    /// The world pose and twist, when the pose comes with the twist (odometry).
    odom: Option<Measured>,
    /// A world pose from a `PoseStamped` and when it came.
    pose: Option<(Pose, Instant)>,
}

impl Latest {
    /// The measurement the law uses for a pose source.
    fn measured(&self, source: PoseSource) -> Option<Measured> {
        match source {
            PoseSource::Odom | PoseSource::OdomInWorld => self.odom,
            PoseSource::Pose => self.pose.map(|(pose, at)| {
                let (v, w) = self.odom.map_or((0.0, 0.0), |m| (m.v, m.w));
                Measured { pose, v, w, at }
            }),
        }
    }
}

fn twist(v: f64, w: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: v,
            y: 0.0,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: w,
        },
    }
}

fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> RosError + 'a {
    move |source| {
        RosError::Run(tandem_run::RunError::Io {
            what,
            path: path.display().to_string(),
            source,
        })
    }
}

/// Validate the options against the scenario.
pub fn check_options(opts: &FormationOptions) -> Result<(), RosError> {
    if let Some(d) = opts.duration {
        if !(d.is_finite() && d > 0.0 && d <= 1e6) {
            return Err(RosError::Arg {
                flag: "--duration",
                why: format!("{d}: accepted (0, 1e6] s"),
            });
        }
    }
    if !(opts.odom_timeout.is_finite() && opts.odom_timeout > 0.0 && opts.odom_timeout <= 60.0) {
        return Err(RosError::Arg {
            flag: "--odom-timeout",
            why: format!("{}: accepted (0, 60] s", opts.odom_timeout),
        });
    }
    if !(opts.start_timeout.is_finite() && opts.start_timeout > 0.0 && opts.start_timeout <= 3600.0)
    {
        return Err(RosError::Arg {
            flag: "--start-timeout",
            why: format!("{}: accepted (0, 3600] s", opts.start_timeout),
        });
    }
    if opts.rt_priority > 99 {
        return Err(RosError::Arg {
            flag: "--rt-priority",
            why: format!("{}: accepted 0 (normal scheduling) to 99", opts.rt_priority),
        });
    }
    Ok(())
}

/// One robot's command publisher, in its interface's type.
pub enum CmdPublisher {
    /// `geometry_msgs/msg/Twist`.
    Twist(RosPublisher<Twist>),
    /// `geometry_msgs/msg/TwistStamped` in `base_link`.
    Stamped(RosPublisher<TwistStamped>),
    /// `ackermann_msgs/msg/AckermannDriveStamped`, converted by the robot's model.
    Ackermann(RosPublisher<AckermannDriveStamped>, Box<RobotSetup>),
}

impl CmdPublisher {
    fn new(
        node: &mut RosNode,
        iface: &RobotInterface,
        setup: &RobotSetup,
    ) -> Result<Self, RosError> {
        Ok(match iface.cmd_type {
            CmdType::Twist => Self::Twist(node.publisher(&iface.cmd_topic)?),
            CmdType::TwistStamped => Self::Stamped(node.publisher(&iface.cmd_topic)?),
            CmdType::AckermannDriveStamped => {
                Self::Ackermann(node.publisher(&iface.cmd_topic)?, Box::new(setup.clone()))
            }
        })
    }

    /// Publish the body twist `(v, ω)`; returns the CDR payload sent. After
    /// [`emergency_stop`] began, every command is a stop: the control loop may still be
    /// running on another thread and must not overwrite the last zero.
    pub fn publish(&self, v: f64, w: f64) -> Result<Vec<u8>, RosError> {
        let (v, w) = if HALTED.load(Ordering::SeqCst) {
            (0.0, 0.0)
        } else {
            (v, w)
        };
        let header = || Header {
            stamp: now_stamp(),
            frame_id: "base_link".into(),
        };
        fn send<M: RosMessage>(p: &RosPublisher<M>, m: &M) -> Result<Vec<u8>, RosError> {
            p.publish(m)?;
            Ok(m.to_cdr())
        }
        match self {
            Self::Twist(p) => send(p, &twist(v, w)),
            Self::Stamped(p) => send(
                p,
                &TwistStamped {
                    header: header(),
                    twist: twist(v, w),
                },
            ),
            Self::Ackermann(p, setup) => {
                let (speed, steering_angle) = setup.steering_of_twist(v, w).unwrap_or((0.0, 0.0));
                send(
                    p,
                    &AckermannDriveStamped {
                        header: header(),
                        drive: AckermannDrive {
                            steering_angle,
                            speed,
                            ..AckermannDrive::default()
                        },
                    },
                )
            }
        }
    }

    /// Publish a stop (a steered robot steers straight); returns the payload sent.
    pub fn publish_zero(&self) -> Result<Vec<u8>, RosError> {
        self.publish(0.0, 0.0)
    }

    /// Commands published so far.
    #[must_use]
    pub fn published(&self) -> i64 {
        match self {
            Self::Twist(p) => p.published(),
            Self::Stamped(p) => p.published(),
            Self::Ackermann(p, _) => p.published(),
        }
    }

    /// The data key.
    #[must_use]
    pub fn key(&self) -> &str {
        match self {
            Self::Twist(p) => p.key(),
            Self::Stamped(p) => p.key(),
            Self::Ackermann(p, _) => p.key(),
        }
    }
}

/// The command publishers of a running fleet, shared with [`emergency_stop`].
type SharedFleet = Arc<Vec<CmdPublisher>>;

static EMERGENCY: Mutex<Option<SharedFleet>> = Mutex::new(None);

/// Set once by [`emergency_stop`]: from then on every command published is a stop.
static HALTED: AtomicBool = AtomicBool::new(false);

/// Time given to the transport to send the last stops before the process exits \[s\].
const EMERGENCY_FLUSH_S: f64 = 0.2;

fn zero_all(cmd: &[CmdPublisher]) {
    // Three times: a lost sample must not leave a robot moving (each robot also stops by
    // itself after its command timeout). Errors are ignored: this runs on the way out.
    for _ in 0..3 {
        for p in cmd {
            let _ = p.publish_zero();
        }
    }
}

/// Send zero commands to every robot of the running formation, if one runs (for a panic
/// hook: the binary installs one that calls this before it exits). Every later command of
/// this process is a stop too, and the call returns after 0.2 s (`EMERGENCY_FLUSH_S`) so that the
/// transport has sent the stops when the process exits.
pub fn emergency_stop() {
    HALTED.store(true, Ordering::SeqCst);
    let fleet = EMERGENCY
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .clone();
    if let Some(f) = fleet {
        zero_all(&f);
        std::thread::sleep(Duration::from_secs_f64(EMERGENCY_FLUSH_S));
        zero_all(&f);
    }
}

/// Zero commands to every robot when dropped, whatever the way out (the end, an error
/// returned with `?`, an unwinding panic); registered for [`emergency_stop`] meanwhile.
struct ZeroGuard(SharedFleet);

impl ZeroGuard {
    fn new(cmd: Vec<CmdPublisher>) -> Self {
        let f = Arc::new(cmd);
        *EMERGENCY
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(Arc::clone(&f));
        Self(f)
    }
}

impl Drop for ZeroGuard {
    fn drop(&mut self) {
        zero_all(&self.0);
        *EMERGENCY
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = None;
    }
}

struct Fleet {
    names: Vec<String>,
    ifaces: Vec<RobotInterface>,
    latest: Vec<Arc<Mutex<Latest>>>,
    health: Vec<Vec<Arc<TopicHealth>>>,
    guard: ZeroGuard,
}

impl Fleet {
    fn read(&self) -> Vec<Option<Measured>> {
        self.latest
            .iter()
            .zip(&self.ifaces)
            .map(|(l, i)| {
                l.lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .measured(i.pose_source)
            })
            .collect()
    }

    fn accepted(&self) -> Vec<u64> {
        self.health
            .iter()
            .map(|h| h.iter().map(|t| t.accepted()).sum())
            .collect()
    }

    fn dropped(&self) -> Vec<u64> {
        self.health
            .iter()
            .map(|h| h.iter().map(|t| t.dropped()).sum())
            .collect()
    }

    fn warnings(&self, now: Instant, events: &mut impl FnMut(&FormationEvent)) {
        for h in self.health.iter().flatten() {
            if let Some(w) = h.warning(now) {
                events(&FormationEvent::Dropped(w));
            }
        }
    }

    fn publish(&self, cmds: &[(f64, f64)], rec: Option<&Recording>) -> Result<(), RosError> {
        for (i, (p, (v, w))) in self.guard.0.iter().zip(cmds).enumerate() {
            let b = p.publish(*v, *w)?;
            if let Some(r) = rec {
                r.record(rec_topic(i, 0), b);
            }
        }
        Ok(())
    }

    fn publish_zero(&self, rec: Option<&Recording>) -> Result<(), RosError> {
        for (i, p) in self.guard.0.iter().enumerate() {
            let b = p.publish_zero()?;
            if let Some(r) = rec {
                r.record(rec_topic(i, 0), b);
            }
        }
        Ok(())
    }
}

/// Real-time scheduling of the calling thread for the control loop: `SCHED_FIFO` at a
/// priority, as ros2_control's controller_manager asks for its update thread (priority 50),
/// so that a wake-up is not queued behind the ordinary threads of the node, the robots or
/// the rest of the machine (POSIX `pthread_setschedparam`, Linux). Without the privilege
/// (`CAP_SYS_NICE`, or an `rtprio` limit in `/etc/security/limits.conf`) the system refuses
/// and the thread stays at normal priority; [`Self::describe`] says which. The thread's
/// previous policy is restored on drop.
#[derive(Debug)]
pub struct RealtimeScheduling {
    described: String,
    #[cfg(target_os = "linux")]
    previous: Option<(libc::c_int, libc::sched_param)>,
}

impl RealtimeScheduling {
    /// Ask for `SCHED_FIFO` at `priority` (1 to 99; 0 asks for nothing).
    #[must_use]
    pub fn acquire(priority: u8) -> Self {
        if priority == 0 {
            return Self {
                described: "normal".into(),
                #[cfg(target_os = "linux")]
                previous: None,
            };
        }
        #[cfg(target_os = "linux")]
        {
            // SAFETY: pthread_self has no preconditions.
            let me = unsafe { libc::pthread_self() };
            let mut policy: libc::c_int = 0;
            let mut old = libc::sched_param { sched_priority: 0 };
            // SAFETY: `me` is this thread's handle; both out-pointers are valid locals.
            let got = unsafe { libc::pthread_getschedparam(me, &mut policy, &mut old) };
            let want = libc::sched_param {
                sched_priority: libc::c_int::from(priority),
            };
            // SAFETY: `me` is this thread's handle; `want` is a valid sched_param.
            let rc = unsafe { libc::pthread_setschedparam(me, libc::SCHED_FIFO, &want) };
            if rc == 0 {
                Self {
                    described: format!("SCHED_FIFO {priority}"),
                    previous: (got == 0).then_some((policy, old)),
                }
            } else {
                Self {
                    described: format!(
                        "normal (SCHED_FIFO {priority} refused: {}; grant CAP_SYS_NICE or an \
                         rtprio limit for real-time scheduling)",
                        std::io::Error::from_raw_os_error(rc)
                    ),
                    previous: None,
                }
            }
        }
        #[cfg(not(target_os = "linux"))]
        {
            Self {
                described: format!("normal (SCHED_FIFO {priority} is only asked for on Linux)"),
            }
        }
    }

    /// `SCHED_FIFO <priority>`, or `normal` with why.
    #[must_use]
    pub fn describe(&self) -> &str {
        &self.described
    }
}

impl Drop for RealtimeScheduling {
    fn drop(&mut self) {
        #[cfg(target_os = "linux")]
        if let Some((policy, param)) = self.previous.take() {
            // SAFETY: pthread_self has no preconditions; `param` was read from this thread
            // by acquire().
            unsafe {
                libc::pthread_setschedparam(libc::pthread_self(), policy, &param);
            }
        }
    }
}

/// Largest delay beyond the least one seen that [`StampDelay`] attributes to the transport
/// \[s\]; a larger one is taken as a jump of the sender's clock (or stamps that do not follow
/// the wall clock) and resets the estimate.
pub const MAX_EXTRA_DELAY_S: f64 = 0.05;

/// How fast [`StampDelay`]'s least delay may rise \[s per s\]: 100 µs per second follows two
/// free-running clocks apart by up to 100 ppm (crystals are within ±50 ppm), while the
/// estimate between two of the fastest samples stays within a few microseconds.
pub const DELAY_LEAK: f64 = 1e-4;

/// When a stamped measurement was taken, in the receiver's clock, from the sender's stamps:
/// the delay `receipt - stamp` (any clock offset included) is compared with the least delay
/// seen lately, and what exceeds it is the time the sample spent late in the transport or in
/// a scheduler queue. The sender's clock need not be synchronised with this one: only
/// differences of delays count. A zero stamp (a sender that does not stamp) or a delay more
/// than [`MAX_EXTRA_DELAY_S`] above the least means "taken at receipt".
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StampDelay {
    least: Option<(i128, Instant)>,
}

impl StampDelay {
    /// The extra delay \[s\] of a sample stamped `stamp` received at wall time `recv_ns`
    /// (ns since the epoch) and at instant `now`: how long before its receipt it was taken,
    /// beyond the least delay.
    pub fn extra(&mut self, stamp: &crate::wire::msg::Time, recv_ns: i128, now: Instant) -> f64 {
        if stamp.sec == 0 && stamp.nanosec == 0 {
            return 0.0;
        }
        let d = recv_ns - (i128::from(stamp.sec) * 1_000_000_000 + i128::from(stamp.nanosec));
        let least = match self.least {
            Some((l, at)) => {
                let leak =
                    (now.saturating_duration_since(at).as_secs_f64() * DELAY_LEAK * 1e9) as i128;
                (l + leak).min(d)
            }
            None => d,
        };
        let extra = (d - least) as f64 * 1e-9;
        if extra > MAX_EXTRA_DELAY_S {
            self.least = Some((d, now));
            return 0.0;
        }
        self.least = Some((least, now));
        extra
    }
}

fn wall_ns() -> i128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128)
}

/// The instant a measurement stamped `stamp`, received now, was taken.
fn taken_at(delay: &Mutex<StampDelay>, stamp: &crate::wire::msg::Time) -> Instant {
    let now = Instant::now();
    let extra = delay
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .extra(stamp, wall_ns(), now);
    now.checked_sub(Duration::from_secs_f64(extra.clamp(0.0, MAX_EXTRA_DELAY_S)))
        .unwrap_or(now)
}

/// A measured pose advanced to `now` along the exact arc of its measured body rates (the
/// odometry is up to one odometry period old when the law uses it).
fn predicted(m: &Measured, now: Instant) -> Pose {
    let dt = now.saturating_duration_since(m.at).as_secs_f64();
    let mut p = CachedPose::new(m.pose);
    p.advance(m.v, m.w, dt);
    p.pose
}

fn check_pose(p: &Pose, q: &crate::wire::msg::Quaternion) -> Result<(), String> {
    let m = tandem_robot::MAX_COORDINATE;
    if p.x.abs() > m || p.y.abs() > m {
        return Err(format!(
            "position ({:e}, {:e}) m is outside the physical range (|x|, |y| <= {m:e} m)",
            p.x, p.y
        ));
    }
    let n2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
    if !(0.5..=2.0).contains(&n2) {
        return Err(format!(
            "orientation quaternion has |q|^2 = {n2:e} (accepted a unit quaternion)"
        ));
    }
    Ok(())
}

fn check_frame(iface: &RobotInterface, frame: &str) -> Result<(), String> {
    if frame == iface.world_frame {
        Ok(())
    } else {
        Err(format!(
            "frame_id '{}' is not the world frame '{}' (pose_source = {})",
            frame.chars().take(80).collect::<String>(),
            iface.world_frame,
            match iface.pose_source {
                PoseSource::Pose => "pose",
                _ => "odom_in_world",
            }
        ))
    }
}

fn subscribe_robot(
    node: &mut RosNode,
    index: usize,
    iface: &RobotInterface,
    setup: &RobotSetup,
    latest: &Arc<Mutex<Latest>>,
    rec: &Arc<Recording>,
) -> Result<(Vec<RosSubscription>, Vec<Arc<TopicHealth>>), RosError> {
    let mut subs = Vec::new();
    let mut health = Vec::new();
    let reach = setup.twist_reach();
    let start = setup.start_pose();
    let h = TopicHealth::new(&iface.odom_topic);
    let l = Arc::clone(latest);
    let i = iface.clone();
    let r = Arc::clone(rec);
    let delay = Mutex::new(StampDelay::default());
    subs.push(node.subscribe_checked::<Odometry, _>(
        &iface.odom_topic,
        Arc::clone(&h),
        move |m| {
            let o = &m.message;
            let p = &o.pose.pose;
            let (v, w) = (o.twist.twist.linear.x, o.twist.twist.angular.z);
            check_physical(&reach, v, w)?;
            let local = Pose {
                x: p.position.x,
                y: p.position.y,
                phi: p.orientation.yaw(),
            };
            check_pose(&local, &p.orientation)?;
            let pose = match i.pose_source {
                PoseSource::Odom => compose(&start, &local),
                PoseSource::OdomInWorld => {
                    check_frame(&i, &o.header.frame_id)?;
                    local
                }
                // The pose comes from elsewhere; the odometry gives the twist only.
                PoseSource::Pose => local,
            };
            l.lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .odom = Some(Measured {
                pose,
                v,
                w,
                at: taken_at(&delay, &o.header.stamp),
            });
            r.record(rec_topic(index, 1), m.raw);
            Ok(())
        },
    )?);
    health.push(h);
    if iface.pose_source == PoseSource::Pose {
        let h = TopicHealth::new(&iface.pose_topic);
        let l = Arc::clone(latest);
        let i = iface.clone();
        let r = Arc::clone(rec);
        let delay = Mutex::new(StampDelay::default());
        subs.push(node.subscribe_checked::<PoseStamped, _>(
            &iface.pose_topic,
            Arc::clone(&h),
            move |m| {
                let p = &m.message.pose;
                let pose = Pose {
                    x: p.position.x,
                    y: p.position.y,
                    phi: p.orientation.yaw(),
                };
                check_pose(&pose, &p.orientation)?;
                check_frame(&i, &m.message.header.frame_id)?;
                l.lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .pose = Some((pose, taken_at(&delay, &m.message.header.stamp)));
                r.record(rec_topic(index, 2), m.raw);
                Ok(())
            },
        )?);
        health.push(h);
    }
    Ok((subs, health))
}

/// The one-line explanation of a robot whose measurements never came: what was expected,
/// and what the liveliness graph shows with similar names.
fn no_odometry(node: &RosNode, iface: &RobotInterface, waited: f64) -> RosError {
    let (topic, type_name) = if iface.pose_source == PoseSource::Pose {
        (iface.pose_topic.clone(), PoseStamped::TYPE_NAME)
    } else {
        (iface.odom_topic.clone(), Odometry::TYPE_NAME)
    };
    let graph = node.graph_topics(Duration::from_millis(800));
    let own = &node.identity().name;
    let last = |t: &str| t.rsplit('/').next().unwrap_or("").to_string();
    let similar = |t: &str| {
        t == topic
            || t == iface.cmd_topic
            || last(t) == last(&topic)
            || last(t) == last(&iface.cmd_topic)
            || t.split('/').any(|c| c == iface.name)
    };
    let mut seen: Vec<String> = graph
        .iter()
        .filter(|g| &g.node != own && similar(&g.topic))
        .map(|g| {
            format!(
                "{} {} [{}] by node {}",
                if g.publisher {
                    "publisher"
                } else {
                    "subscription"
                },
                g.topic,
                g.type_name,
                g.node
            )
        })
        .collect();
    seen.sort();
    seen.dedup();
    seen.truncate(8);
    RosError::NoOdometry(Box::new(crate::MissingOdometry {
        robot: iface.name.clone(),
        topic,
        type_name: type_name.to_string(),
        waited,
        cmd: format!("{} [{}]", iface.cmd_topic, cmd_type_name(iface.cmd_type)),
        seen: if seen.is_empty() {
            "nothing with a similar name".into()
        } else {
            seen.join("; ")
        },
    }))
}

/// Run the formation on live robots until the duration ends or `stop` is set, then send zero
/// commands and write the outputs into `opts.out` (atomically). `ifaces` gives each robot's
/// interface, in scenario order. `events` hears about the interfaces, stale and fresh
/// measurements and dropped ones.
pub fn run_formation(
    session: &SessionOptions,
    valid: &ValidScenario,
    ifaces: &[RobotInterface],
    source: &str,
    opts: &FormationOptions,
    stop: &AtomicBool,
    mut events: impl FnMut(&FormationEvent),
) -> Result<LiveRun, RosError> {
    check_options(opts)?;
    let cfg = valid.config();
    if ifaces.len() != cfg.robots.len() {
        return Err(RosError::Arg {
            flag: "formation",
            why: format!(
                "{} robot interfaces for {} robots",
                ifaces.len(),
                cfg.robots.len()
            ),
        });
    }
    let duration = opts.duration.unwrap_or(cfg.duration);
    let out = OutputDir::begin(&opts.out).map_err(tandem_run::RunError::from)?;
    let z = session.open_until(stop, |attempts, why| {
        events(&FormationEvent::WaitingForRouter {
            attempts,
            why: why.to_string(),
        })
    })?;
    let mut node = RosNode::new(z, session, "tandem_formation")?;
    let names: Vec<String> = cfg.robots.iter().map(|r| r.name().to_string()).collect();
    let latest: Vec<Arc<Mutex<Latest>>> = names
        .iter()
        .map(|_| Arc::new(Mutex::new(Latest::default())))
        .collect();
    let rec = start_recording(&out.path().join("rosbag"), session.distro.name(), ifaces)?;
    let mut subs = Vec::new();
    let mut health = Vec::new();
    let mut cmd = Vec::new();
    for (index, ((iface, setup), l)) in ifaces.iter().zip(&cfg.robots).zip(&latest).enumerate() {
        let (s, h) = subscribe_robot(&mut node, index, iface, setup, l, &rec)?;
        let p = CmdPublisher::new(&mut node, iface, setup)?;
        events(&FormationEvent::Interface {
            robot: iface.name.clone(),
            publishes: vec![p.key().to_string()],
            subscribes: s.iter().map(|s| s.key().to_string()).collect(),
        });
        subs.extend(s);
        health.push(h);
        cmd.push(p);
    }
    let fleet = Fleet {
        names,
        ifaces: ifaces.to_vec(),
        latest,
        health,
        guard: ZeroGuard::new(cmd),
    };
    let period = cfg.control_period;
    let timeout = Duration::from_secs_f64(opts.odom_timeout);

    // Wait for every robot (zero commands meanwhile), bounded in time.
    let wait_start = Instant::now();
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(RosError::Arg {
                flag: "formation",
                why: "interrupted before the robots' odometry arrived".into(),
            });
        }
        let r = fleet.read();
        let now = Instant::now();
        fleet.warnings(now, &mut events);
        if r.iter()
            .all(|m| m.is_some_and(|m| now.duration_since(m.at) <= timeout))
        {
            break;
        }
        if now.duration_since(wait_start).as_secs_f64() > opts.start_timeout {
            let i = r.iter().position(Option::is_none).unwrap_or(0);
            return Err(no_odometry(&node, &fleet.ifaces[i], opts.start_timeout));
        }
        fleet.publish_zero(Some(&rec))?;
        std::thread::sleep(Duration::from_millis(20));
    }
    events(&FormationEvent::Started);

    let n_robots = fleet.names.len();
    let csv_path = out.path().join("timeseries.csv");
    let file = File::create(&csv_path).map_err(io("cannot write", &csv_path))?;
    let mut csv = CsvSink::new(BufWriter::with_capacity(1 << 16, file), cfg);
    let mut plot = Decimated::new(tandem_run::plot_rows(n_robots));
    let mut live = LiveFormation::new(valid);
    let mut lateness: Vec<f64> = Vec::new();
    let mut stale = false;
    let mut stale_periods = 0usize;
    let mut periods = 0usize;
    let mut stale_by_robot = vec![0usize; n_robots];
    let mut stale_since: Vec<Option<f64>> = vec![None; n_robots];
    let mut first_stale: Option<(f64, usize)> = None;
    let mut n: u64 = 0;
    let (mut poses, mut twists) = (Vec::new(), Vec::new());
    let mut cmds: Vec<(f64, f64)> = Vec::new();
    // Held to the end of the loop: the thread's scheduling is restored when it drops.
    let realtime = RealtimeScheduling::acquire(opts.rt_priority);
    events(&FormationEvent::Scheduling(realtime.describe().to_string()));
    let t0 = Instant::now();
    let mut interrupted = false;
    let run_time;
    loop {
        let deadline = t0 + Duration::from_secs_f64(n as f64 * period);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        let now = Instant::now();
        lateness.push(now.saturating_duration_since(deadline).as_secs_f64());
        let t = now.duration_since(t0).as_secs_f64();
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            run_time = t;
            break;
        }
        if t >= duration {
            run_time = t;
            break;
        }
        fleet.warnings(now, &mut events);
        let r = fleet.read();
        periods += 1;
        let mut old = None;
        for (i, m) in r.iter().enumerate() {
            let age = m.map_or(f64::INFINITY, |m| now.duration_since(m.at).as_secs_f64());
            if age > opts.odom_timeout {
                stale_by_robot[i] += 1;
                stale_since[i].get_or_insert(t);
                first_stale.get_or_insert((t, i));
                if old.is_none() {
                    old = Some((i, age));
                }
            } else {
                stale_since[i] = None;
            }
        }
        match old {
            None => {
                if stale {
                    stale = false;
                    events(&FormationEvent::Resumed { t });
                }
                poses.clear();
                twists.clear();
                for m in r.iter().flatten() {
                    poses.push(predicted(m, now));
                    twists.push((m.v, m.w));
                }
                let commands = live
                    .update(t, &poses, &twists, &mut Tee(&mut csv, &mut plot))
                    .map_err(|e| match e {
                        // The file the user will look for, not the staging directory's.
                        tandem_robot::RobotError::Sink(why) => {
                            io("cannot write", &opts.out.join("timeseries.csv"))(
                                std::io::Error::other(why),
                            )
                        }
                        e => tandem_run::RunError::from(e).into(),
                    })?;
                cmds.clear();
                let finite = commands.iter().all(|c| c.v.is_finite() && c.w.is_finite());
                cmds.extend(
                    commands
                        .iter()
                        .map(|c| if finite { (c.v, c.w) } else { (0.0, 0.0) }),
                );
                fleet.publish(&cmds, Some(&rec))?;
            }
            Some((i, age)) => {
                fleet.publish_zero(Some(&rec))?;
                stale_periods += 1;
                if !stale {
                    stale = true;
                    events(&FormationEvent::Stale {
                        t,
                        robot: fleet.names[i].clone(),
                        age,
                    });
                }
            }
        }
        n += 1;
        // If the loop fell behind by more than a period, skip the missed deadlines.
        let behind = (Instant::now().duration_since(t0).as_secs_f64() / period) as u64;
        if behind > n {
            n = behind;
        }
    }
    let counts = fleet.accepted();
    let dropped = fleet.dropped();
    let published: Vec<i64> = fleet.guard.0.iter().map(CmdPublisher::published).collect();
    // Zero commands now (the guard sends them again when dropped).
    fleet.publish_zero(Some(&rec))?;
    zero_all(&fleet.guard.0);
    drop(subs);
    let (bag, record_lost) = rec.finish()?;

    let mut report = live.report(source, run_time);
    let stale_fraction = if periods == 0 {
        0.0
    } else {
        stale_periods as f64 / periods as f64
    };
    let lost: Vec<LostRobot> = stale_since
        .iter()
        .enumerate()
        .filter_map(|(i, s)| {
            s.map(|since_s| LostRobot {
                robot: fleet.names[i].clone(),
                since_s,
            })
        })
        .collect();
    live_checks(
        &mut report.summary,
        stale_fraction,
        first_stale.map(|(t, i)| (t, fleet.names[i].as_str())),
        &lost,
    );
    let live_report = LiveReport {
        schema: tandem_json::Schema::default(),
        run_time_s: run_time,
        control_updates: live.updates(),
        stale_periods,
        commands_published: published,
        odometry_received: counts,
        jitter: Jitter::from_lateness(&mut lateness),
        scheduling: realtime.describe().to_string(),
        interrupted,
        stale_fraction,
        stale_periods_by_robot: stale_by_robot,
        measurements_dropped: dropped,
        lost_robots: lost,
        distro: session.distro.name().to_string(),
        rosbag_messages: bag.messages,
        rosbag_dropped: bag.skipped + record_lost,
    };
    csv.finish()
        .map_err(tandem_run::RunError::from)?
        .flush()
        .map_err(io("cannot write", &csv_path))?;
    let mut files = vec!["timeseries.csv".to_string()];
    let write = |name: &str, text: &str| -> Result<(), RosError> {
        let p = out.path().join(name);
        std::fs::write(&p, text).map_err(io("cannot write", &p))
    };
    let json = |v: &dyn erased::Json| v.to_json();
    write("summary.json", &json(&report)?)?;
    files.push("summary.json".into());
    write("live.json", &json(&live_report)?)?;
    files.push("live.json".into());
    let samples = plot.into_samples();
    let mut run_cfg = cfg.clone();
    run_cfg.duration = run_time.max(cfg.step);
    let figures = if samples.len() >= 2 {
        tandem_run::figures::figures(&run_cfg, &samples).map_err(tandem_run::RunError::from)?
    } else {
        Vec::new()
    };
    for f in &figures {
        write(&f.file, &f.svg)?;
        files.push(f.file.clone());
    }
    write("report.html", &tandem_run::report_html(&report, &figures))?;
    files.push("report.html".into());
    files.push("rosbag/".into());
    let dir = out.commit().map_err(tandem_run::RunError::from)?;
    drop(fleet);
    Ok(LiveRun {
        report,
        live: live_report,
        dir,
        files,
    })
}

/// Add the live run's checks to a summary and set its verdict again: stale periods at most
/// [`MAX_STALE_FRACTION`] of all (naming the first robot and time stale), and no robot lost
/// (naming each and since when).
pub fn live_checks(
    summary: &mut tandem_robot::Summary,
    stale_fraction: f64,
    first_stale: Option<(f64, &str)>,
    lost: &[LostRobot],
) {
    let first = first_stale.map_or(String::new(), |(t, r)| {
        format!(", first {r} at t = {t:.2} s")
    });
    summary.checks.push(Check {
        name: format!("odometry fresh: stale control periods (fraction){first}"),
        code: CheckCode::OdometryFresh,
        value: stale_fraction,
        limit: MAX_STALE_FRACTION,
        pass: stale_fraction <= MAX_STALE_FRACTION,
    });
    let which = lost
        .iter()
        .map(|l| format!("{} lost since t = {:.2} s", l.robot, l.since_s))
        .collect::<Vec<_>>()
        .join(", ");
    summary.checks.push(Check {
        name: if lost.is_empty() {
            "no robot lost (odometry stale at the end of the run)".into()
        } else {
            format!("no robot lost (odometry stale at the end of the run): {which}")
        },
        code: CheckCode::NoRobotLost,
        value: lost.len() as f64,
        limit: 0.0,
        pass: lost.is_empty(),
    });
    summary.verdict = if summary.checks.iter().all(|c| c.pass) {
        Verdict::Pass
    } else {
        Verdict::Fail
    };
}

mod erased {
    use crate::RosError;

    /// Pretty JSON of a serialisable value.
    pub(super) trait Json {
        fn to_json(&self) -> Result<String, RosError>;
    }

    impl<T: serde::Serialize> Json for T {
        fn to_json(&self) -> Result<String, RosError> {
            tandem_json::to_text(self).map_err(|e| RosError::Run(tandem_run::RunError::Json(e)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::SimRobot;
    use tandem_scenario::Scenario;

    fn scenario(overrides: &[&str]) -> ValidScenario {
        let o: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
        Scenario::parse_with_overrides(tandem_scenario::DEFAULT_TOML, &o)
            .unwrap()
            .validate()
            .unwrap()
    }

    /// The node's update path closed around the library's simulated robots, stepped in
    /// process with ideal timing (no network, odometry read at each control instant), gives
    /// the same run as `tandem_robot::simulate`: the same paths and the same summary. The
    /// only difference is each pose's heading sine and cosine, recomputed from the measured
    /// heading instead of rotated step by step (about 1e-16).
    fn live_equals_simulate(valid: &ValidScenario) {
        let cfg = valid.config();
        let mut rows: Vec<tandem_robot::engine::OwnedSample> = Vec::new();
        let sim = tandem_robot::simulate(valid.formation(), &mut rows, |_| {}).unwrap();
        let mut robots: Vec<SimRobot> = cfg
            .robots
            .iter()
            .map(|r| SimRobot::from_scenario(valid, r.name(), None).unwrap())
            .collect();
        let mut live = LiveFormation::new(valid);
        let mut kept: Vec<tandem_robot::engine::OwnedSample> = Vec::new();
        let nc = valid.formation().steps_per_control();
        let updates = valid.steps() / nc;
        for k in 0..updates {
            let t = (k * nc) as f64 * cfg.step;
            let states: Vec<_> = robots.iter().map(SimRobot::state).collect();
            let poses: Vec<Pose> = states.iter().map(|s| s.pose).collect();
            let twists: Vec<(f64, f64)> =
                states.iter().map(|s| (s.signals.v, s.signals.w)).collect();
            let cmds = live.update(t, &poses, &twists, &mut kept).unwrap().to_vec();
            for (r, c) in robots.iter_mut().zip(&cmds) {
                r.command(c.v, c.w);
            }
            for r in &mut robots {
                for _ in 0..nc {
                    r.step();
                }
            }
        }
        let t_end = (updates * nc) as f64 * cfg.step;
        let states: Vec<_> = robots.iter().map(SimRobot::state).collect();
        let poses: Vec<Pose> = states.iter().map(|s| s.pose).collect();
        let twists: Vec<(f64, f64)> = states.iter().map(|s| (s.signals.v, s.signals.w)).collect();
        live.finish_at(t_end, &poses, &twists, &mut kept).unwrap();
        assert_eq!(live.updates(), sim.control_updates);
        let per = ((cfg.sample_period / cfg.control_period).round() as usize).max(1);
        let mut worst = 0.0f64;
        for (j, s) in kept.iter().enumerate() {
            let want = &rows[j * per * nc / valid.formation().steps_per_sample()];
            assert!((s.t - want.t).abs() < 1e-9, "{} vs {}", s.t, want.t);
            for (a, b) in s.robots.iter().zip(&want.robots) {
                worst = worst.max((a.x - b.x).abs()).max((a.y - b.y).abs());
            }
        }
        assert!(kept.len() > 100);
        assert!(worst < 1e-9, "paths differ by {worst} m");
        let report = live.report("test", cfg.duration);
        let l = &report.summary;
        for (a, b) in [
            (l.min_distance_m, sim.min_distance_m),
            (l.min_clearance_m, sim.min_clearance_m),
            (l.worst_tracking_m(), sim.worst_tracking_m()),
            (l.safety_active_fraction, sim.safety_active_fraction),
        ] {
            assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-3), "{a} vs {b}");
        }
        assert_eq!(l.collision, sim.collision);
        assert_eq!(l.law, sim.law);
    }

    #[test]
    fn live_formation_reproduces_simulate_for_the_pair_and_for_fleets() {
        live_equals_simulate(&scenario(&[
            "simulation.duration=5",
            "simulation.inner_loop=\"ideal\"",
            "evaluation.settling_time=1",
        ]));
        live_equals_simulate(&scenario(&[
            "simulation.duration=8",
            "simulation.control_period=0.01",
            "evaluation.settling_time=1",
        ]));
        // A mixed fleet (a car and two differential robots, the slot law) with the filter.
        let text = include_str!("../../../scenarios/mixed3.toml")
            .replace("duration = 200.0", "duration = 12.0")
            .replace("settling_time = 40.0", "settling_time = 5.0")
            .replace("max_position_error = 0.02", "")
            + "\n[safety]\nenabled = true\n";
        let v = tandem_scenario::Scenario::parse(&text)
            .unwrap()
            .validate()
            .unwrap();
        assert!(v.config().safety.is_some() && v.config().robots.len() == 3);
        live_equals_simulate(&v);
    }

    /// A sender 1000 s ahead of this clock, 2 ms of transport at best: a sample held up
    /// 7 ms more is dated 7 ms before its receipt, one on time at its receipt; a zero stamp
    /// and a clock jump mean "taken at receipt"; the least delay rises by 100 us a second.
    #[test]
    fn stamp_delay_dates_late_samples_by_their_stamps() {
        use crate::wire::msg::Time;
        let t0 = Instant::now();
        let ahead: i128 = 1_000_000_000_000;
        let stamp = |ns: i128| Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        };
        let base: i128 = 1_700_000_000_000_000_000;
        let mut d = StampDelay::default();
        let ms = 1_000_000i128;
        // Taken at base + 20k ms (sender's clock: + ahead), received 2 ms later.
        let at = |k: i128| base + ahead + 20 * k * ms;
        let recv = |k: i128, late: i128| base + 20 * k * ms + 2 * ms + late;
        let inst = |k: u64| t0 + Duration::from_millis(20 * k);
        assert_eq!(d.extra(&stamp(at(0)), recv(0, 0), inst(0)), 0.0);
        assert_eq!(d.extra(&stamp(at(1)), recv(1, 0), inst(1)), 0.0);
        // (Less the 2 us the least rose by over the 20 ms since the last sample.)
        let late = d.extra(&stamp(at(2)), recv(2, 7 * ms), inst(2));
        assert!((late - 0.007).abs() < 2.1e-6, "{late}");
        let on_time = d.extra(&stamp(at(3)), recv(3, 0), inst(3));
        assert!(on_time.abs() < 1e-9, "{on_time}");
        assert_eq!(d.extra(&Time::default(), recv(4, 0), inst(4)), 0.0);
        // The sender's clock steps back 10 s: the first sample resets, the next is on time.
        assert_eq!(
            d.extra(&stamp(at(5) - 10_000 * ms), recv(5, 0), inst(5)),
            0.0
        );
        let after = d.extra(&stamp(at(6) - 10_000 * ms), recv(6, 3 * ms), inst(6));
        assert!((after - 0.003).abs() < 2.1e-6, "{after}");
        // One second without a new least: the least rose by 100 us.
        let mut d = StampDelay::default();
        d.extra(&stamp(at(0)), recv(0, 0), t0);
        let x = d.extra(
            &stamp(at(50)),
            recv(50, 5 * ms),
            t0 + Duration::from_secs(1),
        );
        assert!((x - 0.0049).abs() < 1e-6, "{x}");
    }

    #[cfg(target_os = "linux")]
    fn policy_of_this_thread() -> libc::c_int {
        let mut policy: libc::c_int = -1;
        let mut p = libc::sched_param { sched_priority: 0 };
        // SAFETY: this thread's handle and two valid out-pointers.
        let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut p) };
        assert_eq!(rc, 0);
        policy
    }

    #[test]
    #[cfg(target_os = "linux")]
    fn realtime_scheduling_is_granted_and_restored_or_refused_with_why() {
        // On a thread of its own: the test harness's threads keep their scheduling.
        std::thread::spawn(|| {
            assert_eq!(RealtimeScheduling::acquire(0).describe(), "normal");
            assert_eq!(policy_of_this_thread(), libc::SCHED_OTHER);
            let before = policy_of_this_thread();
            {
                let rt = RealtimeScheduling::acquire(50);
                if rt.describe() == "SCHED_FIFO 50" {
                    assert_eq!(policy_of_this_thread(), libc::SCHED_FIFO);
                } else {
                    // An unprivileged machine: refused, said so, and nothing changed.
                    assert!(
                        rt.describe().starts_with("normal (SCHED_FIFO 50 refused: "),
                        "{}",
                        rt.describe()
                    );
                    assert_eq!(policy_of_this_thread(), before);
                }
            }
            assert_eq!(policy_of_this_thread(), before);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn jitter_quantiles_and_option_ranges() {
        let mut v: Vec<f64> = (0..=100).map(f64::from).collect();
        v.reverse();
        let j = Jitter::from_lateness(&mut v);
        assert_eq!(
            (j.samples, j.p50_s, j.p99_s, j.max_s),
            (101, 50.0, 99.0, 100.0)
        );
        assert_eq!(Jitter::from_lateness(&mut []).samples, 0);
        let ok = FormationOptions {
            duration: None,
            odom_timeout: 0.3,
            start_timeout: 30.0,
            rt_priority: 50,
            out: "x".into(),
        };
        assert!(check_options(&ok).is_ok());
        for bad in [
            FormationOptions {
                odom_timeout: 0.0,
                ..ok.clone()
            },
            FormationOptions {
                duration: Some(f64::NAN),
                ..ok.clone()
            },
            FormationOptions {
                start_timeout: -1.0,
                ..ok.clone()
            },
            FormationOptions {
                rt_priority: 100,
                ..ok.clone()
            },
        ] {
            assert!(matches!(check_options(&bad), Err(RosError::Arg { .. })));
        }
    }

    #[test]
    fn predicted_pose_follows_the_measured_arc() {
        let m = Measured {
            pose: Pose {
                x: 0.0,
                y: 0.0,
                phi: 0.0,
            },
            v: 0.2,
            w: 0.5,
            at: Instant::now(),
        };
        let later = m.at + Duration::from_millis(400);
        let p = predicted(&m, later);
        // Closed form of the arc: x = (v/ω) sin(ωt), y = (v/ω)(1 − cos(ωt)).
        let (r, a): (f64, f64) = (0.2 / 0.5, 0.5 * 0.4);
        assert!((p.x - r * a.sin()).abs() < 1e-12 && (p.y - r * (1.0 - a.cos())).abs() < 1e-12);
        assert!((p.phi - a).abs() < 1e-12);
    }
}
