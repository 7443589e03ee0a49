//! `tandem-ros autotune`: experiment → identification → design → export → verification on
//! the robot, in one run, into one output directory.
//!
//! 1. The identification experiment ([`crate::experiment`]) into `OUT/experiment/`.
//! 2. Every wheel identified from its window of the bag
//!    ([`tandem_ident::experiment::identify_experiment`]), as `tandem identify DIR
//!    --experiment` does: `OUT/identification.json`.
//! 3. Each wheel's PI designed by the robust `fastest` method over its own identified 95 %
//!    box (`--uncertainty from-ident`) for a PI sampled at the command period, as `tandem
//!    tune --from identification.json --method fastest --uncertainty from-ident
//!    --control-period TS` does: designed with the zero-order hold's delay added to `h`,
//!    then analysed as a digital PI on the identified plant ([`design_wheel`]).
//! 4. The designs exported: `OUT/pid_controller.yaml` (ros2_controllers `pid_controller`)
//!    and `OUT/tandem_pi.h` (C header; symbols suffixed `_<JOINT>`).
//! 5. Verification: a wheel-speed reference step closed through tandem's own
//!    [`tandem_pi::DigitalPi`] (the exported gains, period and clamps) running **in this
//!    node**: joint-state speeds in, voltage commands out on the forward command controller.
//!    This is the route that works with any robot exposing the ros2_control interfaces of
//!    the experiment, the sim-robot included, without loading a controller on it; a robot's
//!    own `pid_controller` with the exported YAML runs the same law. When the joint states
//!    come at the command rate the loop updates once per joint state, as a ros2_control
//!    controller updates once per hardware read ([`LoopClock::JointStates`]); otherwise a
//!    timer at the command period reads the latest. The measured overshoot and settling
//!    time are set beside two predictions: the design's (the digital loop on the identified
//!    plant, whose `h` already holds the transport both ways because the bag's times are
//!    arrival times) and the loop as it ran (the same with the measured mean age of the
//!    joint state each update used added to `h`, [`predict_loop`]).
//! 6. `OUT/autotune.json` ([`AutotuneReport`]) and `OUT/report.html`.
//!
//! The same safety holds in the verification as in the experiment: commands clamped to
//! `max_command`, the joint-speed abort, the joint-state timeout and Ctrl-C, and every way
//! out sends zero.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tandem_ident::experiment::{identify_experiment, ExperimentIdentification};
use tandem_ident::{IdentError, IdentOptions};
use tandem_pi::{DigitalPi, PiConfig, PiGains};
use tandem_plant::metrics::StepMetrics;
use tandem_plant::Fopdt;
use tandem_run::OutputDir;

use crate::experiment::{
    run_experiment, send_command, EmergencyZero, ExperimentEvent, ExperimentOptions, HoldThenZero,
    BAG_DIR,
};
use crate::joint_states::JointListener;
use crate::ros2_control::{commands_topic, JOINT_STATES_TOPIC};
use crate::session::{RosNode, SessionOptions};
use crate::wire::msg::Float64MultiArray;
use crate::wire::rmw::resolve_topic;
use crate::RosError;

tandem_json::schema!(
    /// The schema tag of an [`AutotuneReport`], `tandem.autotune/1`.
    pub AutotuneSchema = "tandem.autotune/1"
);

/// Options of an autotune run.
#[derive(Debug, Clone, PartialEq)]
pub struct AutotuneOptions {
    /// The experiment (its `out` is replaced by `OUT/experiment`).
    pub experiment: ExperimentOptions,
    /// Output directory.
    pub out: PathBuf,
    /// Identification options.
    pub ident: IdentOptions,
    /// Largest overshoot the `fastest` design allows \[%\].
    pub max_overshoot: f64,
    /// Verification: the wheel-speed reference step \[rad/s\] (0: no verification).
    pub verify_step: f64,
    /// Verification: time at the step \[s\], > 0.
    pub verify_duration: f64,
}

