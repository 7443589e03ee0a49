"""An independent ROS 2-over-Zenoh client for tandem-ros sim-robot.

Built only on eclipse-zenoh and rosbags (CDR and RIHS01 type hashes from ROS 2 Jazzy's
message definitions), none of tandem's code. It connects to the robot, reads the liveliness
graph and parses every token as rmw_zenoh_cpp does, publishes velocity commands (half of
them without an attachment, half with the rmw_zenoh one in the distribution's layout),
decodes nav_msgs/msg/Odometry, /tf and joint_states, parses the odometry's attachments as
rmw_zenoh_cpp does, and checks what they say.
Prints one JSON object; exits 0 when every check passed, 1 otherwise.

Ports (Python, line for line in what they accept) of rmw_zenoh_cpp's parsers:
* `Entity::make`, `split_keyexpr`, `keyexpr_to_qos` and `str_to_size_t` of
  rmw_zenoh_cpp/src/detail/liveliness_utils.cpp (ros2/rmw_zenoh);
* `AttachmentData`'s constructor from bytes of rmw_zenoh_cpp/src/detail/attachment_helpers.cpp:
  the keyed layout of rmw_zenoh_cpp 0.2.0-0.2.3 (each value after its name) and the
  values-only layout of 0.2.4 and later (Jazzy, Kilted, Rolling).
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
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
ODOM = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
JOINTS = "sensor_msgs/msg/JointState"
GID_SIZE = 16  # RMW_GID_STORAGE_SIZE (Jazzy and later)

# --- liveliness_utils.cpp ------------------------------------------------------------------
ADMIN_SPACE = "@ros2_lv"
STR_TO_ENTITY = {"NN": "node", "MP": "publisher", "MS": "subscription", "SS": "service", "SC": "client"}
KEYEXPR_INDEX_MIN = 8  # AdminSpace .. NodeName (9 parts)
KEYEXPR_INDEX_MAX = 12  # .. TopicQoS (13 parts)
# The rmw enums' values as strings (rmw/types.h): what the QoS maps accept.
QOS_HISTORY = {"0", "1", "2", "3"}
QOS_RELIABILITY = {"0", "1", "2", "3", "4"}
QOS_DURABILITY = {"0", "1", "2", "3", "4"}
QOS_LIVELINESS = {"0", "1", "3", "4", "5"}
DEFAULT_DEPTH = 42


def split_keyexpr(keyexpr, delim="/"):
    # std::string::find loop: empty parts are kept, as in the C++.
    return keyexpr.split(delim)


def str_to_size_t(s, default):
    if s == "":
        return default
    # strtoul: digits only here (no sign, no junk after the number).
    if not s.isdigit():
        return None
    return int(s)


def keyexpr_to_qos(keyexpr):
    parts = split_keyexpr(keyexpr, ":")
    if len(parts) < 6:
        return None
    history = split_keyexpr(parts[2], ",")
    deadline = split_keyexpr(parts[3], ",")
    lifespan = split_keyexpr(parts[4], ",")
    liveliness = split_keyexpr(parts[5], ",")
    if len(history) < 2 or len(deadline) < 2 or len(lifespan) < 2 or len(liveliness) < 3:
        return None
    for value, allowed in [
        (history[0], QOS_HISTORY),
        (parts[0], QOS_RELIABILITY),
        (parts[1], QOS_DURABILITY),
        (liveliness[0], QOS_LIVELINESS),
    ]:
        if value != "" and value not in allowed:
            return None  # str_to_qos_*.at() throws
    depth = str_to_size_t(history[1], DEFAULT_DEPTH)
    nums = [str_to_size_t(x, 0) for x in deadline[:2] + lifespan[:2] + liveliness[1:3]]
    if depth is None or any(n is None for n in nums):
        return None
    return {"reliability": parts[0], "durability": parts[1], "history": history[0], "depth": depth}


def demangle(s):
    return s.replace("%", "/")


def entity_make(keyexpr):
    """Entity::make: None where rmw_zenoh_cpp logs an error and returns nullptr."""
    parts = split_keyexpr(keyexpr)
    if len(parts) < KEYEXPR_INDEX_MIN + 1:
        return None
    if any(p == "" for p in parts):
        return None
    if parts[0] != ADMIN_SPACE:
        return None
    kind = STR_TO_ENTITY.get(parts[5])
    if kind is None:
        return None
    if not parts[1].isdigit():
        return None  # std::stoul throws
    e = {
        "domain": int(parts[1]),
        "zid": parts[2],
        "nid": parts[3],
        "id": parts[4],
        "kind": kind,
        "enclave": demangle(parts[6]),
        "namespace": demangle(parts[7]),
        "node": demangle(parts[8]),
    }
    if kind != "node":
        if len(parts) < KEYEXPR_INDEX_MAX + 1:
            return None
        qos = keyexpr_to_qos(parts[12])
        if qos is None:
            return None
        e.update(
            topic=demangle(parts[9]), type=demangle(parts[10]), type_hash=demangle(parts[11]), qos=qos
        )
    return e


# --- attachment_helpers.cpp ----------------------------------------------------------------
class Cursor:
    def __init__(self, b):
        self.b = b
        self.pos = 0

    def leb128(self):
        v, shift = 0, 0
        while True:
            if self.pos >= len(self.b) or shift > 63:
                raise ValueError("truncated length")
            byte = self.b[self.pos]
            self.pos += 1
            v |= (byte & 0x7F) << shift
            shift += 7
            if byte & 0x80 == 0:
                return v

    def take(self, n):
        if self.pos + n > len(self.b):
            raise ValueError("truncated")
        out = self.b[self.pos : self.pos + n]
        self.pos += n
        return out

    def string(self):  # ze_deserializer_deserialize_string
        return self.take(self.leb128()).decode("utf-8")

    def int64(self):  # ze_deserializer_deserialize_int64
        return struct.unpack("<q", self.take(8))[0]

    def slice(self):  # ze_deserializer_deserialize_slice
        return self.take(self.leb128())


def parse_attachment(b, keyed):
    """AttachmentData(bytes): raises where rmw_zenoh_cpp throws."""
    c = Cursor(bytes(b))
    if keyed and c.string() != "sequence_number":
        raise ValueError("sequence_number is not found in the attachment.")
    seq = c.int64()
    if keyed and c.string() != "source_timestamp":
        raise ValueError("source_timestamp is not found in the attachment")
    ts = c.int64()
    if keyed and c.string() != "source_gid":
        raise ValueError("Invalid attachment: the key source_gid is not found")
    gid = c.slice()
    if len(gid) != GID_SIZE:
        raise ValueError("The length of source_gid mismatched.")
    return seq, ts, gid


def zstr(s):
    b = s.encode()
    return bytes([len(b)]) + b


def make_attachment(seq, gid, keyed):
    ts = time.time_ns()
    if keyed:
        return (
            zstr("sequence_number") + struct.pack("<q", seq) + zstr("source_timestamp")
            + struct.pack("<q", ts) + zstr("source_gid") + bytes([GID_SIZE]) + gid
        )
    return struct.pack("<qq", seq, ts) + bytes([GID_SIZE]) + gid


# --- the client -----------------------------------------------------------------------------
def dds_name(t):
    pkg, kind, name = t.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def type_hash(t, distro):
    return "TypeHashNotSupported" if distro == "humble" else TS.hash_rihs01(t)


def key(domain, topic, t, distro):
    return f"{domain}/{topic.lstrip('/')}/{dds_name(t)}/{type_hash(t, distro)}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--name", default="r1")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--v", type=float, default=0.2)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--distro", default="jazzy")
    ap.add_argument("--cmd-type", default="twist_stamped", choices=["twist", "twist_stamped"])
    a = ap.parse_args()
    keyed = a.distro == "jazzy-0.2.3"
    cmd_t = TWIST if a.cmd_type == "twist" else TWIST_STAMPED

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    session = zenoh.open(conf)

    odoms, tfs, joints, errors = [], [], [], []
    lock = threading.Lock()

    def on(store, t):
        def cb(sample):
            try:
                m = TS.deserialize_cdr(bytes(sample.payload.to_bytes()), t)
                att = sample.attachment
                with lock:
                    store.append((time.monotonic(), m, None if att is None else bytes(att.to_bytes())))
            except Exception as e:  # noqa: BLE001 - any decoding failure is a failed check
                with lock:
                    errors.append(f"{t} does not decode: {e}")

        return cb

    subs = [
        session.declare_subscriber(key(a.domain, f"/{a.name}/odom", ODOM, a.distro), on(odoms, ODOM)),
        session.declare_subscriber(key(a.domain, "/tf", TF, a.distro), on(tfs, TF)),
        session.declare_subscriber(key(a.domain, f"/{a.name}/joint_states", JOINTS, a.distro), on(joints, JOINTS)),
    ]
    pub = session.declare_publisher(key(a.domain, f"/{a.name}/cmd_vel", cmd_t, a.distro))

    # Wait (bounded) for the first odometry.
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        with lock:
            if odoms:
                break
        time.sleep(0.05)
    with lock:
        first = odoms[0][1] if odoms else None

    tokens = []
    for reply in session.liveliness().get(f"@ros2_lv/{a.domain}/**", timeout=3.0):
        if reply.ok is not None:
            tokens.append(str(reply.ok.key_expr))
    entities = [entity_make(t) for t in tokens]

    V3 = TS.types["geometry_msgs/msg/Vector3"]
    tw = TS.types[TWIST](linear=V3(a.v, 0.0, 0.0), angular=V3(0.0, 0.0, a.w))
    if cmd_t == TWIST:
        cmd = tw
    else:
        Header = TS.types["std_msgs/msg/Header"]
        Time = TS.types["builtin_interfaces/msg/Time"]
        now = time.time()
        cmd = TS.types[TWIST_STAMPED](
            header=Header(stamp=Time(sec=int(now), nanosec=int((now % 1) * 1e9)), frame_id="base_link"),
            twist=tw,
        )
    payload = bytes(TS.serialize_cdr(cmd, cmd_t))
    gid = bytes(range(16))
    t_start = time.monotonic()
    seq = 0
    while time.monotonic() - t_start < a.seconds:
        seq += 1
        if seq % 2:
            pub.put(payload)
        else:
            pub.put(payload, attachment=make_attachment(seq, gid, keyed))
        time.sleep(0.05)
    t_end = time.monotonic()
    time.sleep(0.2)
    with lock:
        got, got_tf, got_js, errs = list(odoms), list(tfs), list(joints), list(errors)
    for s in subs:
        s.undeclare()
    session.close()

    checks = {}
    checks["odometry received"] = len(got) > 20
    if first is not None:
        p = first.pose.pose.position
        checks["odometry starts at (0, 0, 0) in the robot's own frame"] = abs(p.x) < 1e-6 and abs(p.y) < 1e-6
    late = [m for (t, m, _) in got if t > t_end - 0.5 and t <= t_end]
    last = late[-1] if late else (got[-1][1] if got else None)
    if last is not None:
        checks["frame_id"] = last.header.frame_id == f"{a.name}/odom"
        checks["child_frame_id"] = last.child_frame_id == f"{a.name}/base_link"
        tw = last.twist.twist
        checks["twist follows the command"] = abs(tw.linear.x - a.v) < 0.01 and abs(tw.angular.z - a.w) < 0.02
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
    parsed = []
    bad_atts = []
    for x in atts:
        try:
            parsed.append(parse_attachment(x, keyed))
        except ValueError as e:
            bad_atts.append(str(e))
    checks[f"odometry attachments parse as rmw_zenoh_cpp ({'keyed' if keyed else 'values'} layout)"] = (
        bool(atts) and not bad_atts
    )
    if len(parsed) >= 2:
        checks["sequence numbers increase"] = parsed[-1][0] > parsed[0][0]
        checks["source timestamps are now"] = abs(parsed[-1][1] - time.time_ns()) < 60e9
    checks["every liveliness token parses as Entity::make does"] = bool(tokens) and all(
        e is not None for e in entities
    )
    want = [
        ("node", None, None),
        ("publisher", f"/{a.name}/odom", ODOM),
        ("publisher", "/tf", TF),
        ("publisher", f"/{a.name}/joint_states", JOINTS),
        ("subscription", f"/{a.name}/cmd_vel", cmd_t),
    ]
    robot = [e for e in entities if e is not None and e["node"] == f"sim_{a.name}"]
    for kind, topic, t in want:
        ok = any(
            e["kind"] == kind
            and (topic is None or (e["topic"] == topic and e["type"] == dds_name(t) and e["type_hash"] == type_hash(t, a.distro)))
            and (kind == "node" or e["qos"]["depth"] == 10)
            for e in robot
        )
        checks[f"graph has {kind} {topic or ''} [{t or ''}]"] = ok
    if got_tf:
        tr = got_tf[-1][1].transforms
        checks["/tf: odom -> base_link"] = (
            len(tr) == 1 and tr[0].header.frame_id == f"{a.name}/odom" and tr[0].child_frame_id == f"{a.name}/base_link"
        )
    else:
        checks["/tf: odom -> base_link"] = False
    if got_js:
        js = got_js[-1][1]
        checks["joint_states: two wheel joints turning"] = (
            list(js.name) == ["right_wheel_joint", "left_wheel_joint"] and len(js.position) == 2 and abs(js.velocity[0]) > 1.0
        )
    else:
        checks["joint_states: two wheel joints turning"] = False
    checks["no decoding errors"] = not errs
    checks = {k: bool(v) for k, v in checks.items()}  # numpy booleans are not JSON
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
                "bad_attachments": bad_atts[:3],
                "last_twist": None if last is None else [float(last.twist.twist.linear.x), float(last.twist.twist.angular.z)],
            }
        )
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
