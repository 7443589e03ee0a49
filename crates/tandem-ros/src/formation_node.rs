//! The formation controller as a node: each robot's odometry in, each robot's `cmd_vel` out
//! at the scenario's control period, and the same `timeseries.csv`, `summary.json` and
//! `report.html` as `tandem simulate`, from the measured poses. Any scenario `simulate` runs
//! runs here (any number of robots, any kinds, either law, the safety filter): the node
//! feeds the measured poses to the library's [`FormationController`] and sends its
//! commands; nothing of the law or the robots' models is kept here.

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

use crate::session::{RosNode, RosPublisher, SessionOptions};
use crate::wire::cdr::CdrError;
use crate::wire::msg::{Odometry, Twist, Vector3};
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

/// Options of the formation node.
#[derive(Debug, Clone, PartialEq)]
pub struct FormationOptions {
    /// Run time \[s\] from the first fresh odometry of both robots (none: the scenario's
    /// `simulation.duration`).
    pub duration: Option<f64>,
    /// Odometry older than this \[s\] stops the fleet (zero commands) until it is fresh.
    pub odom_timeout: f64,
    /// Wait at most this long \[s\] for the first odometry of both robots.
    pub start_timeout: f64,
    /// Output directory (replaced atomically at the end).
    pub out: PathBuf,
}

/// Something the node wants its user to know (the library does not print).
#[derive(Debug, Clone, PartialEq)]
pub enum FormationEvent {
    /// Both robots' odometry arrived: the run's clock starts.
    Started,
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

/// What the live run did, beyond `summary.json` (written as `live.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveReport {
    /// Run time \[s\] from the start of the clock.
    pub run_time_s: f64,
    /// Control periods with fresh odometry (commands from the law).
    pub control_updates: usize,
    /// Control periods with stale odometry (zero commands).
    pub stale_periods: usize,
    /// Commands published to each robot.
    pub commands_published: Vec<i64>,
    /// Odometry messages received from each robot.
    pub odometry_received: Vec<u64>,
    /// Loop timing.
    pub jitter: Jitter,
    /// The run ended on a stop request (SIGINT), not at the end of its duration.
    pub interrupted: bool,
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
    odom: Option<Measured>,
    count: u64,
    bad: Option<CdrError>,
}

fn zero() -> Twist {
    Twist::default()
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
    Ok(())
}

struct Fleet {
    names: Vec<String>,
    latest: Vec<Arc<Mutex<Latest>>>,
    cmd: Vec<RosPublisher<Twist>>,
}

impl Fleet {
    fn read(&self) -> Result<Vec<(Option<Measured>, u64)>, RosError> {
        let mut out = Vec::with_capacity(self.latest.len());
        for (i, l) in self.latest.iter().enumerate() {
            let mut g = l
                .lock()
                .map_err(|_| RosError::Zenoh("poisoned lock".into()))?;
            if let Some(source) = g.bad.take() {
                return Err(RosError::Decode {
                    topic: format!("/{}/odom", self.names[i]),
                    source,
                });
            }
            out.push((g.odom, g.count));
        }
        Ok(out)
    }

    fn publish(&self, cmds: &[Twist]) -> Result<(), RosError> {
        for (p, c) in self.cmd.iter().zip(cmds) {
            p.publish(c)?;
        }
        Ok(())
    }

    fn publish_zero(&self) -> Result<(), RosError> {
        for p in &self.cmd {
            p.publish(&zero())?;
        }
        Ok(())
    }

    fn stop_all(&self) -> Result<(), RosError> {
        // Three times: a lost sample must not leave a robot moving (each robot also stops by
        // itself after its command timeout).
        for _ in 0..3 {
            self.publish_zero()?;
        }
        Ok(())
    }
}

/// A measured pose advanced to `now` along the exact arc of its measured body rates (the
/// odometry is up to one odometry period old when the law uses it).
fn predicted(m: &Measured, now: Instant) -> Pose {
    let dt = now.saturating_duration_since(m.at).as_secs_f64();
    let mut p = CachedPose::new(m.pose);
    p.advance(m.v, m.w, dt);
    p.pose
}

