//! The identification experiment (`tandem-ros experiment`): an excitation
//! ([`tandem_ident::excitation::Plan`]) played open loop on a robot's wheel motors through
//! ros2_control's forward command controller, and what came back recorded.
//!
//! * Commands: `std_msgs/msg/Float64MultiArray` on `NS/forward_command_controller/commands`,
//!   one voltage \[V\] per joint in the order of `joints`, sent at `rate`; each element
//!   clamped to ± `max_command`.
//! * Measurements: `sensor_msgs/msg/JointState` on `NS/joint_states`. The wheel speed used
//!   is the `velocity` field when the messages carry it for every joint, else the finite
//!   difference of `position` ([`Measure`]); `experiment.json` says which.
//! * Safety: `max_command` must not exceed the scenario's `voltage_limit`, and the plan's
//!   peak `|level| + |amplitude|` must not exceed `max_command` (both refused before
//!   anything is sent); the run aborts when a joint's speed exceeds `max_joint_speed`, when
//!   no joint state came for `stale_timeout` (0.2 s by default), or on `stop` (Ctrl-C).
//!   Every way out — the end, an abort, an error, an unwinding panic — sends the holding
//!   level, then zero ([`HoldThenZero`]); a panic, zero ([`emergency_stop`]).
//! * Output (written atomically, [`tandem_run::OutputDir`]): `OUT/rosbag/` (rosbag2: MCAP
//!   and `metadata.yaml`, the commands as sent and the joint states as received) and
//!   `OUT/experiment.json` ([`ExperimentRecord`], defined in `tandem-ident` so that
//!   `tandem identify OUT --experiment` reads it without a ROS dependency). An aborted experiment still leaves a
//!   valid bag, with `"aborted": "<reason>"` in `experiment.json`.
//!
//! A joint missing from the robot's joint states is an error before anything is played.

use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use tandem_ident::excitation::{ExcitationError, Plan};
pub use tandem_ident::experiment::{ExperimentRecord, Measure, BAG_DIR, EXPERIMENT_JSON};
use tandem_run::OutputDir;

use crate::joint_states::JointListener;
use crate::recording::{now_ns, RecordTopic, Recording};
use crate::ros2_control::{commands_topic, JOINT_STATES_TOPIC};
use crate::session::{RosNode, RosPublisher, SessionOptions};
use crate::wire::msg::{Float64MultiArray, JointState, RosMessage};
use crate::wire::rmw::resolve_topic;
use crate::RosError;

/// Default: abort when no joint state came for this long \[s\].
pub const STALE_TIMEOUT: f64 = 0.2;

/// Options of an experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentOptions {
    /// The robot's name.
    pub robot: String,
    /// Its namespace (`/r1`).
    pub namespace: String,
    /// Wheel joints in command order.
    pub joints: Vec<String>,
    /// The forward command controller's name: commands on `NS/<controller>/commands`.
    pub controller: String,
    /// What to play.
    pub plan: Plan,
    /// Cap on each command \[V\], in (0, `voltage_limit`].
    pub max_command: f64,
    /// The scenario's voltage limit \[V\].
    pub voltage_limit: f64,
    /// Abort when a joint turns faster than this \[rad/s\], > 0.
    pub max_joint_speed: f64,
    /// Command rate \[Hz\], in \[1, 1000\].
    pub rate: f64,
    /// Wait at most this long for the first joint state \[s\], in (0, 3600].
    pub start_timeout: f64,
    /// Abort when no joint state came for this long \[s\], in (0, 10].
    pub stale_timeout: f64,
    /// Output directory.
    pub out: PathBuf,
}

fn arg(flag: &'static str, why: String) -> RosError {
    RosError::Arg { flag, why }
}

/// An excitation's range error as the command-line flag of its field.
#[must_use]
pub fn excitation_arg(e: ExcitationError) -> RosError {
    let flag = match &e {
        ExcitationError::OutOfRange { field, .. } => match *field {
            "time_constant" => "--time-constant",
            "bit_period" => "--bit-period",
            "duration" => "--duration",
            "level" => "--level",
            "amplitude" => "--amplitude",
            "settle" => "--settle",
            "joints" => "--joints",
            _ => "--signal",
        },
        _ => "--signal",
    };
    RosError::Arg {
        flag,
        why: e.to_string(),
    }
}

