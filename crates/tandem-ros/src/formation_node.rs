//! The formation law of eq. (7) as a node: each robot's odometry in, each robot's
//! `cmd_vel` out at the scenario's control period, and the same `timeseries.csv`,
//! `summary.json` and `report.html` as `tandem simulate`, from the measured poses.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use tandem_robot::cascade::{RobotSample, Sample, SampleSink, SummaryBuilder, Tee};
use tandem_robot::formation::{control_law, geometry, tracking_error};
use tandem_robot::kinematics::{CachedPose, Pose};
use tandem_robot::{CascadeConfig, FormationState};
use tandem_run::{CsvSink, Decimated, OutputDir, RunReport, PLOT_ROWS};
use tandem_scenario::ValidScenario;

use crate::session::{RosNode, RosPublisher, SessionOptions};
use crate::wire::cdr::CdrError;
use crate::wire::msg::{Odometry, Twist, Vector3};
use crate::RosError;

/// One evaluation of the law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// The controlled points `q = (x1, y1, x2, y2)` \[m\].
    pub points: [f64; 4],
    /// Desired formation at `t`.
    pub desired: FormationState,
    /// Measured formation.
    pub actual: FormationState,
    /// Tracking error `p_d − p` (bearing wrapped).
    pub error: [f64; 4],
    /// Body-rate commands `(v, ω)` of each robot \[m/s, rad/s\].
    pub commands: [(f64, f64); 2],
}

