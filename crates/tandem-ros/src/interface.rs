//! Each robot's ROS 2 interface: its topics, command type and pose source, from the
//! scenario's `[robots.ros]` table, the command line, and the distribution's defaults (in
//! that order of precedence), checked against ROS 2's naming rules.
//!
//! Defaults: namespace `/<name>`, `cmd_topic = "cmd_vel"`, `odom_topic = "odom"`,
//! `pose_topic = "pose"` (relative names resolve in the namespace, so `/r1/cmd_vel` and
//! `/r1/odom`), `cmd_type = "twist_stamped"` for Jazzy, Kilted and Rolling and `"twist"` for
//! Humble, `pose_source = "odom"`, `world_frame = "world"`.

use tandem_robot::kinds::Kind;
use tandem_scenario::{CmdType, PoseSource, RobotRos};

use crate::wire::msg::{
    AckermannDriveStamped, Odometry, PoseStamped, RosMessage, Twist, TwistStamped,
};
use crate::wire::rmw::{resolve_topic, topic_keyexpr_for, Distro};
use crate::RosError;

/// A robot's resolved interface.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotInterface {
    /// The robot's name (scenario).
    pub name: String,
    /// Its namespace (`/r1`).
    pub namespace: String,
    /// Fully qualified command topic.
    pub cmd_topic: String,
    /// Fully qualified odometry topic.
    pub odom_topic: String,
    /// Fully qualified world-pose topic (used with `pose_source = "pose"`).
    pub pose_topic: String,
    /// Command message type.
    pub cmd_type: CmdType,
    /// Where the world pose comes from.
    pub pose_source: PoseSource,
    /// The world frame's id.
    pub world_frame: String,
}

/// The ROS 2 type name of a command type.
#[must_use]
pub fn cmd_type_name(t: CmdType) -> &'static str {
    match t {
        CmdType::Twist => Twist::TYPE_NAME,
        CmdType::TwistStamped => TwistStamped::TYPE_NAME,
        CmdType::AckermannDriveStamped => AckermannDriveStamped::TYPE_NAME,
    }
}

/// Parse a `cmd_type` value as the scenario spells it.
pub fn parse_cmd_type(flag: &'static str, s: &str) -> Result<CmdType, RosError> {
    match s {
        "twist_stamped" => Ok(CmdType::TwistStamped),
        "twist" => Ok(CmdType::Twist),
        "ackermann_drive_stamped" => Ok(CmdType::AckermannDriveStamped),
        _ => Err(RosError::Arg {
            flag,
            why: format!("'{s}': accepted twist_stamped, twist or ackermann_drive_stamped"),
        }),
    }
}

/// Parse a `pose_source` value.
pub fn parse_pose_source(flag: &'static str, s: &str) -> Result<PoseSource, RosError> {
    match s {
        "odom" => Ok(PoseSource::Odom),
        "pose" => Ok(PoseSource::Pose),
        "odom_in_world" => Ok(PoseSource::OdomInWorld),
        _ => Err(RosError::Arg {
            flag,
            why: format!("'{s}': accepted odom, pose or odom_in_world"),
        }),
    }
}

/// Apply one `KEY=VALUE` of `--ros NAME.KEY=VALUE` (or a single-robot flag) to a table.
pub fn set_key(
    ros: &mut RobotRos,
    flag: &'static str,
    key: &str,
    value: &str,
) -> Result<(), RosError> {
    let v = Some(value.to_string());
    match key {
        "namespace" => ros.namespace = v,
        "cmd_topic" => ros.cmd_topic = v,
        "odom_topic" => ros.odom_topic = v,
        "pose_topic" => ros.pose_topic = v,
        "world_frame" => ros.world_frame = v,
        "cmd_type" => ros.cmd_type = Some(parse_cmd_type(flag, value)?),
        "pose_source" => ros.pose_source = Some(parse_pose_source(flag, value)?),
        _ => {
            return Err(RosError::Arg {
                flag,
                why: format!(
                    "unknown key '{key}' (accepted: namespace, cmd_topic, odom_topic, pose_topic, cmd_type, pose_source, world_frame)"
                ),
            })
        }
    }
    Ok(())
}

fn check_frame(name: &str, frame: &str) -> Result<(), RosError> {
    let ok = !frame.is_empty()
        && frame.len() <= 256
        && frame
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/');
    if ok {
        Ok(())
    } else {
        Err(RosError::Arg {
            flag: "world_frame",
            why: format!(
                "robot {name}: '{frame}': accepted letters, digits, '_' and '/' (1 to 256)"
            ),
        })
    }
}

impl RobotInterface {
    /// Resolve robot `name` of kind `kind` from its table (`table`, the scenario's with the
    /// command line's keys applied) and the distribution.
    pub fn resolve(
        name: &str,
        kind: Kind,
        table: &RobotRos,
        distro: Distro,
    ) -> Result<Self, RosError> {
        let namespace = table
            .namespace
            .clone()
            .unwrap_or_else(|| format!("/{name}"));
        let ns_abs = if namespace.starts_with('/') {
            namespace.clone()
        } else {
            format!("/{namespace}")
        };
        if ns_abs != "/" {
            crate::wire::rmw::check_topic(ns_abs.trim_end_matches('/'))?;
        }
        let topic = |v: &Option<String>, default: &str| {
            resolve_topic(&ns_abs, v.as_deref().unwrap_or(default))
        };
        let cmd_type = table.cmd_type.unwrap_or(if distro.stamped_commands() {
            CmdType::TwistStamped
        } else {
            CmdType::Twist
        });
        if cmd_type == CmdType::AckermannDriveStamped && kind == Kind::Differential {
            return Err(RosError::Arg {
                flag: "cmd_type",
                why: format!(
                    "robot {name}: ackermann_drive_stamped needs an ackermann or tricycle robot (a differential robot takes twist_stamped or twist)"
                ),
            });
        }
        let world_frame = table.world_frame.clone().unwrap_or_else(|| "world".into());
        check_frame(name, &world_frame)?;
        Ok(Self {
            name: name.to_string(),
            cmd_topic: topic(&table.cmd_topic, "cmd_vel")?,
            odom_topic: topic(&table.odom_topic, "odom")?,
            pose_topic: topic(&table.pose_topic, "pose")?,
            namespace: ns_abs,
            cmd_type,
            pose_source: table.pose_source.unwrap_or_default(),
            world_frame,
        })
    }

