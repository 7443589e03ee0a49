"""An independent ROS 2-over-Zenoh client for tandem-ros sim-robot.

Built only on eclipse-zenoh and rosbags (CDR and RIHS01 type hashes from ROS 2 Jazzy's
message definitions), none of tandem's code. It connects to the robot, checks its liveliness
tokens, publishes geometry_msgs/msg/Twist commands (half of them without an attachment,
half with the rmw_zenoh one), decodes nav_msgs/msg/Odometry and checks what it says.
Prints one JSON object; exits 0 when every check passed, 1 otherwise.
"""

import argparse
import json
import math
import struct
import sys
import threading
import time

import zenoh
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)
TWIST = "geometry_msgs/msg/Twist"
ODOM = "nav_msgs/msg/Odometry"


def dds_name(t):
    pkg, kind, name = t.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def key(domain, topic, t):
    return f"{domain}/{topic.lstrip('/')}/{dds_name(t)}/{TS.hash_rihs01(t)}"


def attachment(seq, gid):
    # rmw_zenoh (Jazzy): i64 sequence number, i64 source timestamp (ns), then the 16-byte
    # GID as a zenoh-ext sequence (LEB128 length 0x10, then the bytes).
    return struct.pack("<qq", seq, time.time_ns()) + bytes([16]) + gid


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--name", default="r1")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--v", type=float, default=0.2)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--seconds", type=float, default=4.0)
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    session = zenoh.open(conf)

    odoms = []
    errors = []
    lock = threading.Lock()

    def on_odom(sample):
        try:
            m = TS.deserialize_cdr(bytes(sample.payload.to_bytes()), ODOM)
            att = sample.attachment
            with lock:
                odoms.append((time.monotonic(), m, None if att is None else bytes(att.to_bytes())))
        except Exception as e:  # noqa: BLE001 - any decoding failure is a failed check
            with lock:
                errors.append(f"odometry does not decode: {e}")

    odom_key = key(a.domain, f"/{a.name}/odom", ODOM)
    cmd_key = key(a.domain, f"/{a.name}/cmd_vel", TWIST)
    sub = session.declare_subscriber(odom_key, on_odom)
    pub = session.declare_publisher(cmd_key)

    # Wait (bounded) for the first odometry.
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        with lock:
            if odoms:
                break
        time.sleep(0.05)

    tokens = []
    for reply in session.liveliness().get(f"@ros2_lv/{a.domain}/**", timeout=3.0):
        if reply.ok is not None:
            tokens.append(str(reply.ok.key_expr))

    V3 = TS.types["geometry_msgs/msg/Vector3"]
    T = TS.types[TWIST]
    cmd = T(linear=V3(a.v, 0.0, 0.0), angular=V3(0.0, 0.0, a.w))
    payload = bytes(TS.serialize_cdr(cmd, TWIST))
    gid = bytes(range(16))
    t_start = time.monotonic()
    seq = 0
    while time.monotonic() - t_start < a.seconds:
        seq += 1
        if seq % 2:
            pub.put(payload)
        else:
            pub.put(payload, attachment=attachment(seq, gid))
        time.sleep(0.05)
    t_end = time.monotonic()
    time.sleep(0.2)
    with lock:
        got = list(odoms)
        errs = list(errors)
    sub.undeclare()
    session.close()

    checks = {}
    checks["odometry received"] = len(got) > 20
    late = [m for (t, m, _) in got if t > t_end - 0.5 and t <= t_end]
    last = late[-1] if late else (got[-1][1] if got else None)
    if last is not None:
        checks["frame_id"] = last.header.frame_id == f"{a.name}/odom"
        checks["child_frame_id"] = last.child_frame_id == f"{a.name}/base_link"
        tw = last.twist.twist
        checks["twist follows the command"] = (
            abs(tw.linear.x - a.v) < 0.01 and abs(tw.angular.z - a.w) < 0.02
        )
        q = last.pose.pose.orientation
        checks["unit quaternion"] = abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1) < 1e-9
        cov = list(last.pose.covariance)
        checks["covariance symmetric, variances >= 0"] = all(
            cov[6 * i + j] == cov[6 * j + i] for i in range(6) for j in range(6)
        ) and all(cov[7 * i] >= 0 for i in range(6))
        checks["finite"] = all(
            math.isfinite(v)
            for v in [last.pose.pose.position.x, last.pose.pose.position.y, tw.linear.x, tw.angular.z]
        )
    atts = [att for (_, _, att) in got if att is not None]
    checks["odometry attachment is rmw_zenoh's (33 bytes, gid length 16)"] = bool(atts) and all(
        len(x) == 33 and x[16] == 16 for x in atts
    )
    if len(atts) >= 2:
        s0 = struct.unpack("<q", atts[0][:8])[0]
        s1 = struct.unpack("<q", atts[-1][:8])[0]
        checks["sequence numbers increase"] = s1 > s0
    want = [
        f"/NN/%/%/{a.name}",
        f"/MP/%/%/{a.name}/%{a.name}%odom/{dds_name(ODOM)}/{TS.hash_rihs01(ODOM)}/",
        f"/MS/%/%/{a.name}/%{a.name}%cmd_vel/{dds_name(TWIST)}/{TS.hash_rihs01(TWIST)}/",
    ]
    for w in want:
        checks[f"liveliness token *{w}*"] = any(w in t for t in tokens)
    checks["no decoding errors"] = not errs
    ok = all(checks.values())
    print(
        json.dumps(
            {
                "ok": ok,
                "checks": checks,
                "odometry": len(got),
                "commands": seq,
                "tokens": tokens,
                "errors": errs[:3],
                "last_twist": None if last is None else [last.twist.twist.linear.x, last.twist.twist.angular.z],
            }
        )
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