/// Eq. (7) at time `t` \[s\] for the robots' axle-midpoint poses: the points P from each
/// robot's `point_offset`, the formation and its error, `q̇_ref = J⁺(ṗ_d + K e)`, and each
/// point velocity turned into body rates by [`tandem_robot::DiffDrive::inverse`].
#[must_use]
pub fn evaluate_law(cfg: &CascadeConfig, t: f64, poses: &[Pose; 2]) -> LawOutput {
    let p1 = cfg.robots[0].drive.point_of(&poses[0]);
    let p2 = cfg.robots[1].drive.point_of(&poses[1]);
    let q = [p1.0, p1.1, p2.0, p2.1];
    let actual = geometry(&q);
    let (c, cd) = cfg.trajectory.eval(t);
    let (d, dd) = cfg.distance.eval(t);
    let (b, bd) = cfg.bearing.eval(t);
    let desired = FormationState {
        xc: c[0],
        yc: c[1],
        distance: d,
        bearing: b,
    };
    let error = tracking_error(&desired, &actual);
    let qd = control_law(&q, &error, &[cd[0], cd[1], dd, bd], &cfg.gains);
    let commands = [
        cfg.robots[0].drive.inverse(poses[0].phi, qd[0], qd[1]),
        cfg.robots[1].drive.inverse(poses[1].phi, qd[2], qd[3]),
    ];
    LawOutput {
        points: q,
        desired,
        actual,
        error,
        commands,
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
    names: [String; 2],
    latest: [Arc<Mutex<Latest>>; 2],
    cmd: [RosPublisher<Twist>; 2],
}

impl Fleet {
    fn read(&self) -> Result<[(Option<Measured>, u64); 2], RosError> {
        let mut out = [(None, 0); 2];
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
            out[i] = (g.odom, g.count);
        }
        Ok(out)
    }

    fn publish(&self, cmds: [Twist; 2]) -> Result<(), RosError> {
        for (p, c) in self.cmd.iter().zip(cmds) {
            p.publish(&c)?;
        }
        Ok(())
    }

    fn stop_all(&self) -> Result<(), RosError> {
        // Three times: a lost sample must not leave a robot moving (each robot also stops by
        // itself after its command timeout).
        for _ in 0..3 {
            self.publish([zero(), zero()])?;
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

fn sample(
    cfg: &CascadeConfig,
    t: f64,
    out: &LawOutput,
    poses: &[Pose; 2],
    meas: &[Measured; 2],
) -> Sample {
    let robot = |i: usize| {
        let d = &cfg.robots[i].drive;
        let (v, w) = out.commands[i];
        let (wr_ref, wl_ref) = d.wheel_speeds(v, w);
        let (wr, wl) = d.wheel_speeds(meas[i].v, meas[i].w);
        RobotSample {
            x: out.points[2 * i],
            y: out.points[2 * i + 1],
            phi: poses[i].phi,
            v: meas[i].v,
            w: meas[i].w,
            wr_ref,
            wl_ref,
            wr,
            wl,
            ur: 0.0,
            ul: 0.0,
            saturated: false,
        }
    };
    Sample {
        t,
        actual: out.actual,
        desired: out.desired,
        error: out.error,
        robots: [robot(0), robot(1)],
    }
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
    let cfg = valid.config().ok_or(RosError::NotAPair)?;
    let duration = opts.duration.unwrap_or(cfg.duration);
    let out = OutputDir::begin(&opts.out).map_err(tandem_run::RunError::from)?;
    let z = session.open()?;
    let mut node = RosNode::new(z, session, "tandem_formation")?;
    let names = [cfg.robots[0].name.clone(), cfg.robots[1].name.clone()];
    let latest = [
        Arc::new(Mutex::new(Latest::default())),
        Arc::new(Mutex::new(Latest::default())),
    ];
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
        cmd: [
            node.publisher::<Twist>(&format!("/{}/cmd_vel", names[0]))?,
            node.publisher::<Twist>(&format!("/{}/cmd_vel", names[1]))?,
        ],
        names,
        latest,
    };
    let period = cfg.control_period;
    let per_sample = ((cfg.sample_period / period).round() as usize).max(1);
    let timeout = Duration::from_secs_f64(opts.odom_timeout);

    // Wait for both robots (zero commands meanwhile), bounded in time.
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
            let i = usize::from(r[0].0.is_some());
            return Err(RosError::NoOdometry {
                robot: fleet.names[i].clone(),
                topic: format!("/{}/odom", fleet.names[i]),
                waited: opts.start_timeout,
            });
        }
        fleet.publish([zero(), zero()])?;
        std::thread::sleep(Duration::from_millis(20));
    }
    events(&FormationEvent::Started);

    let csv_path = out.path().join("timeseries.csv");
    let file = File::create(&csv_path).map_err(io("cannot write", &csv_path))?;
    let mut csv = CsvSink::new(BufWriter::with_capacity(1 << 16, file));
    let mut plot = Decimated::new(PLOT_ROWS);
    let mut summary = SummaryBuilder::new();
    let mut lateness: Vec<f64> = Vec::new();
    let mut stale = false;
    let mut stale_periods = 0usize;
    let mut rows = 0usize;
    let mut n: u64 = 0;
    let mut counts = [0u64; 2];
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
        counts = [r[0].1, r[1].1];
        let mut old = None;
        for (i, (m, _)) in r.iter().enumerate() {
            let age = m.map_or(f64::INFINITY, |m| now.duration_since(m.at).as_secs_f64());
            if age > opts.odom_timeout && old.is_none() {
                old = Some((i, age));
            }
        }
        match (old, r[0].0, r[1].0) {
            (None, Some(m1), Some(m2)) => {
                if stale {
                    stale = false;
                    events(&FormationEvent::Resumed { t });
                }
                let meas = [m1, m2];
                let poses = [predicted(&m1, now), predicted(&m2, now)];
                let law = evaluate_law(cfg, t, &poses);
                let finite = law
                    .commands
                    .iter()
                    .all(|(v, w)| v.is_finite() && w.is_finite());
                let cmds = if finite {
                    [
                        twist(law.commands[0].0, law.commands[0].1),
                        twist(law.commands[1].0, law.commands[1].1),
                    ]
                } else {
                    [zero(), zero()]
                };
                fleet.publish(cmds)?;
                let (bx, by) = (poses[0].x - poses[1].x, poses[0].y - poses[1].y);
                summary.control_update(
                    t,
                    t >= cfg.settling_time,
                    &law.error,
                    (bx * bx + by * by).sqrt(),
                    law.actual.distance,
                    false,
                    false,
                );
                if (summary.updates() - 1).is_multiple_of(per_sample) {
                    let s = sample(cfg, t, &law, &poses, &meas);
                    if s.is_finite() {
                        Tee(&mut csv, &mut plot)
                            .record(&s)
                            .map_err(tandem_run::RunError::from)?;
                        rows += 1;
                    }
                }
            }
            _ => {
                fleet.publish([zero(), zero()])?;
                stale_periods += 1;
                if !stale {
                    stale = true;
                    let (i, age) = old.unwrap_or((0, f64::INFINITY));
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

    let mut run_cfg = cfg.clone();
    run_cfg.duration = run_time;
    let s = summary.finish(&run_cfg, summary.updates());
    let report = RunReport {
        summary: s,
        scenario: source.to_string(),
        inner_loop: cfg.inner_loop,
        duration_s: run_time,
        step_s: cfg.step,
        control_period_s: period,
        sample_period_s: period * per_sample as f64,
        rows,
        formation_gains: cfg.gains.diagonal(),
        robots: fleet.names.to_vec(),
        wheel_designs: valid.designs().to_vec(),
        compute_time_s: run_time,
        sink_time_s: 0.0,
    };
    let live = LiveReport {
        run_time_s: run_time,
        control_updates: summary.updates(),
        stale_periods,
        commands_published: fleet.cmd.iter().map(RosPublisher::published).collect(),
        odometry_received: counts.to_vec(),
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
    write("live.json", &json(&live)?)?;
    files.push("live.json".into());
    let samples = plot.into_samples();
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
        live,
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
    use tandem_robot::cascade::Sample;
    use tandem_robot::InnerLoop;
    use tandem_scenario::Scenario;

    fn scenario(overrides: &[&str]) -> ValidScenario {
        let o: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
        Scenario::parse_with_overrides(tandem_scenario::DEFAULT_TOML, &o)
            .unwrap()
            .validate()
            .unwrap()
    }

    /// The law closed around kinematic robots (body rates = commands, exact arcs) must
    /// reproduce `tandem_robot::simulate` with the ideal inner loop, which computes the same
    /// law through its own code path (the cascade's references and wheel map).
    #[test]
    fn law_on_kinematic_robots_reproduces_the_ideal_cascade() {
        let valid = scenario(&[
            "simulation.duration=5",
            "simulation.inner_loop=\"ideal\"",
            "output.sample_period=0.001",
            "evaluation.settling_time=1",
        ]);
        let cfg = valid.config().unwrap();
        assert_eq!(cfg.inner_loop, InnerLoop::Ideal);
        let mut rows: Vec<Sample> = Vec::new();
        let sim = tandem_robot::simulate(valid.cascade().unwrap(), &mut rows, |_| {}).unwrap();
        let mut poses = [0, 1].map(|i| {
            let r = &cfg.robots[i];
            CachedPose::new(r.drive.pose_from_point(r.point[0], r.point[1], r.heading))
        });
        let mut builder = SummaryBuilder::new();
        let mut worst: f64 = 0.0;
        for (n, row) in rows.iter().enumerate() {
            let t = n as f64 * cfg.step;
            let law = evaluate_law(cfg, t, &[poses[0].pose, poses[1].pose]);
            for i in 0..2 {
                worst = worst
                    .max((law.points[2 * i] - row.robots[i].x).abs())
                    .max((law.points[2 * i + 1] - row.robots[i].y).abs());
            }
            // The simulator evaluates its statistics at every control instant, the last
            // one included, and advances the robots after every one but the last.
            let (bx, by) = (
                poses[0].pose.x - poses[1].pose.x,
                poses[0].pose.y - poses[1].pose.y,
            );
            builder.control_update(
                t,
                t >= cfg.settling_time,
                &law.error,
                (bx * bx + by * by).sqrt(),
                law.actual.distance,
                false,
                false,
            );
            if n + 1 < rows.len() {
                for (p, (v, w)) in poses.iter_mut().zip(law.commands) {
                    p.advance(v, w, cfg.step);
                }
            }
        }
        assert!(worst < 1e-9, "points differ by {worst} m");
        // The summary assembled from outside matches the simulator's own statistics.
        let live = builder.finish(cfg, sim.steps);
        let pairs = [
            (live.errors.xc.rms, sim.errors.xc.rms),
            (live.errors.distance.max_abs, sim.errors.distance.max_abs),
            (
                live.errors.bearing.max_abs_after_settling,
                sim.errors.bearing.max_abs_after_settling,
            ),
            (live.min_distance_m, sim.min_distance_m),
        ];
        for (a, b) in pairs {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-3), "{a} vs {b}");
        }
        assert_eq!(live.verdict, sim.verdict);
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
