//! `tandem-ros autotune`: experiment → identification → design → export → verification on
//! the robot, in one run, into one output directory.
//!
//! 1. The identification experiment ([`crate::experiment`]) into `OUT/experiment/`.
//! 2. Every wheel identified from its window of the bag
//!    ([`tandem_ident::experiment::identify_experiment`]), as `tandem identify DIR
//!    --experiment` does: `OUT/identification.json`.
//! 3. Each wheel's PI designed by the robust `fastest` method over its own identified 95 %
//!    box (`--uncertainty from-ident`), analysed as a digital PI at the command period, as
//!    `tandem tune --from identification.json --method fastest --uncertainty from-ident
//!    --control-period TS` does.
//! 4. The designs exported: `OUT/pid_controller.yaml` (ros2_controllers `pid_controller`)
//!    and `OUT/tandem_pi.h` (C header; symbols suffixed `_<JOINT>`).
//! 5. Verification: a wheel-speed reference step closed through tandem's own
//!    [`tandem_pi::DigitalPi`] (the exported gains, period and clamps) running **in this
//!    node**: joint-state speeds in, voltage commands out on the forward command controller,
//!    at the command rate. This is the route that works with any robot exposing the
//!    ros2_control interfaces of the experiment, the sim-robot included, without loading a
//!    controller on it; a robot's own `pid_controller` with the exported YAML runs the same
//!    law with less transport delay. The measured overshoot and settling time are set side
//!    by side with those the design predicted (for the digital loop without transport
//!    delay).
//! 6. `OUT/autotune.json` ([`AutotuneReport`]) and `OUT/report.html`.
//!
//! The same safety holds in the verification as in the experiment: commands clamped to
//! `max_command`, the joint-speed abort, the joint-state timeout and Ctrl-C, and every way
//! out sends zero.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tandem_ident::experiment::{identify_experiment, ExperimentIdentification, WheelSeries};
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
    /// What the verification measured.
    pub measured: Option<StepComparison>,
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
        let spec = |t: &str| {
            tandem_bag::SeriesSpec::parse(t).map_err(|e| IdentError::Series { why: e.to_string() })
        };
        let s = tandem_bag::read_series(
            &bag,
            &spec(input)?,
            &spec(output)?,
            tandem_bag::TimeSource::Log,
            &tandem_bag::Limits::default(),
        )
        .map_err(|e| IdentError::Series { why: e.to_string() })?;
        Ok(WheelSeries {
            first_ns: s.first_ns,
            time: s.time,
            input: s.input,
            output: s.output,
            warnings: s.warnings,
        })
    })
    .map_err(ident_err)
}

/// The robust `fastest` design of one identified wheel at `period` (the analysis the CLI's
/// `tune --method fastest --uncertainty from-ident --control-period` runs).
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
            "design: the fastest design is not stable".into(),
        ));
    }
    Ok(a)
}

/// A closed-loop step response measured on the robot, per wheel: times \[s\] from the step,
/// speeds \[rad/s\] and commands \[V\].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Verification {
    /// Times \[s\] from the step.
    pub t: Vec<f64>,
    /// Per wheel, the measured speeds \[rad/s\].
    pub y: Vec<Vec<f64>>,
    /// Per wheel, the commands \[V\].
    pub u: Vec<Vec<f64>>,
    /// Why it stopped early, if it did.
    pub aborted: Option<String>,
}

/// Close each wheel's loop through a [`DigitalPi`] of `gains` at `period` on the robot and
/// step the reference to `step` \[rad/s\] for `duration` \[s\] (see the module
/// documentation); the commands go to `NS/<controller>/commands`.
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
    let mut v = Verification {
        y: vec![Vec::new(); n],
        u: vec![Vec::new(); n],
        ..Verification::default()
    };
    {
        // Zero on every way out.
        let _zero = HoldThenZero::new(&publisher, None, vec![0.0; n], &sent);
        let start = Instant::now();
        let p = Duration::from_secs_f64(period);
        let mut k: u64 = 0;
        loop {
            let now = Instant::now();
            let t = now.duration_since(start).as_secs_f64();
            if t >= duration {
                break;
            }
            if stop.load(Ordering::Relaxed) {
                v.aborted = Some("interrupted (Ctrl-C)".into());
                break;
            }
            let (age, speeds) = listener.latest(now);
            if age > x.stale_timeout {
                v.aborted = Some(format!(
                    "joint_states stopped: none for {age:.3} s (limit {} s) at t = {t:.3} s",
                    x.stale_timeout
                ));
                break;
            }
            let Some(y) = speeds else {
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
            v.t.push(t);
            for j in 0..n {
                v.y[j].push(y[j]);
                v.u[j].push(u[j]);
            }
            k += 1;
            let next = start + p.mul_f64(k as f64);
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
    }
    Ok(v)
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
                measured,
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
        files: Vec::new(),
    };
    let html = report_html(&report, &designs, verification.as_ref());
    write("report.html", &html, &mut files)?;
    files.push("autotune.json".into());
    report.files = files.clone();
    let mut f2 = Vec::new();
    write("autotune.json", &json_text(&report)?, &mut f2)?;
    let dir = out.commit().map_err(tandem_run::RunError::from)?;
    Ok(AutotuneRun { report, dir })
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
                w.measured
                    .map_or("-".into(), |p| format!("{:.2}", p.overshoot_pct)),
                w.predicted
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
            "overshoot measured [%]",
            "settling predicted [s]",
            "settling measured [s]",
        ],
        &rows,
    );
    h.paragraph(&format!(
        "Verification: a reference step of {} rad/s, the PI run by tandem-ros over the robot's \
         forward command controller at {} s; settling band {} %. Predicted: the digital loop on \
         the identified plant without transport delay.",
        r.verify_step,
        r.wheels.first().map_or(0.0, |w| w.period),
        100.0 * r.settling_band
    ));
    if let Some(a) = &r.verification_aborted {
        h.paragraph(&format!("The verification stopped early: {a}"));
    }
    if let Some(v) = ver {
        for (j, (w, d)) in r.wheels.iter().zip(designs).enumerate() {
            let mut p = tandem_report::LinePlot::new(
                format!("{}: reference step", w.joint),
                "t [s]",
                "wheel speed [rad/s]",
            );
            let pred: Vec<(f64, f64)> = d
                .servo
                .t
                .iter()
                .zip(&d.servo.y)
                .map(|(t, y)| (*t, y * r.verify_step))
                .collect();
            p.series
                .push(tandem_report::Series::new("predicted", pred).dashed());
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