/// One wheel's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WheelTuning {
    /// The joint.
    pub joint: String,
    /// The identified plant.
    pub plant: Fopdt,
    /// Its 95 % intervals of `k`, `h`, `T` (when the identification gave them).
    pub ci95: Option<[[f64; 2]; 3]>,
    /// Proportional gain \[V/(rad/s)\].
    pub kp: f64,
    /// Integral gain \[V/rad\].
    pub ki: f64,
    /// The PI's period \[s\] (the command period).
    pub period: f64,
    /// What the design predicted for a reference step (digital loop at `period`).
    pub predicted: Option<StepComparison>,
    /// What it predicts for the verification loop as it ran: the same digital loop with the
    /// measured joint-state age ([`LoopTiming::measurement_age_s`]) added to `h`. The
    /// measured figures are to be read against these.
    pub predicted_loop: Option<StepComparison>,
    /// What the verification measured.
    pub measured: Option<StepComparison>,
    /// Spread of the measured speed over the verification's last quarter, when the step
    /// settled (none otherwise):
    /// the standard deviation about its mean \[rad/s\]. Measurement noise of this size
    /// raises the measured overshoot by about its largest excursion, 3 to 4 of these over a
    /// few hundred samples.
    pub measured_noise_rad_s: Option<f64>,
}

/// The two step-response figures compared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepComparison {
    /// Overshoot \[%\].
    pub overshoot_pct: f64,
    /// Settling time into the band \[s\] (none: not settled).
    pub settling_time_s: Option<f64>,
}

impl From<&StepMetrics> for StepComparison {
    fn from(m: &StepMetrics) -> Self {
        Self {
            overshoot_pct: m.overshoot_pct,
            settling_time_s: m.settling_time_s,
        }
    }
}

/// `autotune.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AutotuneReport {
    /// `tandem.autotune/1`.
    pub schema: tandem_json::Schema<AutotuneSchema>,
    /// The robot.
    pub robot: String,
    /// Each wheel.
    pub wheels: Vec<WheelTuning>,
    /// The verification's reference step \[rad/s\] (0: none ran).
    pub verify_step: f64,
    /// The settling band (fraction of the step).
    pub settling_band: f64,
    /// Why the verification stopped early, if it did.
    pub verification_aborted: Option<String>,
    /// How the verification loop ran (none: no verification).
    pub verification_loop: Option<LoopTiming>,
    /// Files written in the output directory.
    pub files: Vec<String>,
}

/// What an autotune run wants its user to know.
#[derive(Debug, Clone, PartialEq)]
pub enum AutotuneEvent {
    /// From the experiment.
    Experiment(ExperimentEvent),
    /// A stage began (`identifying`, `designing`, `verifying`).
    Stage(&'static str),
}

/// The committed run.
#[derive(Debug, Clone, PartialEq)]
pub struct AutotuneRun {
    /// The report.
    pub report: AutotuneReport,
    /// The output directory.
    pub dir: PathBuf,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RosError + '_ {
    move |e| RosError::Record(format!("cannot write {}: {e}", path.display()))
}

fn ident_err(e: IdentError) -> RosError {
    RosError::Model(format!("identification: {e}"))
}

/// Identify every wheel of the experiment in `dir` (its `rosbag/` read by tandem-bag).
pub fn identify_dir(
    dir: &Path,
    rec: &tandem_ident::experiment::ExperimentRecord,
    opts: &IdentOptions,
) -> Result<ExperimentIdentification, RosError> {
    let bag = dir.join(BAG_DIR);
    identify_experiment(rec, &dir.display().to_string(), opts, |input, output| {
        tandem_ident::experiment::read_wheel_series(&bag, input, output)
    })
    .map_err(ident_err)
}

/// The robust `fastest` design of one identified wheel for a PI sampled at `period`: the
/// analysis the CLI's `tune --method fastest --uncertainty from-ident --control-period`
/// runs. With a control period the engine designs for the sampled loop (the zero-order
/// hold's delay added to `h`, [`tandem_tuning::analysis::SAMPLING_DELAYS`]) and analyses the
/// digital loop on the identified plant; `parameters` hold `sampling_delay_s`.
pub fn design_wheel(
    id: &tandem_ident::Identification,
    period: f64,
    max_overshoot: f64,
) -> Result<tandem_tuning::analysis::Analysis, RosError> {
    let model = |e: &dyn std::fmt::Display| RosError::Model(format!("design: {e}"));
    let rules = tandem_request::DesignRequest {
        uncertainty: Some("from-ident".into()),
        max_overshoot,
        ..Default::default()
    };
    let sim = tandem_request::AnalysisRequest {
        control_period: Some(period),
        ..Default::default()
    };
    let opts = sim.options_for(&id.plant, true).map_err(|e| model(&e))?;
    rules.check().map_err(|e| model(&e))?;
    let pbox = rules
        .plant_box(&id.plant, Some(id))
        .map_err(|e| model(&e))?;
    let methods = rules
        .methods(&["fastest"], opts.settling_band, pbox)
        .map_err(|e| model(&e))?;
    let ctx = tandem_tuning::analysis::PlantContext::new(&id.plant);
    let m = tandem_tuning::pipeline::analyse_methods(&ctx, &methods, &opts, pbox.as_ref())
        .map_err(|e| model(&e))?;
    let a = m
        .analyses
        .into_iter()
        .next()
        .ok_or_else(|| RosError::Model("design: no fastest design was found".into()))?;
    if !a.report.stable {
        return Err(RosError::Model(
            "design: the fastest design is not stable as a digital loop at the command period"
                .into(),
        ));
    }
    Ok(a)
}

/// How the verification loop was clocked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopClock {
    /// One PI update per joint state received, as a ros2_control controller updates once
    /// per read of the hardware: chosen when the joint states come at the command rate
    /// (within 10 %).
    JointStates,
    /// A timer at the command period reading the latest joint state: chosen otherwise.
    Timer,
}