impl ExperimentOptions {
    /// Check every range and the safety caps before anything is sent.
    pub fn validate(&self) -> Result<(), RosError> {
        self.plan.validate().map_err(excitation_arg)?;
        if self.plan.joints != self.joints.len() {
            return Err(arg(
                "--joints",
                format!(
                    "{} joints named for a plan of {}",
                    self.joints.len(),
                    self.plan.joints
                ),
            ));
        }
        let distinct: std::collections::BTreeSet<&String> = self.joints.iter().collect();
        if distinct.len() != self.joints.len() || self.joints.iter().any(|j| j.trim().is_empty()) {
            return Err(arg(
                "--joints",
                format!(
                    "'{}': accepted distinct, non-empty names",
                    self.joints.join(",")
                ),
            ));
        }
        let (m, lim) = (self.max_command, self.voltage_limit);
        if !(m.is_finite() && m > 0.0 && m <= lim) {
            return Err(arg(
                "--max-command",
                format!("{m} V: accepted (0, {lim}] V (the scenario's voltage_limit of the robot)"),
            ));
        }
        let peak = self.plan.excitation.peak();
        if peak > m {
            return Err(arg(
                "--amplitude",
                format!(
                    "|level| + |amplitude| = {peak} V exceeds --max-command {m} V: lower the level or the amplitude"
                ),
            ));
        }
        let s = self.max_joint_speed;
        if !(s.is_finite() && s > 0.0) {
            return Err(arg(
                "--max-joint-speed",
                format!("{s}: accepted a finite speed > 0 rad/s"),
            ));
        }
        if !(self.rate.is_finite() && (1.0..=1000.0).contains(&self.rate)) {
            return Err(arg(
                "--rate",
                format!("{}: accepted [1, 1000] Hz", self.rate),
            ));
        }
        let t = self.start_timeout;
        if !(t.is_finite() && t > 0.0 && t <= 3600.0) {
            return Err(arg("--start-timeout", format!("{t}: accepted (0, 3600] s")));
        }
        let t = self.stale_timeout;
        if !(t.is_finite() && t > 0.0 && t <= 10.0) {
            return Err(arg("--stale-timeout", format!("{t}: accepted (0, 10] s")));
        }
        Ok(())
    }
}

/// What `run_experiment` gives back: the record and where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentReport {
    /// `experiment.json`'s content.
    pub record: ExperimentRecord,
    /// The committed output directory.
    pub dir: PathBuf,
    /// Messages in the bag.
    pub bag_messages: u64,
}

/// What the experiment wants its user to know.
#[derive(Debug, Clone, PartialEq)]
pub enum ExperimentEvent {
    /// No router yet: still trying.
    WaitingForRouter {
        /// Attempts so far.
        attempts: u64,
        /// Why the last failed.
        why: String,
    },
    /// The first joint state came and names every joint: playing.
    Started {
        /// Which field gives the speeds.
        measurement: Measure,
        /// The plan's length \[s\].
        total: f64,
    },
    /// Stopped early (the bag is still written).
    Aborted(String),
}

/// The command publishers of the experiments and verifications running in this process,
/// for [`emergency_stop`].
static EMERGENCY: Mutex<Vec<(u64, CommandPublisher, usize)>> = Mutex::new(Vec::new());

/// A shared publisher of voltage commands.
pub type CommandPublisher = Arc<RosPublisher<Float64MultiArray>>;
static NEXT_EMERGENCY_ID: AtomicU64 = AtomicU64::new(0);
/// Set by [`emergency_stop`]: every later command of this process is zero.
static HALTED: AtomicBool = AtomicBool::new(false);

/// Publish the voltages `u` (zeros once [`emergency_stop`] ran) and return what was sent.
pub fn send_command(
    publisher: &RosPublisher<Float64MultiArray>,
    mut u: Vec<f64>,
) -> Result<Float64MultiArray, RosError> {
    if HALTED.load(Ordering::SeqCst) {
        u.iter_mut().for_each(|v| *v = 0.0);
    }
    let m = Float64MultiArray::flat(u);
    publisher.publish(&m)?;
    Ok(m)
}

