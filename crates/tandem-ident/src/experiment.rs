//! The record of an identification experiment (`experiment.json`, written by
//! `tandem-ros experiment`) and the per-wheel records cut from its bag.
//!
//! An experiment directory holds `rosbag/` (rosbag2: the voltage commands as sent, a
//! `std_msgs/msg/Float64MultiArray` per command, and the `sensor_msgs/msg/JointState`
//! messages as received) and `experiment.json` ([`ExperimentRecord`]): the topics, the
//! joints, the [`Plan`] played, the caps, which measurement gives the wheel speeds, and why
//! the experiment stopped early if it did. Wheel `j`'s record is the part of the bag inside
//! its window ([`ExperimentRecord::window_s`]: the whole plan when all wheels played at
//! once, wheel `j`'s turn when they played one at a time).
//!
//! Units: time \[s\] (stamps \[ns\]), voltage \[V\], speed \[rad/s\].

use serde::{Deserialize, Serialize};

use crate::excitation::{Plan, Wheels};
use crate::IdentError;

/// The bag's directory inside an experiment's directory.
pub const BAG_DIR: &str = "rosbag";
/// The record's file name inside an experiment's directory.
pub const EXPERIMENT_JSON: &str = "experiment.json";

tandem_json::schema!(
    /// The schema tag of an [`ExperimentRecord`], `tandem.experiment/1`.
    pub ExperimentSchema = "tandem.experiment/1"
);

/// Which field of the joint states gives the wheel speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// `velocity` \[rad/s\], as the robot reports it.
    Velocity,
    /// The backward difference of `position` \[rad\] between consecutive messages over
    /// their times ([`backward_difference`]; the robot reports no velocity).
    PositionDifference,
}

tandem_json::schema!(
    /// The schema tag of an [`ExperimentIdentification`],
    /// `tandem.experiment-identification/1`.
    pub ExperimentIdentificationSchema = "tandem.experiment-identification/1"
);

/// One wheel of an experiment, identified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelIdentification {
    /// The joint.
    pub joint: String,
    /// Its window in the plan \[s from the plan's start\].
    pub window_s: [f64; 2],
    /// The bag series read: input and output, `/topic:field`.
    pub input: String,
    /// The output series, `/topic:field`.
    pub output: String,
    /// What the bag reader skipped or assumed reading the series, one line each.
    pub series_warnings: Vec<String>,
    /// How late the bag's held input showed the commands' changes \[s\], added to the
    /// fitted `h` and its interval: the commands and the joint states are not on the same
    /// instants, and a command held from the next joint state looks this much late.
    #[serde(default)]
    pub input_lag_s: f64,
    /// The identification (plant, intervals, fit, warnings), its `h` corrected by
    /// `input_lag_s`.
    pub identification: crate::Identification,
}

/// One wheel's series as read from the experiment's bag: the input held onto the output's
/// times (see `tandem_bag::read_series`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WheelSeries {
    /// Time of the first sample \[ns since the Unix epoch\] (log time).
    pub first_ns: i64,
    /// Sample times \[s\] from `first_ns`.
    pub time: Vec<f64>,
    /// Commands \[V\].
    pub input: Vec<f64>,
    /// The joint-state field (speed \[rad/s\] or position \[rad\]).
    pub output: Vec<f64>,
    /// What the reader skipped or assumed.
    pub warnings: Vec<String>,
    /// How late the held input shows its changes on average \[s\] (see
    /// `tandem_bag::BagSeries::input_lag_s`): added back to the identified dead time.
    pub input_lag_s: f64,
    /// Each output sample's `header.stamp` \[ns\], when the messages have one: positions
    /// are differenced over these intervals.
    pub output_stamps_ns: Option<Vec<i64>>,
}

/// One wheel's series read from the experiment's bag (`bag`: the rosbag2 directory or its
/// MCAP file), `input` and `output` being `/topic:field`: both on their log times (the
/// commands carry no header, and one clock for both), with the reader's default limits.
/// What [`identify_experiment`]'s `read` is for a recorded experiment.
#[cfg(feature = "bag")]
pub fn read_wheel_series(
    bag: &std::path::Path,
    input: &str,
    output: &str,
) -> Result<WheelSeries, IdentError> {
    let series = |t: &str| {
        tandem_bag::SeriesSpec::parse(t).map_err(|e| IdentError::Series { why: e.to_string() })
    };
    let s = tandem_bag::read_series(
        bag,
        &series(input)?,
        &series(output)?,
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
        input_lag_s: s.input_lag_s,
        output_stamps_ns: s.output_stamps_ns,
    })
}