/// How the verification loop ran: what the prediction for it needs to know.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopTiming {
    /// How it was clocked.
    pub clock: LoopClock,
    /// The joint states' arrival rate measured before the step \[Hz\].
    pub joint_states_rate_hz: f64,
    /// Mean age of the joint state each PI update used, from its arrival to the command
    /// \[s\]: the delay this loop adds to the identified plant's (whose `h` already holds the
    /// transport both ways, the bag's times being arrival times).
    pub measurement_age_s: f64,
    /// Largest such age \[s\].
    pub measurement_age_max_s: f64,
    /// Joint states that came and were never used, the loop having woken late for them
    /// (clocked by the joint states: a late wake-up skips to the newest; by a timer: none
    /// counted). Not zero means the loop ran slower than designed for a moment, and the
    /// measured response carries it.
    pub skipped_joint_states: u64,
    /// Clocked by the joint states: updates made more than half a period after their joint
    /// state came (0 for a timer, whose joint states are as old as the phase makes them).
    pub late_updates: u64,
    /// Spread (largest minus smallest) of the joint states' arrival minus their stamps over
    /// the run \[s\]: a clock offset cancels, so more than a fraction of a period is a robot
    /// or a transport that stalled and delivered late, which the measured response carries.
    pub arrival_spread_s: f64,
}

/// A closed-loop step response measured on the robot, per wheel: times \[s\] from the step,
/// speeds \[rad/s\] and commands \[V\].
#[derive(Debug, Clone, PartialEq)]
pub struct Verification {
    /// Times \[s\] from the step.
    pub t: Vec<f64>,
    /// Per wheel, the measured speeds \[rad/s\].
    pub y: Vec<Vec<f64>>,
    /// Per wheel, the commands \[V\].
    pub u: Vec<Vec<f64>>,
    /// How the loop ran.
    pub timing: LoopTiming,
    /// Why it stopped early, if it did.
    pub aborted: Option<String>,
}

impl Verification {
    /// No samples yet for `joints` wheels, a loop of `clock` at `rate` \[Hz\].
    fn empty(joints: usize, clock: LoopClock, rate: f64) -> Self {
        Self {
            t: Vec::new(),
            y: vec![Vec::new(); joints],
            u: vec![Vec::new(); joints],
            timing: LoopTiming {
                clock,
                joint_states_rate_hz: rate,
                measurement_age_s: 0.0,
                measurement_age_max_s: 0.0,
                skipped_joint_states: 0,
                late_updates: 0,
                arrival_spread_s: 0.0,
            },
            aborted: None,
        }
    }
}

/// Joint states timed over at most 20 arrivals or 0.3 s: their rate \[Hz\].
fn arrival_rate(listener: &JointListener, stale: f64, stop: &AtomicBool) -> Result<f64, RosError> {
    let stale_err = || RosError::Aborted(format!("joint_states stopped: none for {stale} s"));
    let wait =
        |seen: u64| listener.next_after(seen, Instant::now() + Duration::from_secs_f64(stale));
    let first = wait(listener.received()).ok_or_else(stale_err)?;
    let mut last = first.clone();
    while last.count - first.count < 20
        && last.at.duration_since(first.at) < Duration::from_millis(300)
        && !stop.load(Ordering::Relaxed)
    {
        last = wait(last.count).ok_or_else(stale_err)?;
    }
    if stop.load(Ordering::Relaxed) {
        return Err(RosError::Aborted("interrupted (Ctrl-C)".into()));
    }
    let dt = last.at.duration_since(first.at).as_secs_f64();
    if last.count == first.count || dt <= 0.0 {
        return Err(stale_err());
    }
    Ok((last.count - first.count) as f64 / dt)
}