/// Run the formation on live robots until the duration ends or `stop` is set, then send zero
/// commands and write the outputs into `opts.out` (atomically). `events` hears about stale
/// and fresh odometry.
pub fn run_formation(
    session: &SessionOptions,
    valid: &ValidScenario,
    source: &str,
    opts: &FormationOptions,
    stop: &AtomicBool,
    mut events: impl FnMut(&FormationEvent),
) -> Result<LiveRun, RosError> {
    check_options(opts)?;
    let cfg = valid.config();
    let duration = opts.duration.unwrap_or(cfg.duration);
    let out = OutputDir::begin(&opts.out).map_err(tandem_run::RunError::from)?;
    let z = session.open()?;
    let mut node = RosNode::new(z, session, "tandem_formation")?;
    let names: Vec<String> = cfg.robots.iter().map(|r| r.name().to_string()).collect();
    let latest: Vec<Arc<Mutex<Latest>>> = names
        .iter()
        .map(|_| Arc::new(Mutex::new(Latest::default())))
        .collect();
    let mut subs = Vec::new();
    for (i, n) in names.iter().enumerate() {
        let l = Arc::clone(&latest[i]);
        subs.push(
            node.subscribe::<Odometry, _>(&format!("/{n}/odom"), move |r| {
                if let Ok(mut g) = l.lock() {
                    match r {
                        Ok(m) => {
                            let o = &m.message;
                            let p = &o.pose.pose;
                            g.odom = Some(Measured {
                                pose: Pose {
                                    x: p.position.x,
                                    y: p.position.y,
                                    phi: p.orientation.yaw(),
                                },
                                v: o.twist.twist.linear.x,
                                w: o.twist.twist.angular.z,
                                at: Instant::now(),
                            });
                            g.count += 1;
                        }
                        Err(e) => {
                            g.bad.get_or_insert(e);
                        }
                    }
                }
            })?,
        );
    }
    let fleet = Fleet {
        cmd: names
            .iter()
            .map(|n| node.publisher::<Twist>(&format!("/{n}/cmd_vel")))
            .collect::<Result<_, _>>()?,
        names,
        latest,
    };
    let period = cfg.control_period;
    let timeout = Duration::from_secs_f64(opts.odom_timeout);

    // Wait for every robot (zero commands meanwhile), bounded in time.
    let wait_start = Instant::now();
    loop {
        if stop.load(Ordering::Relaxed) {
            fleet.stop_all()?;
            return Err(RosError::Arg {
                flag: "formation",
                why: "interrupted before the robots' odometry arrived".into(),
            });
        }
        let r = fleet.read()?;
        let now = Instant::now();
        if r.iter()
            .all(|(m, _)| m.is_some_and(|m| now.duration_since(m.at) <= timeout))
        {
            break;
        }
        if now.duration_since(wait_start).as_secs_f64() > opts.start_timeout {
            fleet.stop_all()?;
            let i = r.iter().position(|(m, _)| m.is_none()).unwrap_or(0);
            return Err(RosError::NoOdometry {
                robot: fleet.names[i].clone(),
                topic: format!("/{}/odom", fleet.names[i]),
                waited: opts.start_timeout,
            });
        }
        fleet.publish_zero()?;
        std::thread::sleep(Duration::from_millis(20));
    }
    events(&FormationEvent::Started);

    let csv_path = out.path().join("timeseries.csv");
    let file = File::create(&csv_path).map_err(io("cannot write", &csv_path))?;
    let mut csv = CsvSink::new(BufWriter::with_capacity(1 << 16, file), cfg);
    let mut plot = Decimated::new(tandem_run::plot_rows(cfg.robots.len()));
    let mut live = LiveFormation::new(valid);
    let mut lateness: Vec<f64> = Vec::new();
    let mut stale = false;
    let mut stale_periods = 0usize;
    let mut n: u64 = 0;
    let mut counts = vec![0u64; fleet.names.len()];
    let (mut poses, mut twists) = (Vec::new(), Vec::new());
    let mut cmds: Vec<Twist> = Vec::new();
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
        let r = fleet.read()?;
        for (c, (_, k)) in counts.iter_mut().zip(&r) {
            *c = *k;
        }
        let old = r.iter().enumerate().find_map(|(i, (m, _))| {
            let age = m.map_or(f64::INFINITY, |m| now.duration_since(m.at).as_secs_f64());
            (age > opts.odom_timeout).then_some((i, age))
        });
        match old {
            None => {
                if stale {
                    stale = false;
                    events(&FormationEvent::Resumed { t });
                }
                poses.clear();
                twists.clear();
                for m in r.iter().filter_map(|(m, _)| m.as_ref()) {
                    poses.push(predicted(m, now));
                    twists.push((m.v, m.w));
                }
                let commands = live
                    .update(t, &poses, &twists, &mut Tee(&mut csv, &mut plot))
                    .map_err(tandem_run::RunError::from)?;
                cmds.clear();
                let finite = commands.iter().all(|c| c.v.is_finite() && c.w.is_finite());
                cmds.extend(
                    commands
                        .iter()
                        .map(|c| if finite { twist(c.v, c.w) } else { zero() }),
                );
                fleet.publish(&cmds)?;
            }
            Some((i, age)) => {
                fleet.publish_zero()?;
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
    fleet.stop_all()?;
    drop(subs);

    let report = live.report(source, run_time);
    let live_report = LiveReport {
        run_time_s: run_time,
        control_updates: live.updates(),
        stale_periods,
        commands_published: fleet.cmd.iter().map(RosPublisher::published).collect(),
        odometry_received: counts,
        jitter: Jitter::from_lateness(&mut lateness),
        interrupted,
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
    let dir = out.commit().map_err(tandem_run::RunError::from)?;
    Ok(LiveRun {
        report,
        live: live_report,
        dir,
        files,
    })
}

mod erased {
    use crate::RosError;

    /// Pretty JSON of a serialisable value.
    pub(super) trait Json {
        fn to_json(&self) -> Result<String, RosError>;
    }

    impl<T: serde::Serialize> Json for T {
        fn to_json(&self) -> Result<String, RosError> {
            serde_json::to_string_pretty(self)
                .map_err(|e| RosError::Run(tandem_run::RunError::Json(e)))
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
