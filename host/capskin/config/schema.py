"""The daemon's TOML configuration: typed dataclasses, each field declared once (`setting`: key,
range, check, example line), and a validator that names file, field, problem.

Every key is checked (type, range, unknown keys are typos and rejected), so a bad file fails at
start-up with one clear line instead of half-way through a run. `dumps_config` and
`capskin config --example` walk the same declarations (config/dump.py, config/example.py).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from capskin.config.fields import (
    COMMENT_COLUMN,
    NAME_RE,
    ConfigError,
    Custom,
    Table,
    doc_lines,
    example_items,
    example_line,
    example_tables,
    finite_pair,
    plain_items,
    read,
    setting,
    tables_of,
    unique,
)
from capskin.protocol.keys import PARAMS, TANK

__all__ = ["NAME_RE", "ConfigError"]

LOG_LEVELS = ("debug", "info", "warning", "error")
JOINT_SOURCES = ("none", "board", "udp", "file", "sim", "zenoh")
ZENOH_MODES = ("peer", "client")
# rmw_zenoh: <domain>/<topic>/<type name>/<type hash>; bridge: zenoh-bridge-ros2dds, the plain topic
ZENOH_LAYOUTS = ("rmw_zenoh", "bridge")
# sensor_msgs/msg/JointState as rmw_zenoh names it on Jazzy and later (rosbags hash_rihs01, tested)
JOINT_STATE_RIHS01 = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
UDP_ENCODINGS = ("json", "cbor")
CHANNELS_PER_CHIP = 4  # FDC2214; a board's channels are its chips' channels in order
MAX_CHIPS = 16  # firmware board_config.py: buses 0..7, two I2C addresses (0x2A, 0x2B) each
# Board run-time parameters the host may send with set_params (CONTRACTS.md), with the ranges the
# firmware accepts (both from protocol/keys.toml [param]), so a value the board would nack is
# refused at --check instead.
PARAM_RANGES: dict[str, tuple[int, int]] = {name: (p.low, p.high) for name, p in PARAMS.items()}
# [boards.params] keys --example sets (the rest it lists commented out), all at the table's defaults
EXAMPLE_PARAMS = ("n", "alpha_ff", "max_offset_ff", "touch_offset_ff", "period_us", "freeze")
PARAM_DOCS = {
    "n": "standstill window",
    "alpha_ff": "standstill std threshold",
    "max_offset_ff": "c_max = base + this",
    "touch_offset_ff": "c_touch = base + this",
    "period_us": "sample period",
    "freeze": "hold reference updates in proximity/contact",
    "debounce": "contact needs at least this many conversions above touch",
    "debounce_us": "contact must persist this long (the host's contact too)",
    "hysteresis_ff": "contact clears below touch - this (the host's contact too)",
}
BOARD_CLOCKS = ("host", "device")
BAG_CAP_UNITS = ("counts", "pf")
BAG_JOINT_KINDS = ("joint_state", "tf")


def _tank(name: str, doc: str, **kw: Any) -> Any:
    spec = TANK[name]
    return setting(spec.default, f"{doc}, {spec.unit}" if spec.unit else doc, lo=spec.low, hi=spec.high, **kw)


class _Channel(Custom):
    """A sensor's channel: required, 0 .. 4 * chips - 1 of its board."""

    def read(self, t, key, default, values, ctx):
        value = t.get(key, int, t.require(key))
        chips = ctx["chips"]
        top = CHANNELS_PER_CHIP * chips - 1
        if not 0 <= value <= top:
            problem = (
                f"{value!r} is out of range [0, {top}] ({ctx['board']}.chips = {chips}, 4 channels each)"
            )
            raise t.fail(key, problem)
        return value

    def dump(self, value, path):
        return [(None, {"channel": value})]

    def example(self, default, path):
        return [(None, ["channel = 0"])]