/// Identify every wheel of the experiment `rec` (its directory named `experiment` in the
/// report): `read(input, output)` reads the series `/topic:field` of the command and of the
/// joint state from the bag; each wheel's record is cut to its window
/// ([`ExperimentRecord::wheel_record`]) and identified with `opts`.
pub fn identify_experiment(
    rec: &ExperimentRecord,
    experiment: &str,
    opts: &crate::IdentOptions,
    mut read: impl FnMut(&str, &str) -> Result<WheelSeries, IdentError>,
) -> Result<ExperimentIdentification, IdentError> {
    rec.validate()?;
    let mut wheels = Vec::with_capacity(rec.joints.len());
    for (j, joint) in rec.joints.iter().enumerate() {
        let input = format!("{}:{}", rec.commands_topic, rec.input_field(j));
        let output = format!("{}:{}", rec.joint_states_topic, rec.output_field(j));
        let s = read(&input, &output)?;
        let (t, u, y) = rec.wheel_record_stamped(
            j,
            s.first_ns,
            &s.time,
            &s.input,
            &s.output,
            s.output_stamps_ns.as_deref(),
        )?;
        let data = crate::Dataset::new(t, u, y, &format!("{experiment} {joint}"))?;
        let mut identification = crate::identify(&data, opts, |_, _| {})?;
        let lag = if s.input_lag_s.is_finite() && s.input_lag_s > 0.0 {
            s.input_lag_s
        } else {
            0.0
        };
        shift_dead_time(&mut identification, lag)?;
        wheels.push(WheelIdentification {
            joint: joint.clone(),
            window_s: rec.window_s(j),
            input,
            output,
            series_warnings: s.warnings,
            input_lag_s: lag,
            identification,
        });
    }
    Ok(ExperimentIdentification {
        schema: tandem_json::Schema::default(),
        robot: rec.robot.clone(),
        experiment: experiment.to_string(),
        aborted: rec.aborted.clone(),
        wheels,
    })
}

/// Move an identification's dead time by `lag` \[s\] (its plant and its interval; the
/// covariance, the search record and the warnings stay those of the fit): the fit of a model
/// to an input shown `lag` late is the fit with `h + lag` to the input on time, exactly for a
/// constant lag and to first order for the mean of varying ones. For a bag's input held onto
/// the output's times, `lag` is `tandem_bag::BagSeries::input_lag_s`. A lag that is not
/// finite or not positive moves nothing.
pub fn shift_dead_time(id: &mut crate::Identification, lag: f64) -> Result<(), IdentError> {
    if !(lag.is_finite() && lag > 0.0) {
        return Ok(());
    }
    let p = id.plant;
    id.plant = tandem_plant::Fopdt::new(p.k(), p.h() + lag, p.t())?;
    if let Some(ci) = id.ci95.as_mut() {
        ci.h = [ci.h[0] + lag, ci.h[1] + lag];
    }
    Ok(())
}

/// What `tandem identify DIR --experiment` reports: every wheel of the experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentIdentification {
    /// `tandem.experiment-identification/1`.
    pub schema: tandem_json::Schema<ExperimentIdentificationSchema>,
    /// The robot.
    pub robot: String,
    /// The experiment directory read.
    pub experiment: String,
    /// Why the experiment stopped early, if it did (its record says).
    pub aborted: Option<String>,
    /// Each wheel, in joint order.
    pub wheels: Vec<WheelIdentification>,
}

