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

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,31}$")
LOG_LEVELS = ("debug", "info", "warning", "error")
JOINT_SOURCES = ("none", "board", "udp", "file", "sim")
UDP_ENCODINGS = ("json", "cbor")
CHANNELS_PER_CHIP = 4  # FDC2214; a board's channels are its chips' channels in order
MAX_CHIPS = 16  # firmware board_config.py: buses 0..7, two I2C addresses (0x2A, 0x2B) each
# Board run-time parameters the host may send with set_params (CONTRACTS.md), with the ranges the
# firmware accepts (standstill.PARAMS, main.py for period_us; a test keeps them equal), so a value
# the board would nack is refused at --check instead.
PARAM_RANGES: dict[str, tuple[int, int]] = {
    "n": (2, 1000),
    "alpha_ff": (1, 100_000),
    "max_offset_ff": (1, 100_000),
    "touch_offset_ff": (1, 1_000_000),
    "period_us": (1000, 10_000_000),
    "freeze": (0, 1),
    "freeze_ff": (1, 100_000),
    "debounce": (1, 1000),
    "hysteresis_ff": (0, 1_000_000),
    "stuck_timeout": (0, 0x3FFFFFFF),
    "absorb": (0, 100_000),
    "absorb_pct": (100, 300),
    "drift_ff": (0, 100_000),
    "report_ff": (1, 100_000),
    "window_step_us": (1000, 10_000_000),
    "debounce_us": (0, 10_000_000),
}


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
    l_nh: int = 18000
    c_tank_ff: int = 33000
    f_ref_hz: int = 40_000_000
    fin_sel: int = 2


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


@dataclass(frozen=True)
class Config:
    source: str
    log_level: str = "info"
    boards: tuple[BoardConfig, ...] = ()
    joints: JointsConfig = JointsConfig()
    outputs: OutputsConfig = OutputsConfig()
    model: dict[str, float] = field(default_factory=dict)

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
        l_nh=t.integer("l_nh", 18000, 100, 10_000_000),
        c_tank_ff=t.integer("c_tank_ff", 33000, 1000, 100_000_000),
        f_ref_hz=t.integer("f_ref_hz", 40_000_000, 1000, 55_000_000),
        fin_sel=t.integer("fin_sel", 2, 1, 2),
    )
    t.done()
    return s


def _board(t: _Table, index: int) -> BoardConfig:
    pt = t.table("params")
    params = {k: pt.integer(k, 0, *PARAM_RANGES[k]) for k in pt.data if k in PARAM_RANGES}
    pt.done()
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
    j = JointsConfig(
        source=source,
        names=tuple(names),
        max_age_s=t.number("max_age_s", 0.1, 0.001, 60.0),
        udp_host=_host(t, "udp_host", "127.0.0.1"),
        udp_port=t.integer("udp_port", 9871, 1, 65535),
        file=path,
        mapping=tuple(mapping),
        range_rad=ranges,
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
    ft, ut, jt = t.table("foxglove"), t.table("udp"), t.table("jsonl")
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
    )
    for sub in (ft, ut, jt):
        sub.done()
    t.done()
    return o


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
    )
    top.done()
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
    return parse_config(data, source)


def default_config(source: str = "<default>") -> Config:
    """The built-in configuration: one simulated board (4 channels), no joints, status only."""
    from capskin.config.example import EXAMPLE_TOML

    return loads_config(EXAMPLE_TOML, source)
