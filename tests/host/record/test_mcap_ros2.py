"""Ros2Recorder: every rotated part is a ROS 2 bag of its own, the hello repeated first in each."""

from __future__ import annotations

from capskin.record import schemas
from capskin.record.mcap_ros2 import Ros2Recorder, Ros2RecorderSink
from capskin.ros2 import cdr
from rosbags.rosbag2 import Reader


def test_rotated_parts_each_start_with_the_kept_hello(tmp_path):
    now = [0.0]
    rec = Ros2Recorder(tmp_path / "run.mcap", flush_s=0.1, rotate_s=1.0, clock=lambda: now[0])
    sink = Ros2RecorderSink(rec, "arm", ["j1"])
    device = schemas.DEVICE_TOPIC.format(board="b0")
    sink.keep(device, b"\xa2\x00\x01\x01\x00", 1)  # bytes are carried as they are, whatever they hold
    for i in range(30):
        now[0] = i * 0.1
        t_ns = 10**9 + i * 10**8
        sink.send(device, bytes([i]), t_ns, t_ns)
        d = {"timestamp": t_ns * 1e-9, "board": "b0", "seq": i, "sensors": {"s0": {"proximity": 0.5}}}
        sink.send(schemas.DECISIONS_TOPIC, d, t_ns, t_ns)
        sink.send(schemas.JOINTS_TOPIC, {"timestamp": t_ns * 1e-9, "angles_rad": {"j1": 0.1 * i}}, t_ns, t_ns)
    sink.close()
    assert len(rec.parts) >= 3
    seqs = []
    for part in rec.parts:
        with Reader(part) as bag:
            msgs = [(c.topic, cdr.deserialize(raw, c.msgtype)) for c, _, raw in bag.messages()]
        first_device = next(m for t, m in msgs if t == device)
        assert bytes(first_device.cbor) == b"\xa2\x00\x01\x01\x00"
        seqs += [m.seq for t, m in msgs if t == "/capskin/arm/b0/frame"]
    assert seqs == list(range(30))  # nothing lost or doubled across the parts