/// `experiment.json`: what was played and how it ended, enough to identify every wheel
/// from the bag without naming topics or fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentRecord {
    /// `tandem.experiment/1`.
    pub schema: tandem_json::Schema<ExperimentSchema>,
    /// The robot.
    pub robot: String,
    /// The command topic (`std_msgs/msg/Float64MultiArray`, volts per joint, in joint order).
    pub commands_topic: String,
    /// The joint-state topic (`sensor_msgs/msg/JointState`).
    pub joint_states_topic: String,
    /// The wheel joints, in command order.
    pub joints: Vec<String>,
    /// Each joint's index in the joint states' arrays (as in the first one received).
    pub joint_state_index: Vec<usize>,
    /// The signal and how the wheels played it.
    pub plan: Plan,
    /// The cap on each command \[V\].
    pub max_command: f64,
    /// The scenario's voltage limit \[V\].
    pub voltage_limit: f64,
    /// The joint-speed abort threshold \[rad/s\].
    pub max_joint_speed: f64,
    /// Command rate \[Hz\].
    pub rate_hz: f64,
    /// Which joint-state field gives the wheel speeds.
    pub measurement: Measure,
    /// Log time of the plan's first command \[ns since the Unix epoch\] (the plan's `t = 0`).
    pub start_ns: u64,
    /// Commands sent (the plan's, then the holding level and the zeros).
    pub commands_sent: u64,
    /// Joint states received and recorded.
    pub joint_states_received: u64,
    /// Joint states that did not decode (dropped, not recorded).
    pub joint_states_dropped: u64,
    /// Messages the recording could not keep.
    pub recording_lost: u64,
    /// Why the experiment stopped early, if it did.
    pub aborted: Option<String>,
}

impl ExperimentRecord {
    /// Check that the record is self-consistent (joints and indices match the plan).
    pub fn validate(&self) -> Result<(), IdentError> {
        let bad = |why: String| IdentError::Experiment { why };
        if self.joints.is_empty() || self.joints.len() != self.plan.joints {
            return Err(bad(format!(
                "{} joints for a plan of {} wheels",
                self.joints.len(),
                self.plan.joints
            )));
        }
        if self.joint_state_index.len() != self.joints.len() {
            return Err(bad(format!(
                "{} joint-state indices for {} joints",
                self.joint_state_index.len(),
                self.joints.len()
            )));
        }
        self.plan
            .validate()
            .map_err(|e| bad(format!("plan: {e}")))?;
        Ok(())
    }

    /// Wheel `j`'s window \[s from the plan's start\]: the whole plan (all wheels at once)
    /// or its turn (one at a time), both ends included.
    #[must_use]
    pub fn window_s(&self, j: usize) -> [f64; 2] {
        match self.plan.wheels {
            Wheels::All => [0.0, self.plan.total()],
            Wheels::OneAtATime => {
                let t0 = self.plan.start_of(j);
                [t0, t0 + self.plan.excitation.total()]
            }
        }
    }

    /// The joint-state field that holds wheel `j`'s measurement, as a bag field path
    /// (`velocity[1]`, `position[0]`).
    #[must_use]
    pub fn output_field(&self, j: usize) -> String {
        let i = self.joint_state_index.get(j).copied().unwrap_or(j);
        match self.measurement {
            Measure::Velocity => format!("velocity[{i}]"),
            Measure::PositionDifference => format!("position[{i}]"),
        }
    }

    /// The command field of wheel `j` (`data[j]`).
    #[must_use]
    pub fn input_field(&self, j: usize) -> String {
        format!("data[{j}]")
    }

    /// Wheel `j`'s record from a series aligned on the output's times: `time` \[s\] from
    /// `first_ns` \[ns\], the held input \[V\] and the output (speed \[rad/s\], or position
    /// \[rad\] when [`Measure::PositionDifference`], differenced here). Keeps the samples in
    /// the wheel's window; times from the window's start.
    pub fn wheel_record(
        &self,
        j: usize,
        first_ns: i64,
        time: &[f64],
        input: &[f64],
        output: &[f64],
    ) -> Result<WheelRecord, IdentError> {
        self.wheel_record_stamped(j, first_ns, time, input, output, None)
    }

