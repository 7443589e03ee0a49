//! Listening to a robot's `sensor_msgs/msg/JointState`: the speeds of chosen wheel joints,
//! from `velocity` when the messages carry it for every joint, else the backward difference
//! of `position` over the stamps ([`Measure`]), and how fresh they are. The experiment and
//! the autotune verification listen through it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use tandem_ident::experiment::Measure;

use crate::session::{RosNode, RosSubscription, TopicHealth};
use crate::wire::msg::JointState;
use crate::RosError;

/// The latest joint state: the speeds of the experiment's joints, its stamp, when it came.
#[derive(Debug, Clone, Default)]
struct Latest {
    first: Option<JointState>,
    speeds: Option<Vec<f64>>,
    prev_pos: Option<(Vec<f64>, f64)>,
    at: Option<Instant>,
    /// Wall-clock arrival minus `header.stamp` of the latest \[s\].
    stamp_lag: f64,
    count: u64,
}

/// Seconds since the Unix epoch on this machine's wall clock (0 before it).
fn wall_seconds() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Indices of `joints` in a joint state's names; `Err` names the first missing joint.
pub fn joint_indices(js: &JointState, joints: &[String]) -> Result<Vec<usize>, String> {
    joints
        .iter()
        .map(|j| {
            js.name.iter().position(|n| n == j).ok_or_else(|| {
                format!(
                    "joint '{j}' is not in the robot's joint_states (it has: {})",
                    if js.name.is_empty() {
                        "no joints".to_string()
                    } else {
                        js.name.join(", ")
                    }
                )
            })
        })
        .collect()
}

/// Which measurement a joint state allows for the joints at `idx`.
#[must_use]
pub fn measure_of(js: &JointState, idx: &[usize]) -> Option<Measure> {
    if idx.iter().all(|&i| i < js.velocity.len()) {
        Some(Measure::Velocity)
    } else if idx.iter().all(|&i| i < js.position.len()) {
        Some(Measure::PositionDifference)
    } else {
        None
    }
}

/// One joint state as the listener holds it.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSample {
    /// Joint states received so far, this one included.
    pub count: u64,
    /// When it came.
    pub at: Instant,
    /// The joints' speeds \[rad/s\] (none before they can be told).
    pub speeds: Option<Vec<f64>>,
    /// Its arrival on this machine's wall clock minus its `header.stamp` \[s\]: transport
    /// plus any clock offset between robot and here. The offset is constant, so a change of
    /// this across a run is a joint state that came late (a robot or a network that stalled).
    pub stamp_lag_s: f64,
}

/// The listener's state and the condition its waiters sleep on.
type Shared = (Mutex<Latest>, Condvar);

/// A subscription to a robot's joint states for a list of joints (see the module
/// documentation).
pub struct JointListener {
    latest: Arc<Shared>,
    health: Arc<TopicHealth>,
    joints: Vec<String>,
    topic: String,
    _sub: RosSubscription,
}

impl JointListener {
    /// Subscribe `topic` for `joints`; `on_raw` gets every decoded message's CDR bytes (for
    /// a recording).
    pub fn subscribe(
        node: &mut RosNode,
        topic: &str,
        joints: Vec<String>,
        on_raw: impl Fn(Vec<u8>) + Send + Sync + 'static,
    ) -> Result<Self, RosError> {
        let latest: Arc<Shared> = Arc::new((Mutex::new(Latest::default()), Condvar::new()));
        let health = TopicHealth::new(topic);
        let sub = {
            let latest = Arc::clone(&latest);
            let joints = joints.clone();
            node.subscribe_checked::<JointState, _>(topic, Arc::clone(&health), move |m| {
                on_raw(m.raw);
                let js = m.message;
                let (lock, arrived) = &*latest;
                let mut l = lock.lock().unwrap_or_else(PoisonError::into_inner);
                l.count += 1;
                l.at = Some(Instant::now());
                l.stamp_lag = wall_seconds() - js.header.stamp.as_secs_f64();
                let Ok(idx) = joint_indices(&js, &joints) else {
                    l.first.get_or_insert(js);
                    arrived.notify_all();
                    return Ok(());
                };
                let t = js.header.stamp.as_secs_f64();
                let speeds = match measure_of(&js, &idx) {
                    Some(Measure::Velocity) => Some(idx.iter().map(|&i| js.velocity[i]).collect()),
                    Some(Measure::PositionDifference) => {
                        let pos: Vec<f64> = idx.iter().map(|&i| js.position[i]).collect();
                        let v = match &l.prev_pos {
                            Some((p0, t0)) if t > *t0 => Some(
                                pos.iter()
                                    .zip(p0)
                                    .map(|(a, b)| (a - b) / (t - t0))
                                    .collect(),
                            ),
                            _ => l.speeds.clone(),
                        };
                        l.prev_pos = Some((pos, t));
                        v
                    }
                    None => None,
                };
                l.speeds = speeds.or(l.speeds.take());
                l.first.get_or_insert(js);
                arrived.notify_all();
                Ok(())
            })?
        };
        Ok(Self {
            latest,
            health,
            joints,
            topic: topic.to_string(),
            _sub: sub,
        })
    }