/// Close each wheel's loop through a [`DigitalPi`] of `gains` at `period` on the robot and
/// step the reference to `step` \[rad/s\] for `duration` \[s\] (see the module
/// documentation); the commands go to `NS/<controller>/commands`. The loop runs once per
/// joint state when they come at the command rate ([`LoopClock`]), which leaves it almost no
/// delay beyond the identified plant's.
#[allow(clippy::too_many_arguments)]
pub fn verify_on_robot(
    session: &SessionOptions,
    x: &ExperimentOptions,
    gains: &[PiGains],
    period: f64,
    step: f64,
    duration: f64,
    stop: &AtomicBool,
) -> Result<Verification, RosError> {
    x.validate()?;
    let cmd_topic = resolve_topic(&x.namespace, &commands_topic(&x.controller))?;
    let js_topic = resolve_topic(&x.namespace, JOINT_STATES_TOPIC)?;
    let z = session.open_until(stop, |_, _| {})?;
    let mut node = RosNode::new(z, session, &format!("autotune_{}", x.robot))?;
    let publisher = std::sync::Arc::new(node.publisher::<Float64MultiArray>(&cmd_topic)?);
    let _emergency = EmergencyZero::register(&publisher, x.joints.len());
    let listener = JointListener::subscribe(&mut node, &js_topic, x.joints.clone(), |_| {})?;
    listener.wait_first(x.start_timeout, stop)?;
    // A speed from positions needs two joint states: wait for it (bounded).
    let t0 = Instant::now();
    while listener.latest(Instant::now()).1.is_none()
        && t0.elapsed().as_secs_f64() < x.stale_timeout.max(0.5)
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    // A gap or a Ctrl-C while the rate is measured ends the verification, not the run: the
    // report of what was identified and designed is still written.
    let rate = match arrival_rate(&listener, x.stale_timeout, stop) {
        Ok(r) => r,
        Err(e) => {
            let mut v = Verification::empty(x.joints.len(), LoopClock::Timer, 0.0);
            v.aborted = Some(format!("before the step: {e}"));
            return Ok(v);
        }
    };
    let clock = if (rate * period - 1.0).abs() <= 0.1 {
        LoopClock::JointStates
    } else {
        LoopClock::Timer
    };
    let mut pis = gains
        .iter()
        .map(|g| {
            PiConfig::new(*g, period)
                .and_then(|c| c.with_limits(-x.max_command, x.max_command))
                .map(DigitalPi::new)
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| RosError::Model(e.to_string()))?;
    let n = x.joints.len();
    let sent = AtomicU64::new(0);
    let mut v = Verification::empty(n, clock, rate);
    let stale = Duration::from_secs_f64(x.stale_timeout);
    let mut age_sum = 0.0;
    let mut lag_range = (f64::INFINITY, f64::NEG_INFINITY);
    {
        // Zero on every way out.
        let _zero = HoldThenZero::new(&publisher, None, vec![0.0; n], &sent);
        let p = Duration::from_secs_f64(period);
        let mut seen = listener.received();
        let mut start: Option<Instant> = None;
        let mut k: u64 = 0;
        loop {
            if stop.load(Ordering::Relaxed) {
                v.aborted = Some("interrupted (Ctrl-C)".into());
                break;
            }
            let sample = match clock {
                LoopClock::JointStates => listener.next_after(seen, Instant::now() + stale),
                LoopClock::Timer => listener.current(),
            };
            let now = Instant::now();
            let t = start.map_or(0.0, |s| now.duration_since(s).as_secs_f64());
            if t >= duration {
                break;
            }
            let age = sample.as_ref().map_or(f64::INFINITY, |s| {
                now.saturating_duration_since(s.at).as_secs_f64()
            });
            if age > x.stale_timeout {
                v.aborted = Some(format!(
                    "joint_states stopped: none for {:.3} s (limit {} s) at t = {t:.3} s",
                    age.min(x.stale_timeout),
                    x.stale_timeout
                ));
                break;
            }
            if clock == LoopClock::JointStates && !v.t.is_empty() {
                if let Some(s) = &sample {
                    v.timing.skipped_joint_states += s.count.saturating_sub(seen + 1);
                }
            }
            if clock == LoopClock::JointStates && age > 0.5 * period {
                v.timing.late_updates += 1;
            }
            if let Some(s) = &sample {
                lag_range = (
                    lag_range.0.min(s.stamp_lag_s),
                    lag_range.1.max(s.stamp_lag_s),
                );
            }
            let Some(y) = sample.and_then(|s| {
                seen = s.count;
                s.speeds
            }) else {
                v.aborted = Some("the joint states gave no wheel speed".into());
                break;
            };
            if let Some((j, s)) = y
                .iter()
                .enumerate()
                .find(|(_, s)| !(s.is_finite() && s.abs() <= x.max_joint_speed))
            {
                v.aborted = Some(format!(
                    "joint {} turned at {s:.3} rad/s, beyond --max-joint-speed {} rad/s",
                    x.joints[j], x.max_joint_speed
                ));
                break;
            }
            let u: Vec<f64> = pis
                .iter_mut()
                .zip(&y)
                .map(|(pi, yj)| pi.update(step, *yj))
                .collect();
            let u = send_command(&publisher, u)?.data;
            let start = *start.get_or_insert(now);
            v.t.push(now.duration_since(start).as_secs_f64());
            age_sum += age;
            v.timing.measurement_age_max_s = v.timing.measurement_age_max_s.max(age);
            for j in 0..n {
                v.y[j].push(y[j]);
                v.u[j].push(u[j]);
            }
            k += 1;
            if clock == LoopClock::Timer {
                let next = start + p.mul_f64(k as f64);
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                }
            }
        }
    }
    if !v.t.is_empty() {
        v.timing.measurement_age_s = age_sum / v.t.len() as f64;
    }
    if lag_range.1 >= lag_range.0 {
        v.timing.arrival_spread_s = lag_range.1 - lag_range.0;
    }
    Ok(v)
}