@dataclass(frozen=True)
class SensorConfig:
    """One electrode on one FDC2214 channel, with its tank constants (checked against `hello`)."""

    name: str = setting(check="name", required=True)
    channel: int = setting(custom=_Channel())
    l_nh: int = _tank("l_nh", "tank inductance")
    c_tank_ff: int = _tank("c_tank_ff", "tank capacitor")
    f_ref_hz: int = _tank("f_ref_hz", "reference clock after the divider")
    fin_sel: int = _tank("fin_sel", "2 for single-ended electrodes, 1 for differential")

    TOML_DOC: ClassVar[str] = (
        "One [[boards.sensors]] per electrode: name (required, unique over all boards), the board's\n"
        "channel (required, 0 .. 4 * chips - 1: chip 0 has 0..3, chip 1 has 4..7, ...) and the tank\n"
        "constants. A sensor on a channel the board's hello lacks refuses the board (exit 3). The board\n"
        "reports its own constants in hello; a mismatch is logged. CSV replay uses these to turn pF into\n"
        "counts. A two-chip board (8 electrodes) sets chips = 2 and adds sensors up to channel = 7."
    )


class _Params(Custom):
    """[boards.params]: run-time parameters by name, in the ranges the board accepts."""

    def read(self, t, key, default, values, ctx):
        pt = t.table(key)
        params = {k: pt.integer(k, 0, *PARAM_RANGES[k]) for k in pt.data if k in PARAM_RANGES}
        pt.done()
        _check_hysteresis(pt, params)
        return params

    def dump(self, value, path):
        return [(f"[{path}.params]", dict(value))]

    def example(self, default, path):
        lines = []
        for name, spec in PARAMS.items():
            doc = ", ".join(x for x in (PARAM_DOCS.get(name, ""), spec.unit) if x)
            lines.append(example_line(name, spec.default, doc, commented=name not in EXAMPLE_PARAMS))
        header = f"[{path}.params]"
        doc = (
            "Run-time parameters sent with set_params after the handshake (units as named; defaults and\n"
            "ranges: protocol/keys.toml [param], CONTRACTS.md). Leave a key out to keep the board's own\n"
            "value."
        )
        return [(header, doc_lines(doc) + [header] + lines)]


class _Sensors(Custom):
    """[[boards.sensors]]: at least one, channels and names unique."""

    def read(self, t, key, default, values, ctx):
        sub = {**ctx, "chips": values["chips"], "board": t.where}
        sensors = tuple(read(st, SensorConfig, sub) for st in t.tables(key))
        if not sensors:
            raise t.fail(key, "a board needs at least one [[boards.sensors]]")
        unique(t, key, [s.channel for s in sensors], "channel")
        return sensors

    def dump(self, value, path):
        return [(f"[[{path}.sensors]]", plain_items(s)) for s in value]

    def example(self, default, path):
        first = example_items(SensorConfig, {"name": "s0"})
        header = f"[[{path}.sensors]]"
        rest = [[header, f'name = "s{i}"', f"channel = {i}"] for i in range(1, 4)]
        return [(header, doc_lines(SensorConfig.TOML_DOC) + [header] + first)] + [(header, r) for r in rest]


@dataclass(frozen=True)
class BoardConfig:
    """One [[boards]] table per board (a skin may span several links). Each has its own sensors."""

    name: str = setting(
        check="name", default_from=lambda values, ctx: f"board{ctx['index']}", example="board0"
    )
    # "" or "sim" = simulated board; else a path or a serial_for_url URL
    port: str = setting(
        "",
        "a device path (/dev/ttyACM0), or any pyserial URL\n(socket://127.0.0.1:5000, loop://). "
        'Empty or "sim" = the simulated\nboard (real firmware on MicroPython). "linux:/dev/i2c-1" (or\n'
        '"linux:/etc/capskin/capskin_board.json") = the firmware run in\nthis process on a Linux board.',
    )
    baudrate: int = setting(115200, "ignored by USB CDC, used by real UARTs", lo=300, hi=12_000_000)
    reconnect_s: float = setting(1.0, "wait between reconnect attempts after an unplug", lo=0.01, hi=3600.0)
    handshake_timeout_s: float = setting(3.0, "hello must arrive within this", lo=0.05, hi=120.0)
    params: dict[str, int] = setting(
        {}, custom=_Params()
    )  # run-time parameters sent with set_params after the handshake
    sensors: tuple[SensorConfig, ...] = setting((), custom=_Sensors())
    # FDC2214s on the board: sensor channels 0 .. 4 * chips - 1 (hello has the truth)
    chips: int = setting(
        1,
        "FDC2214 chips on the board (1..16; firmware board file `chips`):\nits channels are the chips' "
        "channels in order, 4 per chip",
        lo=1,
        hi=MAX_CHIPS,
    )
    # "host": device time mapped onto host time (a real board, joints from the robot by host time);
    # "device": the board's own time from its first frame (the simulated board, which in --fast runs
    # ahead of the wall clock); default "device" for port "" / "sim", else "host"
    clock: str = setting(
        "host",
        "\"host\" maps the board's time onto this PC's (a real\n"
        'board; joints from the robot by host time), "device" takes the\n'
        "board's own time from its first frame (the simulated board,\n"
        "which in --fast runs ahead of the wall clock). Default:\n"
        '"device" for the simulated board, else "host".',
        choices=BOARD_CLOCKS,
        default_from=lambda values, ctx: "device" if values["port"] in ("", "sim") else "host",
        commented=True,
    )

    TOML_DOC: ClassVar[str] = __doc__ or ""