    /// Wait at most `timeout` \[s\] for the first joint state; then each joint's index in
    /// it and the measurement it allows. A joint it does not name is an error (`--joints`).
    pub fn wait_first(
        &self,
        timeout: f64,
        stop: &AtomicBool,
    ) -> Result<(Vec<usize>, Measure), RosError> {
        let arg = |why: String| RosError::Arg {
            flag: "--joints",
            why,
        };
        let t0 = Instant::now();
        let first = loop {
            if stop.load(Ordering::Relaxed) {
                return Err(RosError::Arg {
                    flag: "--start-timeout",
                    why: "interrupted before the first joint state".into(),
                });
            }
            if let Some(f) = self.lock().first.clone() {
                break f;
            }
            if t0.elapsed().as_secs_f64() > timeout {
                return Err(RosError::NoJointStates {
                    topic: self.topic.clone(),
                    waited: timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let idx = joint_indices(&first, &self.joints).map_err(arg)?;
        let m = measure_of(&first, &idx).ok_or_else(|| {
            arg(format!(
                "the joint states on {} carry neither a velocity nor a position for every joint",
                self.topic
            ))
        })?;
        Ok((idx, m))
    }

    /// The age \[s\] of the latest joint state at `now` (infinite before the first) and the
    /// joints' latest speeds \[rad/s\] (none before they can be told).
    #[must_use]
    pub fn latest(&self, now: Instant) -> (f64, Option<Vec<f64>>) {
        let l = self.lock();
        (
            l.at.map_or(f64::INFINITY, |a| {
                now.saturating_duration_since(a).as_secs_f64()
            }),
            l.speeds.clone(),
        )
    }

    /// Joint states received (decoded).
    #[must_use]
    pub fn received(&self) -> u64 {
        self.lock().count
    }

    /// Wait until a joint state after the `seen`-th has come, at most until `deadline`;
    /// none when it did not. A loop that calls this with the count it last got runs once
    /// per joint state, as a ros2_control controller runs once per read of the hardware.
    #[must_use]
    pub fn next_after(&self, seen: u64, deadline: Instant) -> Option<JointSample> {
        let (_, arrived) = &*self.latest;
        let mut l = self.lock();
        loop {
            if l.count > seen {
                return l.at.map(|at| JointSample {
                    count: l.count,
                    at,
                    speeds: l.speeds.clone(),
                    stamp_lag_s: l.stamp_lag,
                });
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            l = arrived
                .wait_timeout(l, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    /// The latest joint state (none before the first).
    #[must_use]
    pub fn current(&self) -> Option<JointSample> {
        let l = self.lock();
        l.at.map(|at| JointSample {
            count: l.count,
            at,
            speeds: l.speeds.clone(),
            stamp_lag_s: l.stamp_lag,
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Latest> {
        self.latest.0.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Joint states dropped (did not decode).
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.health.dropped()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_joints_are_named_and_measurements_chosen() {
        let js = JointState {
            name: vec!["a".into(), "b".into()],
            position: vec![0.0, 1.0],
            velocity: vec![],
            ..JointState::default()
        };
        let e = joint_indices(&js, &["b".into(), "c".into()]).unwrap_err();
        assert!(e.contains("'c'") && e.contains("a, b"), "{e}");
        let idx = joint_indices(&js, &["b".into(), "a".into()]).unwrap();
        assert_eq!(idx, vec![1, 0]);
        assert_eq!(measure_of(&js, &idx), Some(Measure::PositionDifference));
        let with_v = JointState {
            velocity: vec![0.0, 0.0],
            ..js.clone()
        };
        assert_eq!(measure_of(&with_v, &idx), Some(Measure::Velocity));
        let none = JointState {
            position: vec![],
            ..js
        };
        assert_eq!(measure_of(&none, &idx), None);
    }
}
