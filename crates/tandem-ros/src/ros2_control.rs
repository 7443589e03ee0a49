//! The `sim-robot --ros2-control` mode: a robot's wheels as ros2_control exposes them on a
//! real robot whose motors are driven open loop, for identification experiments.
//!
//! * Commands: `std_msgs/msg/Float64MultiArray` on
//!   `/NAME/forward_command_controller/commands` ([`COMMANDS_TOPIC`] in the robot's
//!   namespace), one motor voltage \[V\] per wheel joint in joint order (the order of
//!   `forward_command_controller`'s `joints` parameter). A command of the wrong length, with a
//!   non-finite element, or that does not decode is dropped and counted; a finite element
//!   beyond the voltage limit is clamped to it (and counted). No command for `cmd_timeout`
//!   → 0 V (a stand-in for a hardware watchdog).
//! * Measurements: `sensor_msgs/msg/JointState` on `/NAME/joint_states`
//!   ([`JOINT_STATES_TOPIC`]) at `joint_states_rate`: each joint's position \[rad\] and
//!   velocity \[rad/s\]. With `encoder_cpr` the position is quantised to `2π / cpr` rad and
//!   the velocity is the finite difference of quantised positions over the publishing
//!   period (as a hardware interface that counts encoder ticks reports it); with
//!   `velocity_noise` white Gaussian noise of that standard deviation \[rad/s\] (seeded) is
//!   added to the reported velocity; with `positions_only` the velocity array is empty.
//! * The plant: each wheel's simulated FOPDT of the scenario (`actual`, eq. (2) of the
//!   paper, `G(s) = k e^{−hs} / (T s + 1)`, voltage → wheel speed) stepped exactly in its
//!   delay by [`tandem_plant::sim::DelayedFopdt`] at the scenario's integration step, the
//!   position the trapezoidal integral of the speed. The scenario's PIs do not run: the
//!   loop is open, as a forward command controller leaves it.
//!
//! Only differential robots have this mode (two driven wheel joints, left then right, as
//! `diff_drive_controller` names them).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime};

use tandem_plant::noise::SplitMix64;
use tandem_plant::sim::DelayedFopdt;
use tandem_plant::Fopdt;
use tandem_robot::kinds::RobotSetup;

use crate::robot_node::{stamp_of, StepClock};
use crate::session::{RosNode, SessionOptions, TopicHealth};
use crate::wire::msg::{Float64MultiArray, Header, JointState};
use crate::wire::rmw::resolve_topic;
use crate::RosError;

/// The command topic of the default controller, relative to the robot's namespace.
pub const COMMANDS_TOPIC: &str = "forward_command_controller/commands";
/// The controller whose `commands` topic takes the wheel voltages, by default (ros2_control's
/// `forward_command_controller` loaded under its own name).
pub const DEFAULT_CONTROLLER: &str = "forward_command_controller";

/// The command topic of `controller`, relative to the robot's namespace
/// (`<controller>/commands`, as ros2_controllers' forward command controllers name it).
#[must_use]
pub fn commands_topic(controller: &str) -> String {
    format!("{controller}/commands")
}
/// The joint-state topic, relative to the robot's namespace.
pub const JOINT_STATES_TOPIC: &str = "joint_states";

/// The default joint names of robot `name`: `NAME_left_wheel_joint`, `NAME_right_wheel_joint`.
#[must_use]
pub fn default_joint_names(name: &str) -> Vec<String> {
    vec![
        format!("{name}_left_wheel_joint"),
        format!("{name}_right_wheel_joint"),
    ]
}

/// The simulated wheels of one robot (see the module documentation), stepped by the caller.
#[derive(Debug, Clone)]
pub struct WheelRig {
    plants: Vec<DelayedFopdt>,
    true_plants: Vec<Fopdt>,
    voltage_limit: f64,
    step: f64,
    u: Vec<f64>,
    speed: Vec<f64>,
    position: Vec<f64>,
}

/// What a [`WheelRig`] reports: one entry per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelReading {
    /// Positions \[rad\].
    pub position: Vec<f64>,
    /// Velocities \[rad/s\].
    pub velocity: Vec<f64>,
}