    /// [`Self::wheel_record`] with each output sample's stamp \[ns\] (`stamps`, same length
    /// as `output`): positions are then differenced over the stamps' intervals, the times
    /// the robot measured them at, and each speed is placed at its sample's time. The
    /// arrival times would put the transport's jitter into every speed (±1 ms of a 10 ms
    /// period is ±10 %, and two messages arriving together a division by almost zero).
    pub fn wheel_record_stamped(
        &self,
        j: usize,
        first_ns: i64,
        time: &[f64],
        input: &[f64],
        output: &[f64],
        stamps: Option<&[i64]>,
    ) -> Result<WheelRecord, IdentError> {
        let [a, b] = self.window_s(j);
        // Seconds from the plan's start of sample i.
        let offset = (first_ns as f64 - self.start_ns as f64) / 1e9;
        let stamps = stamps.filter(|s| s.len() == output.len());
        let (mut t, mut u, mut y, mut st) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in 0..time.len().min(input.len()).min(output.len()) {
            let s = time[i] + offset;
            if s >= a && s <= b {
                t.push(s - a);
                u.push(input[i]);
                y.push(output[i]);
                if let Some(ns) = stamps {
                    st.push(ns[i]);
                }
            }
        }
        if self.measurement == Measure::PositionDifference {
            // Stamps that do not advance (a driver that leaves them at zero, a coarse clock)
            // say nothing of the intervals: the arrival times are used then.
            if stamps.is_some() && st.windows(2).all(|w| w[1] > w[0]) {
                return Ok(stamped_difference(&t, &u, &y, &st));
            }
            let (t2, v) = backward_difference(&t, &y);
            let u2 = u.get(1..).map(<[f64]>::to_vec).unwrap_or_default();
            return Ok((t2, u2, v));
        }
        Ok((t, u, y))
    }
}

/// A wheel's record: times \[s\], inputs \[V\], outputs (speeds \[rad/s\]).
pub type WheelRecord = (Vec<f64>, Vec<f64>, Vec<f64>);

/// The backward difference of positions `p` over their stamps `ns` \[ns\], placed at the
/// samples' times `t` with their inputs `u`, `k >= 1`; samples whose stamp does not advance
/// are skipped.
fn stamped_difference(t: &[f64], u: &[f64], p: &[f64], ns: &[i64]) -> WheelRecord {
    let n = t.len().min(u.len()).min(p.len()).min(ns.len());
    let (mut tt, mut uu, mut v) = (Vec::new(), Vec::new(), Vec::new());
    for k in 1..n {
        let dt = (ns[k] as i128 - ns[k - 1] as i128) as f64 / 1e9;
        if dt > 0.0 && t[k] > tt.last().copied().unwrap_or(f64::NEG_INFINITY) {
            tt.push(t[k]);
            uu.push(u[k]);
            v.push((p[k] - p[k - 1]) / dt);
        }
    }
    (tt, uu, v)
}

/// The backward difference `v_k = (p_k − p_{k−1}) / (t_k − t_{k−1})` at the times `t_k`,
/// `k >= 1` (half a sample late on average: the identified delay includes it).
#[must_use]
pub fn backward_difference(t: &[f64], p: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = t.len().min(p.len());
    let mut tt = Vec::with_capacity(n.saturating_sub(1));
    let mut v = Vec::with_capacity(n.saturating_sub(1));
    for k in 1..n {
        let dt = t[k] - t[k - 1];
        if dt > 0.0 {
            tt.push(t[k]);
            v.push((p[k] - p[k - 1]) / dt);
        }
    }
    (tt, v)
}

