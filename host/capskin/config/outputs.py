"""[outputs.*], the [zenoh] session and [bag] replay: each field declared once (see fields)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from capskin.config.fields import Custom, Table, setting
from capskin.config.render import COMMENT_COLUMN, Tables, example_line

ZENOH_MODES = ("peer", "client")
# rmw_zenoh: <domain>/<topic>/<type name>/<type hash>; bridge: zenoh-bridge-ros2dds, the plain topic
ZENOH_LAYOUTS = ("rmw_zenoh", "bridge")
UDP_ENCODINGS = ("json", "cbor")
BAG_CAP_UNITS = ("counts", "pf")
BAG_JOINT_KINDS = ("joint_state", "tf")


@dataclass(frozen=True)
class ZenohConfig:
    """One Zenoh session per daemon, shared by the joint source and the output.

    Loopback unless configured: listen on an ephemeral 127.0.0.1 port, connect to a router on
    127.0.0.1:7447 (as rmw_zenoh does), no multicast scouting. `config_file` is Zenoh's own JSON5
    configuration (TLS, access control), used whole: the other session keys may not be given then.
    """

    mode: str = setting("peer", "peer | client", choices=ZENOH_MODES, dump_if=lambda z: not z.config_file)
    listen: tuple[str, ...] = setting(
        ("tcp/127.0.0.1:0",),
        "an ephemeral port on loopback",
        check="endpoints",
        dump_if=lambda z: not z.config_file,
    )
    connect: tuple[str, ...] = setting(
        ("tcp/127.0.0.1:7447",),
        "a zenohd router on this PC (rmw_zenoh's default); retried",
        check="endpoints",
        dump_if=lambda z: not z.config_file,
    )
    multicast_scouting: bool = setting(False, dump_if=lambda z: not z.config_file)
    config_file: str = setting(
        "",
        "Zenoh's own configuration (TLS, access control), used whole instead",
        example="zenoh.json5",
        commented=True,
        dump_if=lambda z: bool(z.config_file),
    )
    layout: str = setting(
        "rmw_zenoh",
        "rmw_zenoh: <domain>/<topic>/<type>/<hash> | bridge: zenoh-bridge-ros2dds",
        choices=ZENOH_LAYOUTS,
    )
    domain: int = setting(0, "ROS_DOMAIN_ID (rmw_zenoh layout)", lo=0, hi=232)

    TOML_DOC: ClassVar[str] = (
        'The Zenoh session (joints.source = "zenoh", [outputs.zenoh]). Loopback unless configured.'
    )


@dataclass(frozen=True)
class OutputsZenohConfig:
    """capskin/<robot>/<board>/{decisions,device,link} for `capskin watch`"""

    enabled: bool = setting(False)
    # capskin/<robot>/<board>/...: one name per arm on a shared network
    robot: str = setting("robot", "one name per arm on a shared Zenoh network", check="name")
    # also standard ROS 2 types (DiagnosticArray, Float32, Bool) and capskin_msgs
    ros2: bool = setting(True, "also ROS 2 topics (DiagnosticArray, Float32, Bool, capskin_msgs/SkinFrame)")
    # the per-sensor Float32/Bool topics (2 messages per sensor and frame)
    per_sensor: bool = setting(
        True, "the per-sensor Float32/Bool topics (40 % of the ROS 2 cost at 64 sensors)"
    )

    TOML_DOC: ClassVar[str] = __doc__ or ""


class _Axis(Custom):
    """tf_axis: a non-zero [x, y, z], kept as a unit vector."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        axis = t.get(key, list, list(default))
        if (
            len(axis) != 3
            or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in axis
            )
            or math.hypot(*axis) < 1e-9
        ):
            raise t.fail(key, f"{axis!r} is not a non-zero [x, y, z]")
        norm = math.hypot(*axis)
        return (axis[0] / norm, axis[1] / norm, axis[2] / norm)

    def dump(self, value: Any, path: str) -> Tables:
        return [(None, {"tf_axis": list(value)})]

    def example(self, default: Any, path: str) -> Tables:
        doc = "tf: each joint is its frame's rotation about this axis"
        return [(None, [example_line("tf_axis", list(default), doc)])]