/// The digital loop of `gains` at `period` around `plant` with `extra_delay` \[s\] added to
/// its `h`: the prediction for a verification loop whose measurements were that old.
pub fn predict_loop(
    plant: &Fopdt,
    gains: &PiGains,
    period: f64,
    extra_delay: f64,
) -> Result<tandem_tuning::analysis::Responses, RosError> {
    let model = |e: &dyn std::fmt::Display| RosError::Model(format!("loop prediction: {e}"));
    let p = Fopdt::new(plant.k(), plant.h() + extra_delay.max(0.0), plant.t())
        .map_err(|e| model(&e))?;
    let opts = tandem_request::AnalysisRequest {
        control_period: Some(period),
        ..Default::default()
    }
    .options_for(&p, true)
    .map_err(|e| model(&e))?;
    tandem_tuning::analysis::responses(&p, gains, &opts).map_err(|e| model(&e))
}

/// Run the whole autotune (see the module documentation).
pub fn run_autotune(
    session: &SessionOptions,
    opts: &AutotuneOptions,
    stop: &AtomicBool,
    mut events: impl FnMut(&AutotuneEvent),
) -> Result<AutotuneRun, RosError> {
    let v = opts.verify_step;
    if !(v.is_finite() && v >= 0.0) {
        return Err(RosError::Arg {
            flag: "--verify-step",
            why: format!("{v}: accepted a finite speed >= 0 rad/s (0: no verification)"),
        });
    }
    if v >= opts.experiment.max_joint_speed {
        return Err(RosError::Arg {
            flag: "--verify-step",
            why: format!(
                "{v} rad/s is not below --max-joint-speed {} rad/s",
                opts.experiment.max_joint_speed
            ),
        });
    }
    let d = opts.verify_duration;
    if !(d.is_finite() && d > 0.0 && d <= 600.0) {
        return Err(RosError::Arg {
            flag: "--verify-duration",
            why: format!("{d}: accepted (0, 600] s"),
        });
    }
    let mo = opts.max_overshoot;
    if !(mo.is_finite() && (0.0..=100.0).contains(&mo)) {
        return Err(RosError::Arg {
            flag: "--max-overshoot",
            why: format!("{mo}: accepted [0, 100] %"),
        });
    }
    opts.experiment.validate()?;
    let out = OutputDir::begin(&opts.out).map_err(tandem_run::RunError::from)?;
    let mut x = opts.experiment.clone();
    x.out = out.path().join("experiment");
    let exp = run_experiment(session, &x, stop, |e| {
        events(&AutotuneEvent::Experiment(e.clone()));
    })?;
    if let Some(a) = &exp.record.aborted {
        return Err(RosError::Aborted(a.clone()));
    }
    events(&AutotuneEvent::Stage("identifying"));
    let ids = identify_dir(&exp.dir, &exp.record, &opts.ident)?;
    let mut files = vec!["experiment/".to_string()];
    let write = |name: &str, text: &str, files: &mut Vec<String>| -> Result<(), RosError> {
        let p = out.path().join(name);
        std::fs::write(&p, text).map_err(io(&p))?;
        files.push(name.to_string());
        Ok(())
    };
    write("identification.json", &json_text(&ids)?, &mut files)?;

    events(&AutotuneEvent::Stage("designing"));
    let period = 1.0 / x.rate;
    let mut designs = Vec::with_capacity(ids.wheels.len());
    for w in &ids.wheels {
        designs.push(design_wheel(&w.identification, period, opts.max_overshoot)?);
    }
    let loops: Vec<tandem_export::WheelLoop> = ids
        .wheels
        .iter()
        .zip(&designs)
        .map(|(w, a)| {
            Ok(tandem_export::WheelLoop {
                name: tandem_export::identifier(&w.joint),
                plant: w.identification.plant,
                method: a.report.method.to_string(),
                gains: PiGains::new(a.report.kp, a.report.ki)
                    .map_err(|e| RosError::Model(e.to_string()))?,
                sample_period: period,
                voltage_limit: x.max_command,
            })
        })
        .collect::<Result<_, RosError>>()?;
    let export = |t: tandem_export::Target| {
        tandem_export::export(t, &loops).map_err(|e| RosError::Model(format!("export: {e}")))
    };
    write(
        "pid_controller.yaml",
        &export(tandem_export::Target::Ros2Control)?,
        &mut files,
    )?;
    write(
        "tandem_pi.h",
        &export(tandem_export::Target::CHeader)?,
        &mut files,
    )?;

    let gains: Vec<PiGains> = loops.iter().map(|l| l.gains).collect();
    let band = designs
        .first()
        .and_then(|a| a.report.step.as_ref())
        .map_or(0.02, |s| s.settling_band);
    let verification = if v > 0.0 {
        events(&AutotuneEvent::Stage("verifying"));
        Some(verify_on_robot(
            session,
            &x,
            &gains,
            period,
            v,
            opts.verify_duration,
            stop,
        )?)
    } else {
        None
    };
    let loop_predictions = match &verification {
        Some(ver) => ids
            .wheels
            .iter()
            .zip(&gains)
            // A prediction that cannot be made (the loop unstable with the measured age
            // added) is left out, not the report.
            .map(|(w, g)| {
                predict_loop(
                    &w.identification.plant,
                    g,
                    period,
                    ver.timing.measurement_age_s,
                )
                .ok()
            })
            .collect(),
        None => vec![None; ids.wheels.len()],
    };
    let wheels: Vec<WheelTuning> = ids
        .wheels
        .iter()
        .zip(&designs)
        .enumerate()
        .map(|(j, (w, a))| {
            let id = &w.identification;
            let measured = verification.as_ref().and_then(|ver| {
                StepMetrics::from_response(&ver.t, &ver.y[j], &ver.u[j], v, band)
                    .as_ref()
                    .map(StepComparison::from)
            });
            WheelTuning {
                joint: w.joint.clone(),
                plant: id.plant,
                ci95: id.ci95.map(|c| [c.k, c.h, c.t]),
                kp: a.report.kp,
                ki: a.report.ki,
                period,
                predicted: a.report.step.as_ref().map(StepComparison::from),
                predicted_loop: loop_predictions[j]
                    .as_ref()
                    .and_then(|r| r.step.as_ref())
                    .map(StepComparison::from),
                measured,
                measured_noise_rad_s: verification
                    .as_ref()
                    .filter(|_| measured.is_some_and(|m| m.settling_time_s.is_some()))
                    .and_then(|ver| tail_spread(&ver.y[j])),
            }
        })
        .collect();
    let mut report = AutotuneReport {
        schema: tandem_json::Schema::default(),
        robot: x.robot.clone(),
        wheels,
        verify_step: v,
        settling_band: band,
        verification_aborted: verification.as_ref().and_then(|ver| ver.aborted.clone()),
        verification_loop: verification.as_ref().map(|ver| ver.timing),
        files: Vec::new(),
    };
    let html = report_html(&report, &designs, &loop_predictions, verification.as_ref());
    write("report.html", &html, &mut files)?;
    files.push("autotune.json".into());
    report.files = files.clone();
    let mut f2 = Vec::new();
    write("autotune.json", &json_text(&report)?, &mut f2)?;
    let dir = out.commit().map_err(tandem_run::RunError::from)?;
    Ok(AutotuneRun { report, dir })
}