/// How the published joint states are measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Standard deviation of white noise on each velocity \[rad/s\], >= 0.
    pub velocity_noise: f64,
    /// Encoder counts per wheel revolution (none: exact positions).
    pub encoder_cpr: Option<u32>,
    /// Publish positions only, `velocity` empty (a hardware interface with position state
    /// interfaces only): readers must difference the positions.
    pub positions_only: bool,
    /// Seed of the noise.
    pub seed: u64,
}

impl WheelRig {
    /// The wheels of a differential robot, at rest, stepped every `step` \[s\] (> 0).
    /// Steered robots are refused (see the module documentation).
    pub fn new(setup: &RobotSetup, step: f64) -> Result<Self, RosError> {
        let RobotSetup::Differential(d) = setup else {
            return Err(RosError::Arg {
                flag: "--ros2-control",
                why: format!(
                    "robot {} is {}: accepted only differential robots (two wheel joints)",
                    setup.name(),
                    setup.kind().name()
                ),
            });
        };
        let true_plants = vec![d.left.actual, d.right.actual];
        let plants = true_plants
            .iter()
            .map(|p| DelayedFopdt::new(p, step, 0.0, 0.0))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| RosError::Model(e.to_string()))?;
        Ok(Self {
            plants,
            true_plants,
            voltage_limit: d.voltage_limit,
            step,
            u: vec![0.0; 2],
            speed: vec![0.0; 2],
            position: vec![0.0; 2],
        })
    }

    /// How many joints.
    #[must_use]
    pub fn joints(&self) -> usize {
        self.plants.len()
    }

    /// The plants simulated, in joint order (the truth an identification is checked against).
    #[must_use]
    pub fn true_plants(&self) -> &[Fopdt] {
        &self.true_plants
    }

    /// The voltage limit \[V\].
    #[must_use]
    pub fn voltage_limit(&self) -> f64 {
        self.voltage_limit
    }

    /// The integration step \[s\].
    #[must_use]
    pub fn step_size(&self) -> f64 {
        self.step
    }

    /// Hold voltages `u` \[V\] (one per joint) from now on, each clamped to ± the voltage
    /// limit; `true` if any was clamped. The caller checks the length and finiteness.
    pub fn command(&mut self, u: &[f64]) -> bool {
        let lim = self.voltage_limit;
        let mut clamped = false;
        for (slot, v) in self.u.iter_mut().zip(u) {
            let c = v.clamp(-lim, lim);
            clamped |= c != *v;
            *slot = c;
        }
        clamped
    }

    /// The voltages held \[V\].
    #[must_use]
    pub fn held(&self) -> &[f64] {
        &self.u
    }

    /// Advance one integration step.
    pub fn step(&mut self) {
        for j in 0..self.plants.len() {
            let y0 = self.speed[j];
            let y1 = self.plants[j].step(self.u[j]);
            self.position[j] += 0.5 * self.step * (y0 + y1);
            self.speed[j] = y1;
        }
    }

    /// The true positions \[rad\] and speeds \[rad/s\].
    #[must_use]
    pub fn truth(&self) -> WheelReading {
        WheelReading {
            position: self.position.clone(),
            velocity: self.speed.clone(),
        }
    }
}

/// Turns the true wheel state into what a hardware interface reports ([`Measurement`]).
#[derive(Debug, Clone)]
pub struct Sensor {
    m: Measurement,
    rng: SplitMix64,
    last: Option<(Vec<f64>, f64)>,
}

impl Sensor {
    /// A sensor measuring as `m` says.
    #[must_use]
    pub fn new(m: Measurement) -> Self {
        Self {
            m,
            rng: SplitMix64::new(m.seed),
            last: None,
        }
    }

    /// The reading of `truth` at time `t` \[s\].
    pub fn read(&mut self, truth: &WheelReading, t: f64) -> WheelReading {
        let (position, mut velocity) = match self.m.encoder_cpr {
            Some(cpr) => {
                let res = std::f64::consts::TAU / f64::from(cpr.max(1));
                let q: Vec<f64> = truth
                    .position
                    .iter()
                    .map(|p| (p / res).round() * res)
                    .collect();
                let v = match &self.last {
                    Some((prev, t0)) if t > *t0 => q
                        .iter()
                        .zip(prev)
                        .map(|(a, b)| (a - b) / (t - t0))
                        .collect(),
                    _ => vec![0.0; q.len()],
                };
                self.last = Some((q.clone(), t));
                (q, v)
            }
            None => (truth.position.clone(), truth.velocity.clone()),
        };
        if self.m.velocity_noise > 0.0 {
            for v in &mut velocity {
                *v += self.m.velocity_noise * self.rng.normal();
            }
        }
        if self.m.positions_only {
            velocity.clear();
        }
        WheelReading { position, velocity }
    }
}

