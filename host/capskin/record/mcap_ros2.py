"""MCAP as a ROS 2 bag (`--profile ros2`): `ros2msg` schemas, `cdr` messages, the rosbag2 layout.

`ros2 bag info/play` and Foxglove read it as a ROS 2 recording. The same Recorder (flush interval,
rotation, clean close) with every channel in a ROS 2 type:
- decisions: the topics of `capskin.ros2.messages` (DiagnosticArray, Float32, Bool, SkinFrame);
- `/capskin/joints`: sensor_msgs/msg/JointState (the model's joints, as fed to it);
- `/capskin/<board>/device`: capskin_msgs/msg/DeviceFrame (the CBOR payload byte-exact);
- `/capskin/<board>/link`: std_msgs/msg/String holding the link event's JSON.
`from_ros2` turns the last three back into capskin's payloads, so `capskin replay` and `--play`
read such a file as they read a capskin-profile one (the decisions are made again).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from capskin.record import schemas
from capskin.record.mcap_writer import Recorder
from capskin.ros2 import cdr
from capskin.ros2.messages import ros_messages

JOINT_STATE = "sensor_msgs/msg/JointState"
DEVICE_FRAME = "capskin_msgs/msg/DeviceFrame"
STRING = "std_msgs/msg/String"


class Ros2Recorder(Recorder):
    profile = "ros2"

    def __init__(self, path: str | Path, *args: Any, **kwargs: Any) -> None:
        self._types: dict[str, str] = {}  # topic -> ROS 2 type, known before its channel is made
        super().__init__(path, *args, **kwargs)

    def _channel(self, topic: str) -> int:
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        assert self._writer is not None
        ros_type = self._types[topic]
        sid = self._writer.register_schema(ros_type, "ros2msg", cdr.msgdef(ros_type).encode())
        cid = self._writer.register_channel(topic, "cdr", sid)
        self._channels[topic] = cid
        self._seq[cid] = 0
        return cid

    def write_ros(
        self, topic: str, ros_type: str, msg: Any, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        self._types[topic] = ros_type
        self.write_bytes(topic, cdr.serialize(msg, ros_type), log_time_ns, publish_time_ns)

    def keep_ros(self, topic: str, ros_type: str, msg: Any, log_time_ns: int) -> None:
        """As `Recorder.keep`: repeated at the start of every rotated part."""
        self._types[topic] = ros_type
        self.keep(topic, cdr.serialize(msg, ros_type), log_time_ns)


class Ros2RecorderSink:
    """The daemon's outputs as ROS 2 messages into a Ros2Recorder."""

    def __init__(self, recorder: Ros2Recorder, robot: str, joint_names: list[str] | tuple[str, ...]) -> None:
        self.recorder, self.robot, self.joint_names = recorder, robot, list(joint_names)

    def send(self, topic: str, msg: dict[str, Any] | bytes, log_time_ns: int, publish_time_ns: int) -> None:
        r = self.recorder
        if isinstance(msg, bytes):
            board = topic.split("/")[2]
            r.write_ros(
                topic, DEVICE_FRAME, _device_frame(board, msg, log_time_ns), log_time_ns, publish_time_ns
            )
        elif topic == schemas.DECISIONS_TOPIC:
            for ros_topic, ros_type, m in ros_messages(msg, self.robot):
                r.write_ros(ros_topic, ros_type, m, log_time_ns)
        elif topic == schemas.JOINTS_TOPIC:
            r.write_ros(topic, JOINT_STATE, _joint_state(msg, self.joint_names), log_time_ns)
        else:
            data = json.dumps(msg, separators=(",", ":"))
            r.write_ros(topic, STRING, cdr.types()[STRING](data=data), log_time_ns)

    def keep(self, topic: str, data: bytes, log_time_ns: int) -> None:
        board = topic.split("/")[2]
        self.recorder._types[topic] = DEVICE_FRAME
        self.recorder.keep(
            topic, cdr.serialize(_device_frame(board, data, log_time_ns), DEVICE_FRAME), log_time_ns
        )

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.recorder.metadata(name, data)

    def close(self) -> None:
        self.recorder.close()


def _header(t_s: float, frame_id: str) -> Any:
    return cdr.types()["std_msgs/msg/Header"](stamp=cdr.stamp(t_s), frame_id=frame_id)


def _device_frame(board: str, payload: bytes, log_time_ns: int) -> Any:
    return cdr.types()[DEVICE_FRAME](
        header=_header(log_time_ns * 1e-9, board), cbor=np.frombuffer(payload, dtype=np.uint8)
    )


def _joint_state(msg: dict[str, Any], names: list[str]) -> Any:
    angles = msg["angles_rad"]
    return cdr.types()[JOINT_STATE](
        header=_header(msg["timestamp"], ""),
        name=names,
        position=np.asarray([angles[n] for n in names], dtype=np.float64),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )


def from_ros2(topic: str, ros_type: str, data: bytes) -> tuple[str, bytes] | None:
    """(encoding, capskin payload) of one recorded CDR message, None for the decision topics."""
    if ros_type == DEVICE_FRAME:
        return "cbor", bytes(cdr.deserialize(data, DEVICE_FRAME).cbor)
    if ros_type == JOINT_STATE and topic == schemas.JOINTS_TOPIC:
        m = cdr.deserialize(data, JOINT_STATE)
        t_s = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        msg = {"timestamp": t_s, "angles_rad": dict(zip(m.name, m.position.tolist(), strict=True))}
        return "json", json.dumps(msg, separators=(",", ":")).encode()
    if ros_type == STRING and topic.endswith("/link"):
        return "json", cdr.deserialize(data, STRING).data.encode()
    return None