/// Zero commands to every wheel of every running experiment and verification (for a panic
/// hook: the binary installs one that calls this before it exits, when no destructor runs),
/// twice 0.2 s apart so that the transport has sent them.
pub fn emergency_stop() {
    HALTED.store(true, Ordering::SeqCst);
    let pubs: Vec<(CommandPublisher, usize)> = EMERGENCY
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .iter()
        .map(|(_, p, n)| (Arc::clone(p), *n))
        .collect();
    if pubs.is_empty() {
        return;
    }
    for round in 0..2 {
        for (p, n) in &pubs {
            let _ = p.publish(&Float64MultiArray::flat(vec![0.0; *n]));
        }
        if round == 0 {
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

/// A command publisher registered for [`emergency_stop`] while this lives.
pub struct EmergencyZero(u64);

impl EmergencyZero {
    /// Register `publisher` of `joints` voltages.
    #[must_use]
    pub fn register(publisher: &CommandPublisher, joints: usize) -> Self {
        let id = NEXT_EMERGENCY_ID.fetch_add(1, Ordering::Relaxed);
        EMERGENCY
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .push((id, Arc::clone(publisher), joints));
        Self(id)
    }
}

impl Drop for EmergencyZero {
    fn drop(&mut self) {
        EMERGENCY
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .retain(|(id, _, _)| *id != self.0);
    }
}

/// Sends the holding level, then zero, when dropped: every way out of the experiment.
pub struct HoldThenZero<'a> {
    publisher: &'a RosPublisher<Float64MultiArray>,
    rec: Option<&'a Recording>,
    level: Vec<f64>,
    sent: &'a std::sync::atomic::AtomicU64,
}

impl<'a> HoldThenZero<'a> {
    /// On drop: `level` \[V\] (one per joint) on `publisher`, then zeros; each command
    /// counted in `sent` and, with `rec`, recorded as its topic 0.
    #[must_use]
    pub fn new(
        publisher: &'a RosPublisher<Float64MultiArray>,
        rec: Option<&'a Recording>,
        level: Vec<f64>,
        sent: &'a std::sync::atomic::AtomicU64,
    ) -> Self {
        Self {
            publisher,
            rec,
            level,
            sent,
        }
    }

    fn send(&self, u: Vec<f64>) {
        if let Ok(m) = send_command(self.publisher, u) {
            self.sent.fetch_add(1, Ordering::Relaxed);
            if let Some(r) = self.rec {
                r.record(0, m.to_cdr());
            }
        }
    }
}

impl Drop for HoldThenZero<'_> {
    fn drop(&mut self) {
        let n = self.level.len();
        self.send(self.level.clone());
        std::thread::sleep(Duration::from_millis(50));
        for _ in 0..3 {
            self.send(vec![0.0; n]);
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Play the plan on the robot and record it (see the module documentation).
pub fn run_experiment(
    session: &SessionOptions,
    opts: &ExperimentOptions,
    stop: &AtomicBool,
    mut events: impl FnMut(&ExperimentEvent),
) -> Result<ExperimentReport, RosError> {
    opts.validate()?;
    let cmd_topic = resolve_topic(&opts.namespace, &commands_topic(&opts.controller))?;
    let js_topic = resolve_topic(&opts.namespace, JOINT_STATES_TOPIC)?;
    let z = session.open_until(stop, |attempts, why| {
        events(&ExperimentEvent::WaitingForRouter {
            attempts,
            why: why.to_string(),
        })
    })?;
    let mut node = RosNode::new(z, session, &format!("experiment_{}", opts.robot))?;
    let publisher = Arc::new(node.publisher::<Float64MultiArray>(&cmd_topic)?);
    let _emergency = EmergencyZero::register(&publisher, opts.joints.len());
    let out = OutputDir::begin(&opts.out).map_err(tandem_run::RunError::from)?;
    let rec = Recording::start(
        &out.path().join(BAG_DIR),
        session.distro.name(),
        vec![
            Some(RecordTopic::of::<Float64MultiArray>(&cmd_topic)),
            Some(RecordTopic::of::<JointState>(&js_topic)),
        ],
    )?;
    let listener = {
        let rec = Arc::clone(&rec);
        JointListener::subscribe(&mut node, &js_topic, opts.joints.clone(), move |raw| {
            rec.record(1, raw)
        })?
    };
    // Wait for the first joint state and check the joints before anything is sent.
    let (idx, measurement) = listener.wait_first(opts.start_timeout, stop)?;
    events(&ExperimentEvent::Started {
        measurement,
        total: opts.plan.total(),
    });

    let cap = opts.max_command;
    let clamp = |u: Vec<f64>| -> Vec<f64> { u.into_iter().map(|v| v.clamp(-cap, cap)).collect() };
    let sent = std::sync::atomic::AtomicU64::new(0);
    let mut aborted = None;
    let start_ns;
    {
        let _guard = HoldThenZero::new(
            &publisher,
            Some(&rec),
            clamp(vec![opts.plan.excitation.level; opts.joints.len()]),
            &sent,
        );
        let period = Duration::from_secs_f64(1.0 / opts.rate);
        let start = Instant::now();
        start_ns = now_ns();
        let mut k: u64 = 0;
        loop {
            let now = Instant::now();
            let t = now.duration_since(start).as_secs_f64();
            if t >= opts.plan.total() {
                break;
            }
            if stop.load(Ordering::Relaxed) {
                aborted = Some("interrupted (Ctrl-C)".to_string());
                break;
            }
            let (age, speeds) = listener.latest(now);
            if age > opts.stale_timeout {
                aborted = Some(format!(
                    "joint_states stopped: none for {age:.3} s (limit {} s) at t = {t:.3} s",
                    opts.stale_timeout
                ));
                break;
            }
            if let Some(s) = speeds {
                if let Some((j, v)) = s
                    .iter()
                    .enumerate()
                    .find(|(_, v)| !(v.is_finite() && v.abs() <= opts.max_joint_speed))
                {
                    aborted = Some(format!(
                        "joint {} turned at {v:.3} rad/s, beyond --max-joint-speed {} rad/s, at t = {t:.3} s",
                        opts.joints[j], opts.max_joint_speed
                    ));
                    break;
                }
            }
            let m = send_command(&publisher, clamp(opts.plan.commands(t)))?;
            sent.fetch_add(1, Ordering::Relaxed);
            rec.record(0, m.to_cdr());
            k += 1;
            let next = start + period.mul_f64(k as f64);
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
        if let Some(a) = &aborted {
            events(&ExperimentEvent::Aborted(a.clone()));
        }
    }
    // Let the last joint states after the zeros arrive, then close the bag.
    std::thread::sleep(Duration::from_millis(100));
    let (bag, lost) = rec.finish()?;
    let received = listener.received();
    let record = ExperimentRecord {
        schema: tandem_json::Schema::default(),
        robot: opts.robot.clone(),
        commands_topic: cmd_topic,
        joint_states_topic: js_topic,
        joints: opts.joints.clone(),
        joint_state_index: idx,
        plan: opts.plan,
        max_command: opts.max_command,
        voltage_limit: opts.voltage_limit,
        max_joint_speed: opts.max_joint_speed,
        rate_hz: opts.rate,
        measurement,
        start_ns,
        commands_sent: sent.load(Ordering::Relaxed),
        joint_states_received: received,
        joint_states_dropped: listener.dropped(),
        recording_lost: lost,
        aborted,
    };
    let text =
        tandem_json::to_text(&record).map_err(|e| RosError::Run(tandem_run::RunError::Json(e)))?;
    let path = out.path().join(EXPERIMENT_JSON);
    std::fs::write(&path, text)
        .map_err(|e| RosError::Record(format!("cannot write {}: {e}", path.display())))?;
    let dir = out.commit().map_err(tandem_run::RunError::from)?;
    Ok(ExperimentReport {
        record,
        dir,
        bag_messages: bag.messages,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_ident::excitation::{Excitation, Waveform, Wheels};

    fn opts() -> ExperimentOptions {
        ExperimentOptions {
            robot: "r1".into(),
            namespace: "/r1".into(),
            joints: vec!["l".into(), "r".into()],
            controller: crate::ros2_control::DEFAULT_CONTROLLER.into(),
            plan: Plan {
                excitation: Excitation {
                    waveform: Waveform::Step,
                    level: 1.0,
                    amplitude: 3.0,
                    duration: 1.0,
                    settle: 0.5,
                },
                joints: 2,
                wheels: Wheels::OneAtATime,
            },
            max_command: 6.0,
            voltage_limit: 12.0,
            max_joint_speed: 20.0,
            rate: 100.0,
            start_timeout: 5.0,
            stale_timeout: STALE_TIMEOUT,
            out: "x".into(),
        }
    }

    #[test]
    fn caps_are_refused_before_anything_is_sent() {
        opts().validate().unwrap();
        let mut o = opts();
        o.max_command = 13.0;
        let e = o.validate().unwrap_err().to_string();
        assert!(
            e.contains("--max-command") && e.contains("voltage_limit"),
            "{e}"
        );
        let mut o = opts();
        o.max_command = 3.5;
        let e = o.validate().unwrap_err().to_string();
        assert!(e.contains("--amplitude") && e.contains("4 V"), "{e}");
        let mut o = opts();
        o.joints = vec!["l".into()];
        assert!(o.validate().unwrap_err().to_string().contains("--joints"));
        let mut o = opts();
        o.max_joint_speed = f64::NAN;
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--max-joint-speed"));
    }
}