/// Options of the `--ros2-control` mode of `sim-robot`.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2ControlOptions {
    /// Joint-state rate \[Hz\], in (0, 1000].
    pub joint_states_rate: f64,
    /// Zero voltage when no command came for this long \[s\], in (0, 3600].
    pub cmd_timeout: f64,
    /// Stop after this long \[s\] (none: until `stop`).
    pub duration: Option<f64>,
    /// Joint names in command order (two).
    pub joints: Vec<String>,
    /// How the joint states are measured.
    pub measurement: Measurement,
    /// The forward command controller's name: commands on `NS/<controller>/commands`.
    pub controller: String,
}

impl Ros2ControlOptions {
    /// Check the ranges (naming the command-line flags).
    pub fn validate(&self) -> Result<(), RosError> {
        let r = self.joint_states_rate;
        if !(r.is_finite() && r > 0.0 && r <= 1000.0) {
            return Err(RosError::Arg {
                flag: "--joint-states-rate",
                why: format!("{r}: accepted (0, 1000] Hz"),
            });
        }
        let c = self.cmd_timeout;
        if !(c.is_finite() && c > 0.0 && c <= 3600.0) {
            return Err(RosError::Arg {
                flag: "--cmd-timeout",
                why: format!("{c}: accepted (0, 3600] s"),
            });
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0 && d <= 1e7) {
                return Err(RosError::Arg {
                    flag: "--duration",
                    why: format!("{d}: accepted a finite time in (0, 1e7] s"),
                });
            }
        }
        let n = self.measurement.velocity_noise;
        if !(n.is_finite() && (0.0..=100.0).contains(&n)) {
            return Err(RosError::Arg {
                flag: "--velocity-noise",
                why: format!("{n}: accepted [0, 100] rad/s"),
            });
        }
        if let Some(cpr) = self.measurement.encoder_cpr {
            if !(4..=1 << 24).contains(&cpr) {
                return Err(RosError::Arg {
                    flag: "--encoder-cpr",
                    why: format!("{cpr}: accepted 4 to 16777216 counts per revolution"),
                });
            }
        }
        let distinct = self
            .joints
            .iter()
            .collect::<std::collections::BTreeSet<_>>();
        if self.joints.len() != 2
            || distinct.len() != 2
            || self
                .joints
                .iter()
                .any(|j| j.trim().is_empty() || j.len() > 256)
        {
            return Err(RosError::Arg {
                flag: "--joints",
                why: format!(
                    "'{}': accepted two distinct, non-empty joint names LEFT,RIGHT",
                    self.joints.join(",")
                ),
            });
        }
        Ok(())
    }
}

/// What a `--ros2-control` run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2ControlReport {
    /// Commands accepted.
    pub commands: u64,
    /// Commands dropped (did not decode, wrong length, not finite).
    pub dropped: u64,
    /// Accepted commands with an element clamped to the voltage limit.
    pub clamped: u64,
    /// Joint-state messages published.
    pub joint_states: i64,
    /// Integration steps that ran late by more than one step.
    pub late_steps: u64,
    /// The wheel speeds at the end \[rad/s\].
    pub final_speeds: Vec<f64>,
}

/// What the node wants its user to know: the events of the odometry `sim-robot`.
pub use crate::robot_node::RobotEvent as Ros2ControlEvent;

#[derive(Default)]
struct Inbox {
    last: Option<(Vec<f64>, Instant)>,
    seq: u64,
}