class _Boards(Custom):
    def read(self, t, key, default, values, ctx):
        boards = tuple(read(bt, BoardConfig, {"index": i}) for i, bt in enumerate(t.tables(key)))
        unique(t, key, [b.name for b in boards], "board name")
        unique(t, key, [s.name for b in boards for s in b.sensors], "sensor name")
        return boards

    def dump(self, value, path):
        out = []
        for b in value:
            tables = tables_of(b, "boards")
            out += [("[[boards]]", tables[0][1])] + tables[1:]
        return out

    def example(self, default, path):
        tables = example_tables(BoardConfig, "boards", {"name": "board0"})
        lines = ["[[boards]]" if x == "[boards]" else x for x in tables[0][1]]
        return [("[[boards]]", lines)] + tables[1:]


@dataclass(frozen=True)
class JointMap:
    """Model joint `name` = scale * source field `source` + offset_rad."""

    name: str
    source: str = setting(key="from", doc="the source's field name (default: the joint's name)")
    scale: float = setting(1.0, lo=-1e6, hi=1e6)
    offset_rad: float = setting(0.0, lo=-100.0, hi=100.0)


class _Mapping(Custom):
    """[joints.map.<joint>]: one table per mapped joint, named by one of joints.names."""

    def read(self, t, key, default, values, ctx):
        mt = t.table(key)
        mapping = []
        for jn in mt.data:
            if jn not in values["names"]:
                raise mt.fail(jn, "is not one of joints.names")
            jt = mt.table(jn)
            mapping.append(read(jt, JointMap, ctx, name=jn, source=jt.get("from", str, jn)))
        mt.done()
        return tuple(mapping)

    def dump(self, value, path):
        return [(f"[{path}.map.{m.name}]", plain_items(m)) for m in value]

    def example(self, default, path):
        doc = doc_lines(
            "Optional mapping from the source's field names: model joint = scale * field + offset_rad."
        )
        header = f"[{path}.map.j1]"
        return [(header, doc + [header] + example_items(JointMap, {"source": "j1"}))]


class _Ranges(Custom):
    """range_rad: [lo, hi] per joint in names order (empty: -pi..pi for every joint)."""

    def read(self, t, key, default, values, ctx):
        raw = t.get(key, list, [])
        names = values["names"]
        if raw and len(raw) != len(names):
            raise t.fail(key, f"{len(raw)} ranges for {len(names)} joints (one [lo, hi] per joints.names)")
        for i, r in enumerate(raw):
            if not finite_pair(r):
                raise t.fail(f"{key}[{i}]", f"{r!r} is not [lo, hi] with finite lo < hi (radians)")
        return tuple((float(r[0]), float(r[1])) for r in raw)

    def dump(self, value, path):
        return [(None, {"range_rad": [list(r) for r in value]})] if value else []

    def example(self, default, path):
        doc = (
            "[lo, hi] per joint: the arm's working range (the pose polynomial is\nscaled to it; default "
            "-pi..pi). Measured: a 2-joint sweep of +-0.5 rad\nfits far better with it (README), but more "
            'poses read as "learning".'
        )
        return [(None, [example_line("range_rad", [[-2.9, 2.9], [-2.6, 2.6]], doc, commented=True)])]


@dataclass(frozen=True)
class JointsZenohConfig:
    """`[joints] source = "zenoh"`: a sensor_msgs/msg/JointState topic (layout and domain: [zenoh])."""

    topic: str = setting("/joint_states", check="topic")
    # rmw_zenoh layout: another hash is a different type, refused
    type_hash: str = setting(JOINT_STATE_RIHS01, "JointState (Jazzy+)")

    TOML_DOC: ClassVar[str] = 'For source = "zenoh": joints matched by name (JointState.name, [joints.map])'


