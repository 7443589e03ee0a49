#!/usr/bin/env python3
"""Write a ROS 2 bag (MCAP) of a wheel under a command, independently of tandem.

The writer is `mcap` + `mcap-ros2-support` (the MCAP project's Python libraries): it encodes
CDR from the ROS 2 .msg definitions below (texts of ROS 2 Jazzy common_interfaces and
rcl_interfaces), which also go into the bag as its ros2msg schemas. The wheel is a FOPDT
plant k e^{-hs}/(Ts+1) driven by a piecewise-constant command; its speed is computed in
closed form (a sum of delayed first-order step responses), not with any tandem code.

Topics:
  /motor_cmd    std_msgs/msg/Float64       the command [V], 50 Hz, log time = command time
  /joint_states sensor_msgs/msg/JointState velocity[1] = wheel speed [rad/s], 100 Hz;
                header.stamp = sampling time, log time = stamp + LATENCY (transport delay)
  /odom         nav_msgs/msg/Odometry      twist.twist.linear.x = R * wheel speed, 50 Hz

Prints one JSON line: the truth, the times and values written, for the tests to compare.
"""

import argparse
import json
import math
import random

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

SEP = "=" * 80 + "\n"

TIME = """# This message communicates ROS Time defined here:
# https://design.ros2.org/articles/clock_and_time.html

# The seconds component, valid over all int32 values.
int32 sec

# The nanoseconds component, valid in the range [0, 1e9), to be added to the seconds component.
# e.g.
# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}
# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}
uint32 nanosec
"""

HEADER = """# Standard metadata for higher-level stamped data types.
# This is generally used to communicate timestamped data
# in a particular coordinate frame.

# Two-integer timestamp that is expressed as seconds and nanoseconds.
builtin_interfaces/Time stamp

# Transform frame with which this data is associated.
string frame_id
"""

JOINT_STATE = """# This is a message that holds data to describe the state of a set of torque controlled joints.
#
# The state of each joint (revolute or prismatic) is defined by:
#  * the position of the joint (rad or m),
#  * the velocity of the joint (rad/s or m/s) and
#  * the effort that is applied in the joint (Nm or N).
#
# Each joint is uniquely identified by its name
# The header specifies the time at which the joint states were recorded. All the joint states
# in one message have to be recorded at the same time.
#
# This message consists of a multiple arrays, one for each part of the joint state.
# The goal is to make each of the fields optional. When e.g. your joints have no
# effort associated with them, you can leave the effort array empty.
#
# All arrays in this message should have the same size, or be empty.
# This is the only way to uniquely associate the joint name with the correct
# states.

std_msgs/Header header

string[] name
float64[] position
float64[] velocity
float64[] effort
"""

FLOAT64 = """# This was originally provided as an example message.
# It is deprecated as of Foxy
# It is recommended to create your own semantically meaningful message.
# However if you would like to continue using this please use the equivalent in example_msgs.

float64 data
"""

ODOMETRY = """# This represents an estimate of a position and velocity in free space.
# The pose in this message should be specified in the coordinate frame given by header.frame_id
# The twist in this message should be specified in the coordinate frame given by the child_frame_id

# Includes the frame id of the pose parent.
std_msgs/Header header

# Frame id the pose points to. The twist is in this coordinate frame.
string child_frame_id

# Estimated pose that is typically relative to a fixed world frame.
geometry_msgs/PoseWithCovariance pose

# Estimated linear and angular velocity relative to child_frame_id.
geometry_msgs/TwistWithCovariance twist
"""

POSE_WITH_COV = """# This represents a pose in free space with uncertainty.

Pose pose

# Row-major representation of the 6x6 covariance matrix
# The orientation parameters use a fixed-axis representation.
# In order, the parameters are:
# (x, y, z, rotation about X axis, rotation about Y axis, rotation about Z axis)
float64[36] covariance
"""

POSE = """# A representation of pose in free space, composed of position and orientation.

Point position
Quaternion orientation
"""