/// Run the wheels in real time in the namespace `namespace` until `stop` is set or the
/// duration ends; no received message ends the run.
pub fn run_ros2_control_robot(
    session: &SessionOptions,
    name: &str,
    namespace: &str,
    mut rig: WheelRig,
    opts: &Ros2ControlOptions,
    stop: &AtomicBool,
    mut events: impl FnMut(&Ros2ControlEvent),
) -> Result<Ros2ControlReport, RosError> {
    opts.validate()?;
    let z = session.open_until(stop, |attempts, why| {
        events(&Ros2ControlEvent::WaitingForRouter {
            attempts,
            why: why.to_string(),
        })
    })?;
    let mut node = RosNode::new(z, session, &format!("sim_{name}"))?;
    let cmd_topic = resolve_topic(namespace, &commands_topic(&opts.controller))?;
    let js_topic = resolve_topic(namespace, JOINT_STATES_TOPIC)?;
    let js = node.publisher::<JointState>(&js_topic)?;
    let inbox = Arc::new(Mutex::new(Inbox::default()));
    let health = TopicHealth::new(&cmd_topic);
    let n = rig.joints();
    let sub = {
        let inbox = Arc::clone(&inbox);
        node.subscribe_checked::<Float64MultiArray, _>(&cmd_topic, Arc::clone(&health), move |m| {
            let d = m.message.data;
            if d.len() != n {
                return Err(format!(
                    "{} elements: accepted one voltage per joint ({n})",
                    d.len()
                ));
            }
            let mut b = inbox.lock().unwrap_or_else(PoisonError::into_inner);
            b.last = Some((d, Instant::now()));
            b.seq += 1;
            Ok(())
        })?
    };
    events(&Ros2ControlEvent::Interface {
        publishes: vec![js.key().to_string()],
        subscribes: vec![sub.key().to_string()],
    });

    let step = rig.step_size();
    let mut sensor = Sensor::new(opts.measurement);
    let start = Instant::now();
    let start_wall = SystemTime::now();
    let per_msg = ((1.0 / (opts.joint_states_rate * step)).round() as u64).max(1);
    let timeout = Duration::from_secs_f64(opts.cmd_timeout);
    let end = opts.duration.map(|d| start + Duration::from_secs_f64(d));
    let frame = format!("{name}/base_link");
    let mut publish = |rig: &WheelRig, k: u64| -> Result<(), RosError> {
        let t = k as f64 * step;
        let r = sensor.read(&rig.truth(), t);
        js.publish(&JointState {
            header: Header {
                stamp: stamp_of(start_wall + Duration::from_secs_f64(t)),
                frame_id: frame.clone(),
            },
            name: opts.joints.clone(),
            position: r.position,
            velocity: r.velocity,
            effort: Vec::new(),
        })
    };
    let mut clock = StepClock::new(start, step);
    let (mut seen, mut clamped) = (0u64, 0u64);
    let zero = vec![0.0; n];
    publish(&rig, 0)?;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if end.is_some_and(|e| now >= e) {
            break;
        }
        if let Some(w) = health.warning(now) {
            events(&Ros2ControlEvent::Dropped(w));
        }
        {
            let b = inbox.lock().unwrap_or_else(PoisonError::into_inner);
            match &b.last {
                Some((u, at)) if now.duration_since(*at) <= timeout => {
                    if rig.command(u) && b.seq != seen {
                        clamped += 1;
                    }
                }
                _ => {
                    rig.command(&zero);
                }
            }
            seen = b.seq;
        }
        while let Some(k) = clock.next_due(now) {
            rig.step();
            if k.is_multiple_of(per_msg) {
                publish(&rig, k)?;
            }
        }
        clock.sleep_to_next();
    }
    if let Some(w) = health.warning(Instant::now() + Duration::from_secs(2)) {
        events(&Ros2ControlEvent::Dropped(w));
    }
    Ok(Ros2ControlReport {
        commands: health.accepted(),
        dropped: health.dropped(),
        clamped,
        joint_states: js.published(),
        late_steps: clock.late_steps(),
        final_speeds: rig.truth().velocity,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_scenario::Scenario;

    fn rig() -> WheelRig {
        let v = Scenario::builtin().unwrap().validate().unwrap();
        let cfg = v.config();
        let setup = cfg.robots.iter().find(|r| r.name() == "r1").unwrap();
        WheelRig::new(setup, cfg.step).unwrap()
    }

    #[test]
    fn open_loop_step_follows_the_fopdt_closed_form() {
        // The closed form k u (1 − e^{−(t−h)/T}) of each wheel (Fopdt::open_loop_step), not
        // the delay-line recursion that steps the rig.
        let mut r = rig();
        let u = [3.0, -2.0];
        assert!(!r.command(&u));
        let dt = r.step_size();
        let plants = r.true_plants().to_vec();
        let mut pos = [0.0f64; 2];
        for k in 1..=600 {
            r.step();
            let t = k as f64 * dt;
            let s = r.truth();
            for j in 0..2 {
                let want = u[j] * plants[j].open_loop_step(t);
                assert!((s.velocity[j] - want).abs() < 1e-9, "j {j} t {t}");
            }
            pos = [s.position[0], s.position[1]];
        }
        // Position: the integral of the step response, k u (t − h − T (1 − e^{−(t−h)/T})).
        let t = 600.0 * dt;
        for j in 0..2 {
            let p = plants[j];
            let x = t - p.h();
            let want = u[j] * p.k() * (x - p.t() * (1.0 - (-x / p.t()).exp()));
            assert!((pos[j] - want).abs() < 2e-4, "j {j}: {} vs {want}", pos[j]);
        }
    }

    #[test]
    fn commands_are_clamped_to_the_voltage_limit() {
        let mut r = rig();
        assert_eq!(r.voltage_limit(), 12.0);
        assert!(r.command(&[20.0, -1.0]));
        assert_eq!(r.held(), &[12.0, -1.0]);
        assert!(r.command(&[-13.0, 0.0]));
        assert_eq!(r.held(), &[-12.0, 0.0]);
    }

    #[test]
    fn steered_robots_are_refused() {
        let text = include_str!("../../../scenarios/mixed3.toml");
        let v = Scenario::parse(text).unwrap().validate().unwrap();
        let cfg = v.config();
        let car = cfg.robots.iter().find(|r| r.name() == "car").unwrap();
        let e = WheelRig::new(car, cfg.step).unwrap_err().to_string();
        assert!(
            e.contains("--ros2-control") && e.contains("differential"),
            "{e}"
        );
    }

    #[test]
    fn encoder_quantises_positions_and_differences_them() {
        let cpr = 1024;
        let res = std::f64::consts::TAU / f64::from(cpr);
        let mut s = Sensor::new(Measurement {
            velocity_noise: 0.0,
            encoder_cpr: Some(cpr),
            positions_only: false,
            seed: 1,
        });
        let truth = |p: f64| WheelReading {
            position: vec![p, -p],
            velocity: vec![0.0, 0.0],
        };
        let a = s.read(&truth(0.3 * res), 0.0);
        assert_eq!(a.position, vec![0.0, 0.0]);
        let b = s.read(&truth(10.6 * res), 0.01);
        assert!((b.position[0] - 11.0 * res).abs() < 1e-15);
        assert!((b.position[1] + 11.0 * res).abs() < 1e-15);
        assert!((b.velocity[0] - 11.0 * res / 0.01).abs() < 1e-9);
    }

    #[test]
    fn velocity_noise_has_the_asked_spread_and_is_seeded() {
        let m = Measurement {
            velocity_noise: 0.5,
            encoder_cpr: None,
            positions_only: false,
            seed: 7,
        };
        let truth = WheelReading {
            position: vec![0.0],
            velocity: vec![2.0],
        };
        let draw = |m: Measurement| {
            let mut s = Sensor::new(m);
            (0..20_000)
                .map(|i| s.read(&truth, i as f64))
                .map(|r| r.velocity[0])
                .collect::<Vec<_>>()
        };
        let v = draw(m);
        assert_eq!(v, draw(m));
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        // Standard errors: 0.5/√n ≈ 0.0035 on the mean, ≈ 0.0025 on the sd; 5 of them.
        assert!((mean - 2.0).abs() < 0.018, "{mean}");
        assert!((sd - 0.5).abs() < 0.013, "{sd}");
    }

    #[test]
    fn options_are_checked_naming_the_flag() {
        let ok = Ros2ControlOptions {
            joint_states_rate: 100.0,
            cmd_timeout: 0.5,
            duration: None,
            joints: default_joint_names("r1"),
            measurement: Measurement {
                velocity_noise: 0.0,
                encoder_cpr: None,
                positions_only: false,
                seed: 1,
            },
            controller: DEFAULT_CONTROLLER.into(),
        };
        ok.validate().unwrap();
        let mut o = ok.clone();
        o.joint_states_rate = 0.0;
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--joint-states-rate"));
        let mut o = ok.clone();
        o.measurement.velocity_noise = -1.0;
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--velocity-noise"));
        let mut o = ok.clone();
        o.measurement.encoder_cpr = Some(1);
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("--encoder-cpr"));
        let mut o = ok;
        o.joints = vec!["a".into(), "a".into()];
        assert!(o.validate().unwrap_err().to_string().contains("--joints"));
    }
}