#[cfg(test)]
// Exact by construction: window ends are sums of small binary fractions.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::excitation::{Excitation, Waveform};

    fn record(wheels: Wheels, measurement: Measure) -> ExperimentRecord {
        ExperimentRecord {
            schema: tandem_json::Schema::default(),
            robot: "r1".into(),
            commands_topic: "/r1/forward_command_controller/commands".into(),
            joint_states_topic: "/r1/joint_states".into(),
            joints: vec!["l".into(), "r".into()],
            joint_state_index: vec![1, 0],
            plan: Plan {
                excitation: Excitation {
                    waveform: Waveform::Step,
                    level: 0.0,
                    amplitude: 2.0,
                    duration: 1.0,
                    settle: 0.5,
                },
                joints: 2,
                wheels,
            },
            max_command: 12.0,
            voltage_limit: 12.0,
            max_joint_speed: 30.0,
            rate_hz: 100.0,
            measurement,
            start_ns: 1_000_000_000,
            commands_sent: 0,
            joint_states_received: 0,
            joint_states_dropped: 0,
            recording_lost: 0,
            aborted: None,
        }
    }

    #[test]
    fn windows_and_fields_follow_the_plan() {
        let r = record(Wheels::OneAtATime, Measure::Velocity);
        r.validate().unwrap();
        assert_eq!(r.window_s(0), [0.0, 2.0]);
        assert_eq!(r.window_s(1), [2.0, 4.0]);
        assert_eq!(r.output_field(0), "velocity[1]");
        assert_eq!(r.input_field(1), "data[1]");
        let all = record(Wheels::All, Measure::PositionDifference);
        assert_eq!(all.window_s(1), [0.0, 2.0]);
        assert_eq!(all.output_field(1), "position[0]");
        let mut bad = r;
        bad.joint_state_index.pop();
        assert!(bad.validate().is_err());
    }

    #[test]
    fn wheel_record_cuts_the_window_and_differences_positions() {
        // Samples every 0.5 s from 0.5 s before the plan's start (first_ns = 0.5 s).
        let r = record(Wheels::OneAtATime, Measure::Velocity);
        let time: Vec<f64> = (0..10).map(|k| 0.5 * k as f64).collect();
        let u: Vec<f64> = (0..10).map(f64::from).collect();
        let (t, uu, _) = r.wheel_record(1, 500_000_000, &time, &u, &u).unwrap();
        // Plan times −0.5, 0, ..., 4.0: wheel 1's window [2, 4] holds 2.0, 2.5, ..., 4.0.
        assert_eq!(t, vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        assert_eq!(uu, vec![5.0, 6.0, 7.0, 8.0, 9.0]);
        let p = record(Wheels::All, Measure::PositionDifference);
        let pos: Vec<f64> = time.iter().map(|t| 3.0 * t).collect();
        let (t, uu, v) = p.wheel_record(0, 1_000_000_000, &time, &u, &pos).unwrap();
        assert_eq!(t.len(), 4);
        assert_eq!(uu.len(), 4);
        assert!(v.iter().all(|v| (v - 3.0).abs() < 1e-12), "{v:?}");
    }

    #[test]
    fn stamped_positions_give_exact_speeds_whatever_the_arrival_jitter() {
        // A wheel at 3 rad/s measured every 10 ms (stamps exact), arriving with up to
        // ±2 ms of jitter, two of them together: the arrival times' quotient is far off
        // (one divides by 0.1 ms), the stamps' is exact.
        let p = record(Wheels::All, Measure::PositionDifference);
        let jitter = [
            0.0, 1.5e-3, -2e-3, 0.9e-3, 0.0, -1.2e-3, 1.8e-3, 1.9e-3, -0.4e-3, 0.0,
        ];
        let stamps: Vec<i64> = (0..10).map(|k| 10_000_000 * k).collect();
        let time: Vec<f64> = (0..10)
            .map(|k| 0.01 * k as f64 + jitter[k] + if k == 7 { -0.0099 } else { 0.0 })
            .collect();
        let mut order: Vec<usize> = (0..10).collect();
        order.sort_by(|&a, &b| time[a].total_cmp(&time[b]));
        let time: Vec<f64> = order.iter().map(|&k| time[k]).collect();
        let stamps: Vec<i64> = order.iter().map(|&k| stamps[k]).collect();
        let pos: Vec<f64> = stamps.iter().map(|&ns| 3.0 * ns as f64 / 1e9).collect();
        let u = vec![1.0; 10];
        let (_, _, by_arrival) = p.wheel_record(0, 1_000_000_000, &time, &u, &pos).unwrap();
        assert!(
            by_arrival.iter().any(|v| (v - 3.0).abs() > 1.0),
            "{by_arrival:?}"
        );
        let (t, uu, v) = p
            .wheel_record_stamped(0, 1_000_000_000, &time, &u, &pos, Some(&stamps))
            .unwrap();
        assert_eq!(t.len(), uu.len());
        assert!(t.windows(2).all(|w| w[1] > w[0]));
        // Each quotient of consecutive samples (by arrival) whose stamps advance.
        assert!(
            !v.is_empty() && v.iter().all(|v| (v - 3.0).abs() < 1e-9),
            "{v:?}"
        );
        // Stamps left at zero: the arrival times are differenced, as without stamps.
        let zeros = vec![0i64; 10];
        let (_, _, v0) = p
            .wheel_record_stamped(0, 1_000_000_000, &time, &u, &pos, Some(&zeros))
            .unwrap();
        assert_eq!(v0, by_arrival);
    }
}