/// Standard deviation of the last quarter of `y` about its mean (none under 8 samples); read
/// as noise only for a run that settled.
fn tail_spread(y: &[f64]) -> Option<f64> {
    let tail = &y[y.len() - y.len() / 4..];
    if tail.len() < 8 {
        return None;
    }
    let n = tail.len() as f64;
    let mean = tail.iter().sum::<f64>() / n;
    Some((tail.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

fn json_text<T: Serialize>(v: &T) -> Result<String, RosError> {
    tandem_json::to_text(v).map_err(|e| RosError::Run(tandem_run::RunError::Json(e)))
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("not settled".into(), |x| format!("{x:.digits$}"))
}

/// The HTML page: the plants, gains, predicted vs measured figures, and each wheel's
/// predicted and measured step responses.
fn report_html(
    r: &AutotuneReport,
    designs: &[tandem_tuning::analysis::Analysis],
    loops: &[Option<tandem_tuning::analysis::Responses>],
    ver: Option<&Verification>,
) -> String {
    let mut h = tandem_report::HtmlReport::new(&format!("tandem autotune: {}", r.robot));
    h.heading(2, "Wheels");
    let rows: Vec<Vec<String>> = r
        .wheels
        .iter()
        .map(|w| {
            vec![
                w.joint.clone(),
                format!("{:.4}", w.plant.k()),
                format!("{:.4}", w.plant.h()),
                format!("{:.4}", w.plant.t()),
                format!("{:.4}", w.kp),
                format!("{:.4}", w.ki),
                w.predicted
                    .map_or("-".into(), |p| format!("{:.2}", p.overshoot_pct)),
                w.predicted_loop
                    .map_or("-".into(), |p| format!("{:.2}", p.overshoot_pct)),
                w.measured
                    .map_or("-".into(), |p| format!("{:.2}", p.overshoot_pct)),
                w.predicted
                    .map_or("-".into(), |p| fmt_opt(p.settling_time_s, 3)),
                w.predicted_loop
                    .map_or("-".into(), |p| fmt_opt(p.settling_time_s, 3)),
                w.measured
                    .map_or("-".into(), |p| fmt_opt(p.settling_time_s, 3)),
            ]
        })
        .collect();
    h.table(
        &[
            "joint",
            "k [(rad/s)/V]",
            "h [s]",
            "T [s]",
            "Kp [V/(rad/s)]",
            "Ki [V/rad]",
            "overshoot predicted [%]",
            "overshoot predicted, loop as run [%]",
            "overshoot measured [%]",
            "settling predicted [s]",
            "settling predicted, loop as run [s]",
            "settling measured [s]",
        ],
        &rows,
    );
    let timing = r.verification_loop.map_or(String::new(), |l| {
        format!(
            " The loop was clocked by {} (joint states measured at {:.1} Hz); the joint state \
             each update used was on average {:.2} ms old (at most {:.2} ms); {} joint states \
             skipped and {} late updates; their arrivals spread {:.2} ms against their stamps.",
            match l.clock {
                LoopClock::JointStates => "the joint states, one update per message",
                LoopClock::Timer => "a timer at the command period",
            },
            l.joint_states_rate_hz,
            1e3 * l.measurement_age_s,
            1e3 * l.measurement_age_max_s,
            l.skipped_joint_states,
            l.late_updates,
            1e3 * l.arrival_spread_s
        )
    });
    h.paragraph(&format!(
        "Verification: a reference step of {} rad/s, the PI run by tandem-ros over the robot's \
         forward command controller at {} s; settling band {} %. Predicted: the design's \
         digital loop on the identified plant (whose delay holds the transport both ways). \
         Predicted, loop as run: the same with the measured joint-state age added to the \
         delay.{timing}",
        r.verify_step,
        r.wheels.first().map_or(0.0, |w| w.period),
        100.0 * r.settling_band
    ));
    if let Some(a) = &r.verification_aborted {
        h.paragraph(&format!("The verification stopped early: {a}"));
    }
    if let Some(v) = ver {
        for (j, ((w, d), lp)) in r.wheels.iter().zip(designs).zip(loops).enumerate() {
            let mut p = tandem_report::LinePlot::new(
                format!("{}: reference step", w.joint),
                "t [s]",
                "wheel speed [rad/s]",
            );
            // A unit response scaled to the verification's step.
            let scaled = |s: &tandem_plant::LoopResponse| -> Vec<(f64, f64)> {
                s.t.iter()
                    .zip(&s.y)
                    .map(|(t, y)| (*t, y * r.verify_step))
                    .collect()
            };
            p.series
                .push(tandem_report::Series::new("predicted", scaled(&d.servo)).dashed());
            if let Some(lp) = lp {
                p.series.push(
                    tandem_report::Series::new("predicted, loop as run", scaled(&lp.servo))
                        .dashed(),
                );
            }
            p.series.push(tandem_report::Series::new(
                "measured",
                v.t.iter().copied().zip(v.y[j].iter().copied()).collect(),
            ));
            if let Ok(svg) = tandem_report::line_plot_svg(&p) {
                h.figure(&svg, &format!("{}: predicted and measured", w.joint), None);
            }
        }
    }
    h.render()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_plant::sim::DelayedFopdt;

    #[test]
    fn tail_spread_is_the_sample_deviation_of_the_last_quarter() {
        // 40 samples: a ramp (ignored), then ±0.5 alternating over the last 10.
        let mut y: Vec<f64> = (0..30).map(f64::from).collect();
        y.extend((0..10).map(|i| 5.0 + if i % 2 == 0 { 0.5 } else { -0.5 }));
        let s = tail_spread(&y).unwrap();
        assert!((s - 0.5 * (10.0f64 / 9.0).sqrt()).abs() < 1e-12, "{s}");
        assert_eq!(tail_spread(&[1.0; 20]), None);
    }

    #[test]
    fn loop_prediction_matches_the_exported_pi_stepped_around_the_rig_plant() {
        // A second route to the prediction: tandem_pi::DigitalPi (the law the exports and the
        // verification run) updated every period around the sim-robot's exact-delay plant
        // stepper, the measurement `extra` older, recorded on a fine grid.
        let plant = Fopdt::new(1.0646, 0.084, 0.056).unwrap();
        let gains = PiGains::new(0.4125, 5.3975).unwrap();
        let (period, extra, dt) = (0.01, 0.003, 1e-4);
        let pred = predict_loop(&plant, &gains, period, extra).unwrap();
        let want = pred.step.unwrap();
        let delayed = Fopdt::new(plant.k(), plant.h() + extra, plant.t()).unwrap();
        let mut sim = DelayedFopdt::new(&delayed, dt, 0.0, 0.0).unwrap();
        let mut pi = DigitalPi::new(PiConfig::new(gains, period).unwrap());
        let per = (period / dt).round() as usize;
        let (mut t, mut y, mut u) = (Vec::new(), Vec::new(), Vec::new());
        let (mut yk, mut uk) = (0.0, 0.0);
        for i in 0..(3.0 / dt) as usize {
            if i % per == 0 {
                uk = pi.update(1.0, yk);
            }
            t.push(i as f64 * dt);
            y.push(yk);
            u.push(uk);
            yk = sim.step(uk);
        }
        let got = StepMetrics::from_response(&t, &y, &u, 1.0, want.settling_band).unwrap();
        assert!(
            // Measured 3e-4 pp apart: the fine grid's peak sits within dt of the true one.
            (got.overshoot_pct - want.overshoot_pct).abs() < 5e-3,
            "{got:?} vs {want:?}"
        );
        let (a, b) = (got.settling_time_s.unwrap(), want.settling_time_s.unwrap());
        assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        // The added delay is felt: without it the loop settles differently.
        let none = predict_loop(&plant, &gains, period, 0.0)
            .unwrap()
            .step
            .unwrap();
        assert!(
            (none.overshoot_pct - want.overshoot_pct).abs() > 0.05 || {
                let c = none.settling_time_s.unwrap();
                (c - b).abs() > 5e-3
            }
        );
    }
}
