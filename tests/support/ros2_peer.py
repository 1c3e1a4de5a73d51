"""Stand-alone Zenoh peers for the e2e tests, run as their own processes (peer mode, no scouting).

`publish`: sensor_msgs/msg/JointState the rmw_zenoh way (or the bridge's plain key), good samples
with stamps on the host clock until `--good-s` or `--stop-file` exists (and until SIGTERM
unless `--total-s` is set), and bad ones among them
(`--bad`): a malformed CDR, a wrong type hash, names that do not match, NaN positions; after that
only bad ones, so the daemon's joints must go stale. Bad messages carry POISON_RAD, so a test
sees if one was ever used.

`subscribe`: decodes everything under `capskin/**` (JSON; device CBOR as its length) and the ROS 2
topics (CDR via rosbags), one JSON line per message: {"key", "kind", ...}.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time

import zenoh
from capskin.ros2 import attachment, cdr, keys

POISON_RAD = 2.5  # never a good sample's angle (those stay within +-0.5 rad)
JOINT_STATE = "sensor_msgs/msg/JointState"


def session(listen: list[str], connect: list[str]) -> zenoh.Session:
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("listen/endpoints", json.dumps(listen))
    c.insert_json5("connect/endpoints", json.dumps(connect))
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def joint_state(t_s: float, names: list[str], positions: list[float]) -> bytes:
    t = cdr.types()
    header = t["std_msgs/msg/Header"](stamp=cdr.stamp(t_s), frame_id="")
    import numpy as np

    msg = t[JOINT_STATE](
        header=header,
        name=names,
        position=np.asarray(positions, dtype=np.float64),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
    return cdr.serialize(msg, JOINT_STATE)


def publish(a: argparse.Namespace) -> int:
    s = session(a.listen, a.connect)
    good_hash = cdr.type_hash(JOINT_STATE)
    key = keys.topic_key(a.layout, 0, a.topic, JOINT_STATE, good_hash)
    wrong = keys.topic_key(a.layout, 0, a.topic, JOINT_STATE, "RIHS01_" + "0" * 64)
    names = ["joint_a", "joint_b"]  # the daemon maps j1 <- joint_a, j2 <- joint_b
    print("ready", flush=True)
    t0, i = time.time(), 0
    while True:
        now = time.time()
        if a.total_s > 0 and now - t0 > a.total_s:
            break
        good = now - t0 < a.good_s and not (a.stop_file and os.path.exists(a.stop_file))
        q = [0.5 * math.sin(0.5 * (now - t0)), 0.25]
        if good:
            s.put(key, joint_state(now, names, q))
        if a.bad and i % 5 == 0:
            s.put(key, b"\x00\x01\x00\x00\x07")  # malformed CDR
            if a.layout == "rmw_zenoh":
                s.put(wrong, joint_state(now, names, [POISON_RAD, POISON_RAD]))
            s.put(key, joint_state(now, ["elbow", "wrist"], [POISON_RAD, POISON_RAD]))
            s.put(key, joint_state(now, names, [math.nan, POISON_RAD]))
        i += 1
        time.sleep(0.01)
    s.close()
    return 0


def subscribe(a: argparse.Namespace) -> int:
    s = session(a.listen, a.connect)

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        data = sample.payload.to_bytes()
        out: dict = {"key": key}
        ros_type = ros_type_of(key)
        if ros_type is not None:
            out.update(kind="ros", type=ros_type, msg=plain(cdr.deserialize(data, ros_type)))
            att = sample.attachment
            got = attachment.decode(att.to_bytes()) if att is not None else None
            out["attachment"] = None if got is None else [got[0], got[1], got[2].hex()]
        elif key.endswith("/device"):
            out.update(kind="device", n_bytes=len(data))
        elif key.startswith("capskin/"):
            out.update(kind="json", msg=json.loads(data))
        else:
            return
        sink.write(json.dumps(out) + "\n")
        sink.flush()

    def ros_type_of(key: str) -> str | None:
        chunks = key.split("/")
        if a.layout == "bridge":
            return BRIDGE_LEAF.get(chunks[-1])
        by_dds = {keys.dds_type_name(t): t for t in BRIDGE_LEAF.values()}
        return by_dds.get(chunks[-2]) if len(chunks) >= 2 else None

    sink = open(a.out, "a", encoding="utf-8") if a.out else sys.stdout  # noqa: SIM115 - lives as long
    subs = [s.declare_subscriber(k, on_sample) for k in a.key]
    print("ready", flush=True)
    try:
        if a.total_s > 0:
            time.sleep(a.total_s)
        else:
            signal.pause()
    finally:
        for sub in subs:
            sub.undeclare()
        s.close()
    return 0


# the ROS 2 topics' last name -> type (the bridge layout has no type in its keys)
BRIDGE_LEAF = {
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "frame": "capskin_msgs/msg/SkinFrame",
    "proximity": "std_msgs/msg/Float32",
    "contact": "std_msgs/msg/Bool",
}


def plain(m):
    """A rosbags message as JSON-able data."""
    if hasattr(m, "__dataclass_fields__"):
        return {k: plain(getattr(m, k)) for k in m.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(m, (list, tuple)):
        return [plain(x) for x in m]
    if hasattr(m, "tolist"):
        return m.tolist()
    if isinstance(m, float) and not math.isfinite(m):
        return None
    return m


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=["publish", "subscribe"])
    p.add_argument("--listen", action="append", default=[])
    p.add_argument("--connect", action="append", default=[])
    p.add_argument("--layout", default="rmw_zenoh")
    p.add_argument("--topic", default="/joint_states")
    p.add_argument("--key", action="append", default=[])
    p.add_argument("--good-s", type=float, default=1e9)
    p.add_argument("--total-s", type=float, default=0.0, help="0: until SIGTERM (a test never races a timer)")
    p.add_argument("--bad", action="store_true")
    p.add_argument("--stop-file", default="", help="publish: good samples only while this file is absent")
    p.add_argument("--out", default="", help="subscribe: JSON lines to this file (default stdout)")
    a = p.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))  # so the subscriber's finally closes its session
    return publish(a) if a.mode == "publish" else subscribe(a)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
