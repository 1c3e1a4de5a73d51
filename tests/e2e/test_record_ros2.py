"""`capskin run --record FILE.mcap --profile ros2`: a ROS 2 bag, read by rosbags and mcap-ros2-support."""

from __future__ import annotations

import json
import math
import subprocess

from capskin.protocol.codec import decode
from capskin.protocol.messages import Hello
from capskin.ros2 import cdr
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from support.daemon_process import CLI, frame_records


def test_ros2_profile_recording_reads_as_a_ros2_bag(tmp_path):
    rec = tmp_path / "run.mcap"
    r = subprocess.run(
        CLI + ["run", "--scenario", "demo", "--fast", "--seconds", "2", "--jsonl", "--no-status",
               "--record", str(rec), "--profile", "ros2"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    live = frame_records(r.stdout.splitlines())  # the unknown records (no seq) are left out here
    assert len(live) >= 150

    with open(rec, "rb") as f:  # mcap-ros2-support: decodes from the schemas in the file alone
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = [(s, c, m, d) for s, c, m, d in reader.iter_decoded_messages()]
    assert {(s.encoding, c.message_encoding) for s, c, _, _ in decoded} == {("ros2msg", "cdr")}
    frames = [d for _, c, _, d in decoded if c.topic == "/capskin/robot/board0/frame"]
    frames = [f for f in frames if any(s.mode != "unknown" for s in f.sensors)]
    assert [f.seq for f in frames] == [m["seq"] for m in live]
    for f, m in zip(frames, live, strict=True):
        assert abs(f.header.stamp.sec + f.header.stamp.nanosec * 1e-9 - m["timestamp"]) < 1e-6
        for s in f.sensors:
            want = m["sensors"][s.name]
            assert s.contact == want["contact"] and s.degraded == want["degraded"] and s.mode == want["mode"]
            assert math.isclose(s.proximity, want["proximity"], rel_tol=1e-6, abs_tol=1e-7)

    with Reader(rec) as bag:  # rosbags: the rosbag2 reader, types from its own store
        topics = {c.topic: c.msgtype for c in bag.connections}
        assert topics["/capskin/robot/board0/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
        assert topics["/capskin/joints"] == "sensor_msgs/msg/JointState"
        assert topics["/capskin/robot/board0/link1/proximity"] == "std_msgs/msg/Float32"
        device, joints, levels = [], [], []
        for conn, _t, raw in bag.messages():
            m = cdr.deserialize(raw, conn.msgtype)
            if conn.topic == "/capskin/board0/device":
                device.append(decode(bytes(m.cbor)))
            elif conn.topic == "/capskin/joints":
                joints.append(m)
            elif conn.msgtype == "diagnostic_msgs/msg/DiagnosticArray":
                levels += [st.level for st in m.status]
    assert isinstance(device[0], Hello) and len(device) > len(live)  # byte-exact CBOR, hello first
    assert joints and all(len(j.position) == len(j.name) >= 1 for j in joints)
    assert set(levels) <= {0, 1, 2}

    # and capskin replays it as its own recording: the same decisions as live, from the device frames
    # (its unknown records are ROS 2 types only: replay does not make them again)
    r = subprocess.run(CLI + ["replay", str(rec), "--jsonl", "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert [json.loads(x) for x in r.stdout.splitlines()] == live


def test_profile_without_a_recording_is_refused():
    r = subprocess.run(CLI + ["run", "--profile", "ros2"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--profile: needs a recording" in r.stderr