@dataclass(frozen=True)
class JointsConfig:
    source: str = setting(
        "none",
        "none | board (angles in the board's frames) | udp (robot\n"
        "controller sends JSON or CBOR datagrams, see\n"
        "examples/udp_joint_sender.py) | file (CSV: t, joint_<name>) |\n"
        "sim (simulated arm) | zenoh (ROS 2 sensor_msgs/msg/JointState\n"
        "through rmw_zenoh or zenoh-bridge-ros2dds, see [zenoh])",
        choices=JOINT_SOURCES,
    )
    names: tuple[str, ...] = setting((), "the model's joints, in order", check="names", example=["j1", "j2"])
    max_age_s: float = setting(
        0.1, "joints older than this (or missing) pause the model, outputs degraded", lo=0.001, hi=60.0
    )
    udp_host: str = setting("127.0.0.1", "where the UDP joint listener binds", check="host")
    udp_port: int = setting(9871, lo=1, hi=65535)
    file: str = setting("", 'CSV file when source = "file"')
    mapping: tuple[JointMap, ...] = setting((), custom=_Mapping(), key="map")
    # (lo, hi) per joint in names order: the pose basis is scaled to these (the arm's working range
    # gives the polynomial its full order; empty = -pi..pi for every joint, capskin.model.basis)
    range_rad: tuple[tuple[float, float], ...] = setting((), custom=_Ranges())
    zenoh: JointsZenohConfig = setting(JointsZenohConfig())

    TOML_DOC: ClassVar[str] = "Joint angles for the pose model."

    def toml_check(self, t: Table) -> None:
        """Rules across [joints] keys (fields.read calls it before refusing unknown keys)."""
        if self.source == "file" and not self.file:
            raise t.fail("file", 'is required when source = "file"')
        if self.source in ("zenoh", "board") and not self.names:
            how = " (matched by name, see [joints.map])" if self.source == "zenoh" else ""
            raise t.fail("names", f'is required when source = "{self.source}"{how}')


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

    def read(self, t, key, default, values, ctx):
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

    def dump(self, value, path):
        return [(None, {"tf_axis": list(value)})]

    def example(self, default, path):
        doc = "tf: each joint is its frame's rotation about this axis"
        return [(None, [example_line("tf_axis", list(default), doc)])]


class _Frames(Custom):
    """[bag.tf_frames]: joint name = "child_frame_id", joints from joints.names."""

    def read(self, t, key, default, values, ctx):
        ft = t.table(key)
        frames = []
        for jn in ft.data:
            if jn not in ctx["joint_names"]:
                raise ft.fail(jn, "is not one of joints.names")
            frames.append((jn, ft.get(jn, str, "")))
        ft.done()
        return tuple(frames)

    def dump(self, value, path):
        return [(f"[{path}.tf_frames]", dict(value))]

    def example(self, default, path):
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


class _Model(Custom):
    """[model]: host thresholds for the pose model / fusion, checked by capskin.model's validation."""

    def read(self, t, key, default, values, ctx):
        from capskin.model.config import configs_from_mapping

        mt = t.table(key)
        out: dict[str, float] = {k: mt.get(k, (int, float, bool), 0.0) for k in mt.data}
        try:
            configs_from_mapping(out)
        except ValueError as exc:
            text = str(exc)
            field_name, _, problem = text.partition(": ")
            raise mt.fail(field_name.removeprefix("model."), problem or text) from None
        return out

    def dump(self, value, path):
        return [("[model]", dict(value))]

    def example(self, default, path):
        doc = (
            "Host thresholds for the pose model and fusion (numbers, passed by name to capskin.model).\n"
            "Contact debounce/hysteresis follow the board's parameters in force unless set here."
        )
        spike = (
            "reported proximity = min of the last N samples (1 = off): a one-\nconversion spike is no "
            "alarm; also without joints (device path)"
        )
        lines = [
            "# "
            + example_line("gamma_s", 7.5, "arbitration score in seconds (paper: 50 samples at 0.15 s); the"),
            "# " + example_line("epsilon_s", 1.5, "board's period_us converts them to samples"),
            "# " + example_line("prox_debounce", 2, spike),
        ]
        return [("[model]", doc_lines(doc) + ["[model]"] + lines)]