class _Frames(Custom):
    """[bag.tf_frames]: joint name = "child_frame_id", joints from joints.names."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        ft = t.table(key)
        frames = []
        for jn in ft.data:
            if jn not in ctx["joint_names"]:
                raise ft.fail(jn, "is not one of joints.names")
            frames.append((jn, ft.get(jn, str, "")))
        ft.done()
        return tuple(frames)

    def dump(self, value: Any, path: str) -> Tables:
        return [(f"[{path}.tf_frames]", dict(value))]

    def example(self, default: Any, path: str) -> Tables:
        header = f"[{path}.tf_frames]"
        first = header.ljust(COMMENT_COLUMN - 1) + ' # tf: joint name = "child_frame_id"'
        return [(header, [first, '# j1 = "link1"'])]


@dataclass(frozen=True)
class BagConfig:
    """`capskin replay` of ROS 1 / ROS 2 bags: which topics hold the capacitances and the joints.

    The capacitance topic is a std_msgs *MultiArray (or any message with a `data` sequence), one
    value per configured sensor in config order, raw FDC2214 counts (converted with each sensor's
    tank constants) or pF, times `capacitance_scale`. Joints: sensor_msgs/JointState (matched by
    name, [joints.map]) or tf2_msgs/TFMessage (each joint the rotation of a child frame about
    `tf_axis`). Times are the bag's record times.
    """

    capacitance_topic: str = setting(
        "", 'e.g. "/skin/raw": a *MultiArray, one value per sensor in config order', check="topic_or_empty"
    )
    capacitance_unit: str = setting(
        "pf", "pf | counts (raw FDC2214 counts, converted with the tank constants)", choices=BAG_CAP_UNITS
    )
    capacitance_scale: float = setting(1.0, "value * scale first (e.g. 0.001 for fF)", lo=-1e9, hi=1e9)
    joint_topic: str = setting(
        "", 'e.g. "/joint_states" (sensor_msgs/JointState) or "/tf"', check="topic_or_empty"
    )
    joint_kind: str = setting(
        "joint_state",
        "joint_state (names through [joints.map]) | tf (tf2_msgs/TFMessage)",
        choices=BAG_JOINT_KINDS,
    )
    tf_axis: tuple[float, float, float] = setting((0.0, 0.0, 1.0), custom=_Axis())
    tf_frames: tuple[tuple[str, str], ...] = setting((), custom=_Frames())

    TOML_DOC: ClassVar[str] = (
        "`capskin replay` of ROS 1 (.bag) and ROS 2 (directory, .mcap, .db3) bags recorded by others."
    )


@dataclass(frozen=True)
class RecordConfig:
    path: str = setting("", 'FILE.mcap to record to ("" = off; --record overrides)')
    flush_s: float = setting(
        1.0,
        "longest time data sits in memory; after kill -9 the file is\nreadable up to the last flush",
        lo=0.01,
        hi=600.0,
    )
    chunk_kb: int = setting(256, "MCAP chunk size before compression", lo=1, hi=65536)
    rotate_mb: float = setting(0.0, "start a new file after this size (0 = never)", lo=0.0, hi=1e6)
    rotate_s: float = setting(0.0, "start a new file after this time (0 = never)", lo=0.0, hi=1e7)


@dataclass(frozen=True)
class OutputsConfig:
    record: RecordConfig = setting(RecordConfig())
    foxglove: bool = setting(False, key="foxglove.enabled")
    foxglove_host: str = setting("127.0.0.1", key="foxglove.host", check="host")
    foxglove_port: int = setting(8765, key="foxglove.port", lo=0, hi=65535)
    udp: bool = setting(False, key="udp.enabled")
    udp_host: str = setting("127.0.0.1", key="udp.host", check="host")
    udp_port: int = setting(9870, key="udp.port", lo=1, hi=65535)
    udp_encoding: str = setting("json", "json | cbor", key="udp.encoding", choices=UDP_ENCODINGS)
    jsonl: bool = setting(False, key="jsonl.enabled")
    status: bool = setting(True, "live status line on stderr (frames/s, drops, CRC errors, states)")
    zenoh: OutputsZenohConfig = setting(OutputsZenohConfig())

    TOML_TABLES: ClassVar[dict[str, str]] = {
        "foxglove": "Foxglove / Lichtblick: open connection ws://127.0.0.1:8765",
        "udp": (
            'PlotJuggler UDP server: port 9870, protocol json or cbor,\n"use field as timestamp" = timestamp'
        ),
        "jsonl": "one JSON object per frame on stdout",
    }