POINT = """# This contains the position of a point in free space
float64 x
float64 y
float64 z
"""

QUATERNION = """# This represents an orientation in free space in quaternion form.

float64 x 0
float64 y 0
float64 z 0
float64 w 1
"""

TWIST_WITH_COV = """# This expresses velocity in free space with uncertainty.

Twist twist

# Row-major representation of the 6x6 covariance matrix
# The orientation parameters use a fixed-axis representation.
# In order, the parameters are:
# (x, y, z, rotation about X axis, rotation about Y axis, rotation about Z axis)
float64[36] covariance
"""

TWIST = """# This expresses velocity in free space broken into its linear and angular parts.

Vector3  linear
Vector3  angular
"""

VECTOR3 = """# This represents a vector in free space.

# This is semantically different than a point.
# A vector is always anchored at the origin.
# When a transform is applied to a vector, it is applied relative to the origin.
float64 x
float64 y
float64 z
"""


def msgdef(main, deps):
    """The ros2msg schema text: the type's .msg, then each dependency after a separator."""
    return main + "".join(SEP + f"MSG: {name}\n" + text for name, text in deps)


JOINT_STATE_DEF = msgdef(
    JOINT_STATE, [("std_msgs/Header", HEADER), ("builtin_interfaces/Time", TIME)]
)
ODOMETRY_DEF = msgdef(
    ODOMETRY,
    [
        ("std_msgs/Header", HEADER),
        ("builtin_interfaces/Time", TIME),
        ("geometry_msgs/PoseWithCovariance", POSE_WITH_COV),
        ("geometry_msgs/Pose", POSE),
        ("geometry_msgs/Point", POINT),
        ("geometry_msgs/Quaternion", QUATERNION),
        ("geometry_msgs/TwistWithCovariance", TWIST_WITH_COV),
        ("geometry_msgs/Twist", TWIST),
        ("geometry_msgs/Vector3", VECTOR3),
    ],
)

# The plant and the record.
K, H, TAU, Y0 = 2.4, 0.047, 0.12, 0.1  # rad/s/V, s, s, rad/s
WHEEL_RADIUS = 0.05  # m
EPOCH_NS = 1_797_000_000 * 10**9  # stamps around 2026, as a robot's clock would give
OUT_PERIOD_NS = 10_000_000  # 100 Hz
CMD_PERIOD_NS = 20_000_000  # 50 Hz
FIRST_CMD_NS = 50_000_000  # 5 output samples come before the first command
LATENCY_NS = 25_000_000  # log time of /joint_states = stamp + 25 ms


def command_steps(duration_ns, rng):
    """(time_ns, level) of each level change, on the command grid, dwell >= 0.3 s."""
    steps = [(FIRST_CMD_NS, 0.0)]
    t = FIRST_CMD_NS + 500_000_000
    levels = [0.0, 0.5, 1.0, 1.5]
    while t < duration_ns - 600_000_000:
        level = rng.choice([v for v in levels if v != steps[-1][1]])
        steps.append((t, level))
        t += CMD_PERIOD_NS * rng.randint(15, 40)
    return steps


def level_at(steps, t_ns):
    """The command at t (held since its last change); 0 before the first command."""
    u = 0.0
    for ts, v in steps:
        if ts <= t_ns:
            u = v
    return u


def speed(steps, t_ns):
    """Exact FOPDT response: y0 + sum of k*du*(1 - exp(-(t - t_j - h)/T)) for t > t_j + h."""
    y, prev = Y0, 0.0
    t = t_ns * 1e-9
    for ts, v in steps:
        du, prev = v - prev, v
        s = t - ts * 1e-9 - H
        if du != 0.0 and s > 0.0:
            y += K * du * (1.0 - math.exp(-s / TAU))
    return y