@dataclass(frozen=True)
class Config:
    source: str  # where it was read from (not a key of the file)
    log_level: str = setting("info", "debug | info | warning | error", choices=LOG_LEVELS)
    boards: tuple[BoardConfig, ...] = setting((), custom=_Boards())
    joints: JointsConfig = setting(JointsConfig())
    outputs: OutputsConfig = setting(OutputsConfig())
    model: dict[str, float] = setting({}, custom=_Model())
    zenoh: ZenohConfig = setting(ZenohConfig())
    bag: BagConfig = setting(BagConfig())

    def sensor_names(self) -> list[str]:
        return [s.name for b in self.boards for s in b.sensors]


def _check_hysteresis(pt: Table, params: dict[str, int]) -> None:
    """The board nacks hysteresis_ff >= touch_offset_ff (standstill.set_params): say so at --check."""
    touch = params.get("touch_offset_ff", PARAMS["touch_offset_ff"].default)
    hysteresis = params.get("hysteresis_ff", PARAMS["hysteresis_ff"].default)
    if hysteresis >= touch:
        where = "hysteresis_ff" if "hysteresis_ff" in params else "touch_offset_ff"
        raise pt.fail(
            where, f"hysteresis_ff {hysteresis} must be below touch_offset_ff {touch} (the board refuses it)"
        )


def _check_zenoh(t: Table) -> None:
    """config_file is Zenoh's own file, used whole: no session keys beside it."""
    zt = t.data.get("zenoh")
    if isinstance(zt, dict) and zt.get("config_file"):
        session_keys = {"mode", "listen", "connect", "multicast_scouting"} & set(zt)
        if session_keys:
            key = sorted(session_keys)[0]
            raise t.fail(f"zenoh.{key}", "not allowed with config_file (the Zenoh file is used whole)")


def _joint_names(data: dict[str, Any]) -> tuple[str, ...]:
    """joints.names as written, for [bag.tf_frames] (joints checks them itself)."""
    joints = data.get("joints", {})
    names = joints.get("names", []) if isinstance(joints, dict) else []
    return tuple(n for n in names if isinstance(n, str)) if isinstance(names, list) else ()


def parse_config(data: dict[str, Any], source: str = "<config>") -> Config:
    """Validate a parsed TOML document; raises ConfigError naming source, field and problem."""
    top = Table(data, "", source)
    _check_zenoh(top)
    cfg = read(top, Config, {"joint_names": _joint_names(data)}, source=source)
    _check_basis_size(top, cfg)
    return cfg


MAX_BASIS_TERMS = 2000  # pose-model terms per sensor: its Gram matrix is terms^2 doubles (32 MB here)


def _check_basis_size(top: Table, cfg: Config) -> None:
    """degree and the number of joints together size every sensor's fit: refuse what cannot fit."""
    import math

    n_joints = len(cfg.joints.names)
    degree = int(cfg.model.get("degree", 4))
    if n_joints and math.comb(n_joints + degree, degree) > MAX_BASIS_TERMS:
        from capskin.model.basis import exponents

        inter = cfg.model.get("max_interaction")
        n = len(exponents(n_joints, degree, None if inter is None else int(inter)))
        if n > MAX_BASIS_TERMS:
            raise ConfigError(
                top.source,
                "model.degree",
                f"{degree} with {n_joints} joints gives {n} terms per sensor (at most {MAX_BASIS_TERMS})",
            )


def require_boards(cfg: Config) -> Config:
    """cfg if it has a board to run; an empty file is a mistake, never "ok, nothing to do"."""
    if not cfg.boards:
        problem = "no [[boards]]: nothing to run (see `capskin config --example`)"
        raise ConfigError(cfg.source, "boards", problem)
    return cfg


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(p), "", f"cannot read: {exc.strerror or exc}") from exc
    return loads_config(text, str(p))


def loads_config(text: str, source: str = "<config>") -> Config:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", f"not valid TOML: {exc}") from exc
    except RecursionError:  # tomllib recurses per nesting level (a 100,000-deep array)
        raise ConfigError(source, "", "not valid TOML: nested too deeply") from None
    return parse_config(data, source)


def default_config(source: str = "<default>") -> Config:
    """The built-in configuration: one simulated board (4 channels), no joints, status only."""
    from capskin.config.example import EXAMPLE_TOML

    return loads_config(EXAMPLE_TOML, source)
