"""`capskin replay` of ROS 1 and ROS 2 bags: the same decisions as the CSV of the same samples."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from capskin.cli import main
from capskin.protocol import ChannelConfig
from capskin.protocol.units import counts_to_pf, pf_to_counts
from capskin.record.bag_reader import twist_angle_rad
from hypothesis import given
from hypothesis import strategies as st
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

CONFIG = """
[[boards]]
name = "board0"
port = "/dev/null"
[[boards.sensors]]
name = "s0"
channel = 0
[[boards.sensors]]
name = "s1"
channel = 1
[joints]
source = "none"
names = ["j1", "j2"]
max_age_s = 0.1
[joints.map.j1]
from = "shoulder"
[joints.map.j2]
from = "elbow"
[bag]
capacitance_topic = "/skin/cap"
joint_topic = "{joint_topic}"
capacitance_unit = "{unit}"
joint_kind = "{kind}"
[bag.tf_frames]
j1 = "link1"
j2 = "link2"
"""
CH = ChannelConfig("s", 18000, 33000, 40_000_000, 2)  # the config's default tank constants
T0_NS = 1_765_000_000 * 10**9


def samples(n: int = 1500):
    """100 Hz: the arm sweeps, a hand comes near s0 while it is still (t 8..11 s)."""
    for i in range(n):
        t_ns = T0_NS + i * 10_000_000
        t = i * 0.01
        q = [0.4 * math.sin(0.3 * t) if t < 6 else 0.4 * math.sin(1.8), 0.2 * math.cos(0.2 * t)]
        c = [20.0 + (1.5 if 8 < t < 11 else 0.0) + 0.01 * math.sin(q[0]), 21.0 + 0.02 * q[1]]
        yield t_ns, c, q


def write_csv(path, rows):
    lines = ["t,cap_s0,cap_s1,joint_j1,joint_j2"]
    lines += [",".join(repr(x) for x in (t_ns * 1e-9, *c, *q)) for t_ns, c, q in rows]
    path.write_text("\n".join(lines) + "\n")


def quat(ts, angle: float):
    """A rotation by `angle` about z."""
    h = angle / 2
    return ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(h), w=math.cos(h))


def stamp(ts, t_ns: int):
    return ts.types["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def replay(capsys, path, cfg) -> tuple[int, list[dict], str]:
    rc = main(["replay", str(path), "--config", str(cfg), "--jsonl", "--no-progress"])
    out = capsys.readouterr()
    return rc, [json.loads(x) for x in out.out.splitlines()], out.err


def config(tmp_path, unit="pf", kind="joint_state", joint_topic="/joint_states"):
    p = tmp_path / f"{unit}-{kind}.toml"
    p.write_text(CONFIG.format(unit=unit, kind=kind, joint_topic=joint_topic))
    return p


def test_ros2_mcap_bag_with_joint_states_replays_as_its_csv(tmp_path, capsys):
    ts = get_typestore(Stores.ROS2_JAZZY)
    rows = list(samples())
    bag = tmp_path / "ros2bag"
    with Writer2(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cap = w.add_connection("/skin/cap", "std_msgs/msg/Float64MultiArray", typestore=ts)
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        other = w.add_connection("/rosout_like", "std_msgs/msg/String", typestore=ts)
        layout = ts.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        for k, (t_ns, c, q) in enumerate(rows):
            hdr = ts.types["std_msgs/msg/Header"](
                stamp=ts.types["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                frame_id="",
            )
            m = ts.types["sensor_msgs/msg/JointState"](
                header=hdr, name=["elbow", "wrist", "shoulder"], position=np.array([q[1], 9.0, q[0]]),
                velocity=np.zeros(0), effort=np.zeros(0),
            )  # fmt: skip
            w.write(js, t_ns, ts.serialize_cdr(m, "sensor_msgs/msg/JointState"))
            data = np.array(c if k != 700 else c + [1.0])  # one message with a value too many
            arr = ts.types["std_msgs/msg/Float64MultiArray"](layout=layout, data=data)
            w.write(cap, t_ns, ts.serialize_cdr(arr, "std_msgs/msg/Float64MultiArray"))
            if k % 100 == 0:
                w.write(
                    other,
                    t_ns,
                    ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"),
                )
    csv = tmp_path / "same.csv"
    write_csv(csv, [r for k, r in enumerate(rows) if k != 700])
    cfg = config(tmp_path)
    rc_csv, want, _ = replay(capsys, csv, cfg)
    mcap = next(bag.glob("*.mcap"))
    for path in (bag, mcap):  # the bag directory, and its .mcap alone
        rc, got, err = replay(capsys, path, cfg)
        assert rc == rc_csv == 0, err
        assert got == want and len(got) == len(rows) - 1
        assert "capacitance_count 1" in err  # the bad message counted and named
    assert any(s["contact"] or s["proximity"] > 0 for m in got for s in m["sensors"].values())


def test_ros1_bag_with_counts_and_tf_replays_as_its_csv(tmp_path, capsys):
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    vec3, transform = ts.types["geometry_msgs/msg/Vector3"], ts.types["geometry_msgs/msg/Transform"]
    rows = list(samples(1200))
    bag = tmp_path / "run.bag"
    csv_rows = []
    with Writer1(bag) as w:
        cap = w.add_connection("/skin/cap", "std_msgs/msg/UInt32MultiArray", typestore=ts)
        tf = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
        layout = ts.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        for t_ns, c, q in rows:
            hdr = ts.types["std_msgs/msg/Header"](seq=0, stamp=stamp(ts, t_ns), frame_id="base")
            tfs = [
                ts.types["geometry_msgs/msg/TransformStamped"](
                    header=hdr, child_frame_id=frame,
                    transform=transform(translation=vec3(x=0.0, y=0.0, z=0.0), rotation=quat(ts, a)),
                )
                for frame, a in (("link1", q[0]), ("link2", q[1]), ("tool", 1.0))
            ]  # fmt: skip
            w.write(
                tf, t_ns, ts.serialize_ros1(ts.types["tf2_msgs/msg/TFMessage"](transforms=tfs), tf.msgtype)
            )
            counts = np.array([pf_to_counts(x, CH) for x in c], dtype=np.uint32)
            arr = ts.types["std_msgs/msg/UInt32MultiArray"](layout=layout, data=counts)
            w.write(cap, t_ns, ts.serialize_ros1(arr, cap.msgtype))
            rot = [twist_angle_rad(quat(ts, a), (0.0, 0.0, 1.0)) for a in q]
            csv_rows.append((t_ns, [counts_to_pf(int(x), CH) for x in counts], rot))
            assert all(abs(r - a) < 1e-12 for r, a in zip(rot, q, strict=True))
    csv = tmp_path / "same.csv"
    write_csv(csv, csv_rows)
    cfg = config(tmp_path, unit="counts", kind="tf", joint_topic="/tf")
    _, want, _ = replay(capsys, csv, cfg)
    rc, got, err = replay(capsys, bag, cfg)
    assert rc == 0, err
    assert got == want and len(got) == len(rows)


def test_a_bag_without_the_topics_names_the_ones_it_has(tmp_path, capsys):
    ts = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "other"
    with Writer2(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/camera/info", "std_msgs/msg/String", typestore=ts)
        w.write(c, T0_NS, ts.serialize_cdr(ts.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
    rc, got, err = replay(capsys, bag, config(tmp_path))
    assert rc == 2 and not got
    assert "no capacitance topic '/skin/cap'; no joint topic '/joint_states'" in err
    assert "the bag has: /camera/info [std_msgs/msg/String]" in err
    rc = main(["replay", str(bag), "--jsonl", "--no-progress"])  # no [bag] at all
    assert rc == 2 and "[bag] capacitance_topic is not set" in capsys.readouterr().err


@given(
    st.floats(-math.pi + 1e-6, math.pi),
    st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda a: math.hypot(*a) > 0.1),
)
def test_twist_angle_recovers_a_rotation_about_the_axis(angle, axis):
    n = math.hypot(*axis)
    a = [x / n for x in axis]
    s = math.sin(angle / 2)

    class Q:
        x, y, z, w = a[0] * s, a[1] * s, a[2] * s, math.cos(angle / 2)

    got = twist_angle_rad(Q, a)
    assert -math.pi < got <= math.pi and abs(got - angle) < 1e-9


@pytest.mark.parametrize("bad", [b"not a bag", b""])
def test_a_file_that_is_not_a_bag_is_an_error(tmp_path, capsys, bad):
    p = tmp_path / "x.bag"
    p.write_bytes(bad)
    rc = main(["replay", str(p), "--config", str(config(tmp_path)), "--no-progress"])
    assert rc == 2 and "not a readable ROS bag" in capsys.readouterr().err