def stamp(t_ns):
    ns = EPOCH_NS + t_ns
    return {"sec": ns // 10**9, "nanosec": ns % 10**9}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--noise", type=float, default=0.004, help="speed noise std [rad/s]")
    ap.add_argument("--chunk-size", type=int, default=64 * 1024)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument(
        "--short-every",
        type=int,
        default=0,
        help="every Nth joint state carries one velocity only (0: never)",
    )
    a = ap.parse_args()
    rng = random.Random(a.seed)
    duration_ns = int(a.seconds * 1e9)
    steps = command_steps(duration_ns, rng)
    comp = {
        "zstd": CompressionType.ZSTD,
        "lz4": CompressionType.LZ4,
        "none": CompressionType.NONE,
    }[a.compression]

    events = []  # (log_time_ns, order, topic, message)
    cmd = []
    for t in range(FIRST_CMD_NS, duration_ns, CMD_PERIOD_NS):
        u = level_at(steps, t)
        cmd.append([EPOCH_NS + t, u])
        events.append((EPOCH_NS + t, 0, "/motor_cmd", {"data": u}))
    js = []
    short = 0
    for k, t in enumerate(range(0, duration_ns, OUT_PERIOD_NS)):
        y = speed(steps, t) + rng.gauss(0.0, a.noise)
        vel = [-0.5 * y, y]
        if a.short_every and k % a.short_every == a.short_every - 1:
            vel = vel[:1]
            short += 1
        else:
            js.append([EPOCH_NS + t, EPOCH_NS + t + LATENCY_NS, y])
        msg = {
            "header": {"stamp": stamp(t), "frame_id": "base_link"},
            "name": ["left_wheel", "right_wheel"][: len(vel)],
            "position": [0.01 * k, 0.02 * k][: len(vel)],
            "velocity": vel,
            "effort": [],
        }
        events.append((EPOCH_NS + t + LATENCY_NS, 1, "/joint_states", msg))
        if k % 2 == 0:
            odom = {
                "header": {"stamp": stamp(t), "frame_id": "r1/odom"},
                "child_frame_id": "r1/base_link",
                "pose": {
                    "pose": {
                        "position": {"x": 0.001 * k, "y": 0.0, "z": 0.0},
                        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                    },
                    "covariance": [0.0] * 36,
                },
                "twist": {
                    "twist": {
                        "linear": {"x": WHEEL_RADIUS * y, "y": 0.0, "z": 0.0},
                        "angular": {"x": 0.0, "y": 0.0, "z": 0.25},
                    },
                    "covariance": [1e-4 * i for i in range(36)],
                },
            }
            events.append((EPOCH_NS + t + LATENCY_NS, 2, "/odom", odom))
    events.sort(key=lambda e: (e[0], e[1]))

    with open(a.out, "wb") as f:
        w = Writer(f, chunk_size=a.chunk_size, compression=comp)
        schemas = {
            "/motor_cmd": w.register_msgdef("std_msgs/msg/Float64", FLOAT64),
            "/joint_states": w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF),
            "/odom": w.register_msgdef("nav_msgs/msg/Odometry", ODOMETRY_DEF),
        }
        seq = {}
        for log_ns, _, topic, msg in events:
            seq[topic] = seq.get(topic, 0) + 1
            w.write_message(
                topic, schemas[topic], msg, log_time=log_ns, publish_time=log_ns, sequence=seq[topic]
            )
        w.finish()

    print(
        json.dumps(
            {
                "k": K,
                "h": H,
                "T": TAU,
                "y0": Y0,
                "wheel_radius": WHEEL_RADIUS,
                "latency_s": LATENCY_NS * 1e-9,
                "out_period_s": OUT_PERIOD_NS * 1e-9,
                "noise": a.noise,
                "steps": [[t * 1e-9, v] for t, v in steps],
                "short": short,
                "cmd": cmd,  # [log_ns, value]
                "joint_states": js,  # [stamp_ns, log_ns, velocity[1]] of full messages
            }
        )
    )


if __name__ == "__main__":
    main()
