"""The daemon's TOML configuration: typed dataclasses and a validator that names file, field, problem.

Every key is checked (type, range, unknown keys are typos and rejected), so a bad file fails at
start-up with one clear line instead of half-way through a run.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from capskin.protocol.keys import PARAMS, TANK

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,31}$")
LOG_LEVELS = ("debug", "info", "warning", "error")
JOINT_SOURCES = ("none", "board", "udp", "file", "sim", "zenoh")
ZENOH_MODES = ("peer", "client")
# rmw_zenoh: <domain>/<topic>/<type name>/<type hash>; bridge: zenoh-bridge-ros2dds, the plain topic
ZENOH_LAYOUTS = ("rmw_zenoh", "bridge")
ENDPOINT_RE = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")
TOPIC_RE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")
# sensor_msgs/msg/JointState as rmw_zenoh names it on Jazzy and later (rosbags hash_rihs01, tested)
JOINT_STATE_RIHS01 = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
UDP_ENCODINGS = ("json", "cbor")
CHANNELS_PER_CHIP = 4  # FDC2214; a board's channels are its chips' channels in order
MAX_CHIPS = 16  # firmware board_config.py: buses 0..7, two I2C addresses (0x2A, 0x2B) each
# Board run-time parameters the host may send with set_params (CONTRACTS.md), with the ranges the
# firmware accepts (both from protocol/keys.toml [param]), so a value the board would nack is
# refused at --check instead.
PARAM_RANGES: dict[str, tuple[int, int]] = {name: (p.low, p.high) for name, p in PARAMS.items()}


class ConfigError(ValueError):
    """A configuration problem: `str()` is one line naming file, field and problem."""

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where}: {problem}" if where else f"{source}: {problem}")


@dataclass(frozen=True)
class SensorConfig:
    """One electrode on one FDC2214 channel, with its tank constants (checked against `hello`)."""

    name: str
    channel: int
    l_nh: int = TANK["l_nh"].default
    c_tank_ff: int = TANK["c_tank_ff"].default
    f_ref_hz: int = TANK["f_ref_hz"].default
    fin_sel: int = TANK["fin_sel"].default


BOARD_CLOCKS = ("host", "device")


@dataclass(frozen=True)
class BoardConfig:
    name: str
    port: str  # "" or "sim" = simulated board; else a path or a serial_for_url URL
    baudrate: int = 115200
    reconnect_s: float = 1.0
    handshake_timeout_s: float = 3.0
    params: dict[str, int] = field(default_factory=dict)
    sensors: tuple[SensorConfig, ...] = ()
    chips: int = 1  # FDC2214s on the board: sensor channels 0 .. 4 * chips - 1 (hello has the truth)
    # "host": device time mapped onto host time (a real board, joints from the robot by host time);
    # "device": the board's own time from its first frame (the simulated board, which in --fast runs
    # ahead of the wall clock); default "device" for port "" / "sim", else "host"
    clock: str = "host"


@dataclass(frozen=True)
class JointMap:
    """Model joint `name` = scale * source field `source` + offset_rad."""

    name: str
    source: str
    scale: float = 1.0
    offset_rad: float = 0.0


@dataclass(frozen=True)
class JointsZenohConfig:
    """`[joints] source = "zenoh"`: a sensor_msgs/msg/JointState topic (layout and domain: [zenoh])."""

    topic: str = "/joint_states"
    type_hash: str = JOINT_STATE_RIHS01  # rmw_zenoh layout: another hash is a different type, refused


@dataclass(frozen=True)
class JointsConfig:
    source: str = "none"
    names: tuple[str, ...] = ()
    max_age_s: float = 0.1
    udp_host: str = "127.0.0.1"
    udp_port: int = 9871
    file: str = ""
    mapping: tuple[JointMap, ...] = ()
    # (lo, hi) per joint in names order: the pose basis is scaled to these (the arm's working range
    # gives the polynomial its full order; empty = -pi..pi for every joint, capskin.model.basis)
    range_rad: tuple[tuple[float, float], ...] = ()
    zenoh: JointsZenohConfig = JointsZenohConfig()


@dataclass(frozen=True)
class ZenohConfig:
    """One Zenoh session per daemon, shared by the joint source and the output.

    Loopback unless configured: listen on an ephemeral 127.0.0.1 port, connect to a router on
    127.0.0.1:7447 (as rmw_zenoh does), no multicast scouting. `config_file` is Zenoh's own JSON5
    configuration (TLS, access control), used whole: the other session keys may not be given then.
    """

    mode: str = "peer"
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    connect: tuple[str, ...] = ("tcp/127.0.0.1:7447",)
    multicast_scouting: bool = False
    config_file: str = ""
    layout: str = "rmw_zenoh"
    domain: int = 0  # ROS_DOMAIN_ID (rmw_zenoh layout)


@dataclass(frozen=True)
class OutputsZenohConfig:
    enabled: bool = False
    robot: str = "robot"  # capskin/<robot>/<board>/...: one name per arm on a shared network
    ros2: bool = True  # also standard ROS 2 types (DiagnosticArray, Float32, Bool) and capskin_msgs
    per_sensor: bool = True  # the per-sensor Float32/Bool topics (2 messages per sensor and frame)


BAG_CAP_UNITS = ("counts", "pf")
BAG_JOINT_KINDS = ("joint_state", "tf")


@dataclass(frozen=True)
class BagConfig:
    """`capskin replay` of ROS 1 / ROS 2 bags: which topics hold the capacitances and the joints.

    The capacitance topic is a std_msgs *MultiArray (or any message with a `data` sequence), one
    value per configured sensor in config order, raw FDC2214 counts (converted with each sensor's
    tank constants) or pF, times `capacitance_scale`. Joints: sensor_msgs/JointState (matched by
    name, [joints.map]) or tf2_msgs/TFMessage (each joint the rotation of a child frame about
    `tf_axis`). Times are the bag's record times.
    """

    capacitance_topic: str = ""
    capacitance_unit: str = "pf"
    capacitance_scale: float = 1.0
    joint_topic: str = ""
    joint_kind: str = "joint_state"
    tf_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    tf_frames: tuple[tuple[str, str], ...] = ()  # (joint name, child_frame_id)


@dataclass(frozen=True)
class RecordConfig:
    path: str = ""  # "" = not recording
    flush_s: float = 1.0
    chunk_kb: int = 256
    rotate_mb: float = 0.0  # 0 = never
    rotate_s: float = 0.0


@dataclass(frozen=True)
class OutputsConfig:
    record: RecordConfig = RecordConfig()
    foxglove: bool = False
    foxglove_host: str = "127.0.0.1"
    foxglove_port: int = 8765
    udp: bool = False
    udp_host: str = "127.0.0.1"
    udp_port: int = 9870
    udp_encoding: str = "json"
    jsonl: bool = False
    status: bool = True
    zenoh: OutputsZenohConfig = OutputsZenohConfig()


@dataclass(frozen=True)
class Config:
    source: str
    log_level: str = "info"
    boards: tuple[BoardConfig, ...] = ()
    joints: JointsConfig = JointsConfig()
    outputs: OutputsConfig = OutputsConfig()
    model: dict[str, float] = field(default_factory=dict)
    zenoh: ZenohConfig = ZenohConfig()
    bag: BagConfig = BagConfig()

    def sensor_names(self) -> list[str]:
        return [s.name for b in self.boards for s in b.sensors]


class _Table:
    """A TOML table being read: typed getters that record which keys were used."""

    def __init__(self, data: dict[str, Any], where: str, source: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(source, where, "expected a table")
        self.data, self.where, self.source, self.used = data, where, source, set()

    def path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def fail(self, key: str, problem: str) -> ConfigError:
        return ConfigError(self.source, self.path(key), problem)

    def get(self, key: str, kind: type | tuple[type, ...], default: Any) -> Any:
        self.used.add(key)
        if key not in self.data:
            return default
        value = self.data[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if isinstance(value, bool) and bool not in kinds:
            raise self.fail(key, f"expected {_kind_name(kinds)}, got a boolean")
        if not isinstance(value, kinds):
            raise self.fail(key, f"expected {_kind_name(kinds)}, got {type(value).__name__} {value!r}")
        return float(value) if float in kinds and isinstance(value, int) and bool not in kinds else value

    def number(self, key: str, default: float, lo: float, hi: float) -> float:
        value = self.get(key, (int, float), default)
        if not lo <= value <= hi:
            raise self.fail(key, f"{value!r} is out of range [{lo}, {hi}]")
        return float(value)

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        value = self.get(key, int, default)
        if not lo <= value <= hi:
            raise self.fail(key, f"{value!r} is out of range [{lo}, {hi}]")
        return value

    def choice(self, key: str, default: str, options: tuple[str, ...]) -> str:
        value = self.get(key, str, default)
        if value not in options:
            raise self.fail(key, f"{value!r} is not one of {', '.join(options)}")
        return value

    def name(self, key: str, default: str | None = None) -> str:
        value = self.get(key, str, default)
        if value is None:
            raise self.fail(key, "is required")
        if not NAME_RE.match(value):
            raise self.fail(key, f"{value!r} is not a name (letters, digits, _; at most 32)")
        return value

    def require(self, key: str) -> Any:
        if key not in self.data:
            raise self.fail(key, "is required")
        return self.data[key]

    def table(self, key: str) -> _Table:
        return _Table(self.get(key, dict, {}), self.path(key), self.source)

    def tables(self, key: str) -> list[_Table]:
        items = self.get(key, list, [])
        return [_Table(item, f"{self.path(key)}[{i}]", self.source) for i, item in enumerate(items)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise self.fail(unknown[0], "unknown key (misspelt?)")


def _kind_name(kinds: tuple[type, ...]) -> str:
    if set(kinds) == {int, float}:
        return "a number"
    names = {int: "an integer", float: "a number", str: "a string", bool: "a boolean", dict: "a table"}
    return " or ".join(names.get(k, "a list" if k is list else k.__name__) for k in kinds)


def _host(t: _Table, key: str, default: str) -> str:
    value = t.get(key, str, default)
    if not value or any(c.isspace() for c in value):
        raise t.fail(key, f"{value!r} is not a host name or address")
    return value


def _channel(t: _Table, chips: int, board: str) -> int:
    value = t.get("channel", int, t.require("channel"))
    top = CHANNELS_PER_CHIP * chips - 1
    if not 0 <= value <= top:
        problem = f"{value!r} is out of range [0, {top}] ({board}.chips = {chips}, 4 channels each)"
        raise t.fail("channel", problem)
    return value


def _sensor(t: _Table, chips: int, board: str) -> SensorConfig:
    s = SensorConfig(
        name=t.name("name"),
        channel=_channel(t, chips, board),
        **{name: t.integer(name, *TANK[name][:3]) for name in TANK},
    )
    t.done()
    return s


def _check_hysteresis(pt: _Table, params: dict[str, int]) -> None:
    """The board nacks hysteresis_ff >= touch_offset_ff (standstill.set_params): say so at --check."""
    touch = params.get("touch_offset_ff", PARAMS["touch_offset_ff"].default)
    hysteresis = params.get("hysteresis_ff", PARAMS["hysteresis_ff"].default)
    if hysteresis >= touch:
        where = "hysteresis_ff" if "hysteresis_ff" in params else "touch_offset_ff"
        raise pt.fail(
            where, f"hysteresis_ff {hysteresis} must be below touch_offset_ff {touch} (the board refuses it)"
        )


def _board(t: _Table, index: int) -> BoardConfig:
    pt = t.table("params")
    params = {k: pt.integer(k, 0, *PARAM_RANGES[k]) for k in pt.data if k in PARAM_RANGES}
    pt.done()
    _check_hysteresis(pt, params)
    chips = t.integer("chips", 1, 1, MAX_CHIPS)
    port = t.get("port", str, "")
    sensors = tuple(_sensor(st, chips, t.where) for st in t.tables("sensors"))
    if not sensors:
        raise t.fail("sensors", "a board needs at least one [[boards.sensors]]")
    _unique(t, "sensors", [s.channel for s in sensors], "channel")
    b = BoardConfig(
        name=t.name("name", f"board{index}"),
        port=port,
        baudrate=t.integer("baudrate", 115200, 300, 12_000_000),
        reconnect_s=t.number("reconnect_s", 1.0, 0.01, 3600.0),
        handshake_timeout_s=t.number("handshake_timeout_s", 3.0, 0.05, 120.0),
        params=params,
        sensors=sensors,
        chips=chips,
        clock=t.choice("clock", "device" if port in ("", "sim") else "host", BOARD_CLOCKS),
    )
    t.done()
    return b


def _unique(t: _Table, key: str, values: list[Any], what: str) -> None:
    seen: set[Any] = set()
    for v in values:
        if v in seen:
            raise t.fail(key, f"{what} {v!r} appears twice")
        seen.add(v)


def _joints(t: _Table) -> JointsConfig:
    names = t.get("names", list, [])
    for i, n in enumerate(names):
        if not isinstance(n, str) or not NAME_RE.match(n):
            raise t.fail(f"names[{i}]", f"{n!r} is not a joint name")
    _unique(t, "names", names, "joint")
    source = t.choice("source", "none", JOINT_SOURCES)
    path = t.get("file", str, "")
    if source == "file" and not path:
        raise t.fail("file", 'is required when source = "file"')
    mt = t.table("map")
    mapping = []
    for jn in mt.data:
        if jn not in names:
            raise mt.fail(jn, "is not one of joints.names")
        jt = mt.table(jn)
        mapping.append(
            JointMap(
                name=jn,
                source=jt.get("from", str, jn),
                scale=jt.number("scale", 1.0, -1e6, 1e6),
                offset_rad=jt.number("offset_rad", 0.0, -100.0, 100.0),
            )
        )
        jt.done()
    mt.done()
    ranges = _joint_ranges(t, names)
    zt = t.table("zenoh")
    topic = zt.get("topic", str, "/joint_states")
    if not TOPIC_RE.match(topic):
        raise zt.fail("topic", f"{topic!r} is not a ROS 2 topic name (/a/b_c)")
    jz = JointsZenohConfig(topic=topic, type_hash=zt.get("type_hash", str, JOINT_STATE_RIHS01))
    zt.done()
    if source == "zenoh" and not names:
        raise t.fail("names", 'is required when source = "zenoh" (matched by name, see [joints.map])')
    j = JointsConfig(
        source=source,
        names=tuple(names),
        max_age_s=t.number("max_age_s", 0.1, 0.001, 60.0),
        udp_host=_host(t, "udp_host", "127.0.0.1"),
        udp_port=t.integer("udp_port", 9871, 1, 65535),
        file=path,
        mapping=tuple(mapping),
        range_rad=ranges,
        zenoh=jz,
    )
    t.done()
    return j


def _joint_ranges(t: _Table, names: list[str]) -> tuple[tuple[float, float], ...]:
    raw = t.get("range_rad", list, [])
    if raw and len(raw) != len(names):
        raise t.fail(
            "range_rad", f"{len(raw)} ranges for {len(names)} joints (one [lo, hi] per joints.names)"
        )
    out = []
    for i, r in enumerate(raw):
        ok = (
            isinstance(r, list)
            and len(r) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in r)
        )
        if not ok or not (math.isfinite(r[0]) and math.isfinite(r[1]) and r[0] < r[1]):
            raise t.fail(f"range_rad[{i}]", f"{r!r} is not [lo, hi] with finite lo < hi (radians)")
        out.append((float(r[0]), float(r[1])))
    return tuple(out)


def _outputs(t: _Table) -> OutputsConfig:
    rt = t.table("record")
    record = RecordConfig(
        path=rt.get("path", str, ""),
        flush_s=rt.number("flush_s", 1.0, 0.01, 600.0),
        chunk_kb=rt.integer("chunk_kb", 256, 1, 65536),
        rotate_mb=rt.number("rotate_mb", 0.0, 0.0, 1e6),
        rotate_s=rt.number("rotate_s", 0.0, 0.0, 1e7),
    )
    rt.done()
    ft, ut, jt, zt = t.table("foxglove"), t.table("udp"), t.table("jsonl"), t.table("zenoh")
    o = OutputsConfig(
        record=record,
        foxglove=ft.get("enabled", bool, False),
        foxglove_host=_host(ft, "host", "127.0.0.1"),
        foxglove_port=ft.integer("port", 8765, 0, 65535),
        udp=ut.get("enabled", bool, False),
        udp_host=_host(ut, "host", "127.0.0.1"),
        udp_port=ut.integer("port", 9870, 1, 65535),
        udp_encoding=ut.choice("encoding", "json", UDP_ENCODINGS),
        jsonl=jt.get("enabled", bool, False),
        status=t.get("status", bool, True),
        zenoh=OutputsZenohConfig(
            enabled=zt.get("enabled", bool, False),
            robot=zt.name("robot", "robot"),
            ros2=zt.get("ros2", bool, True),
            per_sensor=zt.get("per_sensor", bool, True),
        ),
    )
    for sub in (ft, ut, jt, zt):
        sub.done()
    t.done()
    return o


def _endpoints(t: _Table, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    raw = t.get(key, list, list(default))
    for i, e in enumerate(raw):
        if not isinstance(e, str) or not ENDPOINT_RE.match(e):
            raise t.fail(f"{key}[{i}]", f"{e!r} is not a Zenoh endpoint (e.g. tcp/127.0.0.1:7447)")
    return tuple(raw)


def _zenoh(t: _Table) -> ZenohConfig:
    config_file = t.get("config_file", str, "")
    session_keys = {"mode", "listen", "connect", "multicast_scouting"} & set(t.data)
    if config_file and session_keys:
        raise t.fail(sorted(session_keys)[0], "not allowed with config_file (the Zenoh file is used whole)")
    z = ZenohConfig(
        mode=t.choice("mode", "peer", ZENOH_MODES),
        listen=_endpoints(t, "listen", ZenohConfig.listen),
        connect=_endpoints(t, "connect", ZenohConfig.connect),
        multicast_scouting=t.get("multicast_scouting", bool, False),
        config_file=config_file,
        layout=t.choice("layout", "rmw_zenoh", ZENOH_LAYOUTS),
        domain=t.integer("domain", 0, 0, 232),
    )
    t.done()
    return z


def _bag(t: _Table, joint_names: tuple[str, ...]) -> BagConfig:
    topics = {}
    for key in ("capacitance_topic", "joint_topic"):
        topics[key] = t.get(key, str, "")
        if topics[key] and not TOPIC_RE.match(topics[key]):
            raise t.fail(key, f"{topics[key]!r} is not a topic name (/a/b_c)")
    axis = t.get("tf_axis", list, [0.0, 0.0, 1.0])
    if (
        len(axis) != 3
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in axis)
        or math.hypot(*axis) < 1e-9
    ):
        raise t.fail("tf_axis", f"{axis!r} is not a non-zero [x, y, z]")
    norm = math.hypot(*axis)
    ft = t.table("tf_frames")
    frames = []
    for jn in ft.data:
        if jn not in joint_names:
            raise ft.fail(jn, "is not one of joints.names")
        frames.append((jn, ft.get(jn, str, "")))
    ft.done()
    b = BagConfig(
        capacitance_topic=topics["capacitance_topic"],
        capacitance_unit=t.choice("capacitance_unit", "pf", BAG_CAP_UNITS),
        capacitance_scale=t.number("capacitance_scale", 1.0, -1e9, 1e9),
        joint_topic=topics["joint_topic"],
        joint_kind=t.choice("joint_kind", "joint_state", BAG_JOINT_KINDS),
        tf_axis=(axis[0] / norm, axis[1] / norm, axis[2] / norm),
        tf_frames=tuple(frames),
    )
    t.done()
    return b


def _model(t: _Table) -> dict[str, float]:
    """Host thresholds for the pose model / fusion, checked by capskin.model's own validation."""
    from capskin.model.config import configs_from_mapping

    out: dict[str, float] = {}
    for key in t.data:
        out[key] = t.get(key, (int, float, bool), 0.0)
    try:
        configs_from_mapping(out)
    except ValueError as exc:
        text = str(exc)
        field_name, _, problem = text.partition(": ")
        field_name = field_name.removeprefix("model.")
        raise t.fail(field_name, problem or text) from None
    return out


def parse_config(data: dict[str, Any], source: str = "<config>") -> Config:
    """Validate a parsed TOML document; raises ConfigError naming source, field and problem."""
    top = _Table(data, "", source)
    boards = tuple(_board(bt, i) for i, bt in enumerate(top.tables("boards")))
    _unique(top, "boards", [b.name for b in boards], "board name")
    all_sensors = [s.name for b in boards for s in b.sensors]
    _unique(top, "boards", all_sensors, "sensor name")
    joints = _joints(top.table("joints"))
    if joints.source == "board" and not joints.names:
        raise ConfigError(source, "joints.names", 'is required when source = "board"')
    cfg = Config(
        source=source,
        log_level=top.choice("log_level", "info", LOG_LEVELS),
        boards=boards,
        joints=joints,
        outputs=_outputs(top.table("outputs")),
        model=_model(top.table("model")),
        zenoh=_zenoh(top.table("zenoh")),
        bag=_bag(top.table("bag"), joints.names),
    )
    top.done()
    _check_basis_size(top, cfg)
    return cfg


MAX_BASIS_TERMS = 2000  # pose-model terms per sensor: its Gram matrix is terms^2 doubles (32 MB here)


def _check_basis_size(top: _Table, cfg: Config) -> None:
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