    /// The data key of the commands.
    pub fn cmd_key(&self, distro: Distro, domain: u32) -> Result<String, RosError> {
        Ok(match self.cmd_type {
            CmdType::Twist => topic_keyexpr_for::<Twist>(distro, domain, &self.cmd_topic)?,
            CmdType::TwistStamped => {
                topic_keyexpr_for::<TwistStamped>(distro, domain, &self.cmd_topic)?
            }
            CmdType::AckermannDriveStamped => {
                topic_keyexpr_for::<AckermannDriveStamped>(distro, domain, &self.cmd_topic)?
            }
        })
    }

    /// The data key of the odometry.
    pub fn odom_key(&self, distro: Distro, domain: u32) -> Result<String, RosError> {
        Ok(topic_keyexpr_for::<Odometry>(
            distro,
            domain,
            &self.odom_topic,
        )?)
    }

    /// The data key of the world poses.
    pub fn pose_key(&self, distro: Distro, domain: u32) -> Result<String, RosError> {
        Ok(topic_keyexpr_for::<PoseStamped>(
            distro,
            domain,
            &self.pose_topic,
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_the_distribution_and_tables_remap() {
        let i = RobotInterface::resolve(
            "r1",
            Kind::Differential,
            &RobotRos::default(),
            Distro::Jazzy,
        )
        .unwrap();
        assert_eq!(i.cmd_topic, "/r1/cmd_vel");
        assert_eq!(i.odom_topic, "/r1/odom");
        assert_eq!(i.pose_topic, "/r1/pose");
        assert_eq!(i.cmd_type, CmdType::TwistStamped);
        assert_eq!(i.pose_source, PoseSource::Odom);
        assert_eq!(i.world_frame, "world");
        let h = RobotInterface::resolve(
            "r1",
            Kind::Differential,
            &RobotRos::default(),
            Distro::Humble,
        )
        .unwrap();
        assert_eq!(h.cmd_type, CmdType::Twist);
        assert!(h
            .cmd_key(Distro::Humble, 0)
            .unwrap()
            .ends_with("/TypeHashNotSupported"));
        // A stock diff_drive_controller on a robot in namespace /bot.
        let mut t = RobotRos::default();
        set_key(&mut t, "--ros", "namespace", "/bot").unwrap();
        set_key(
            &mut t,
            "--ros",
            "cmd_topic",
            "diff_drive_controller/cmd_vel",
        )
        .unwrap();
        set_key(&mut t, "--ros", "odom_topic", "diff_drive_controller/odom").unwrap();
        let i = RobotInterface::resolve("r1", Kind::Differential, &t, Distro::Jazzy).unwrap();
        assert_eq!(i.cmd_topic, "/bot/diff_drive_controller/cmd_vel");
        assert_eq!(i.odom_topic, "/bot/diff_drive_controller/odom");
        assert_eq!(
            i.cmd_key(Distro::Jazzy, 0).unwrap(),
            format!(
                "0/bot/diff_drive_controller/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/{}",
                TwistStamped::type_hash()
            )
        );
        // Root namespace, absolute names.
        let mut t = RobotRos::default();
        set_key(&mut t, "--ros", "namespace", "/").unwrap();
        set_key(
            &mut t,
            "--ros",
            "cmd_topic",
            "/diff_drive_controller/cmd_vel",
        )
        .unwrap();
        let i = RobotInterface::resolve("r1", Kind::Differential, &t, Distro::Jazzy).unwrap();
        assert_eq!(i.cmd_topic, "/diff_drive_controller/cmd_vel");
        assert_eq!(i.odom_topic, "/odom");
    }

    #[test]
    fn bad_keys_and_values_are_refused_with_the_accepted_values() {
        let mut t = RobotRos::default();
        let e = set_key(&mut t, "--ros", "cmd_topc", "x")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown key 'cmd_topc'") && e.contains("cmd_topic"),
            "{e}"
        );
        let e = set_key(&mut t, "--cmd-type", "cmd_type", "twisty")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--cmd-type: 'twisty'"), "{e}");
        set_key(&mut t, "--ros", "cmd_type", "ackermann_drive_stamped").unwrap();
        let e = RobotInterface::resolve("d1", Kind::Differential, &t, Distro::Jazzy)
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs an ackermann or tricycle"), "{e}");
        assert!(RobotInterface::resolve("c", Kind::Ackermann, &t, Distro::Jazzy).is_ok());
        let mut t = RobotRos::default();
        set_key(&mut t, "--ros", "cmd_topic", "cmd vel").unwrap();
        assert!(RobotInterface::resolve("r1", Kind::Differential, &t, Distro::Jazzy).is_err());
        let mut t = RobotRos::default();
        set_key(&mut t, "--ros", "world_frame", "a b").unwrap();
        assert!(RobotInterface::resolve("r1", Kind::Differential, &t, Distro::Jazzy).is_err());
    }
}
