"""[[boards]] and their [[boards.sensors]] and [boards.params]: each field declared once (see fields)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from capskin.config.fields import Custom, Table, read, setting, unique
from capskin.config.render import (
    Tables,
    doc_lines,
    example_items,
    example_line,
    example_tables,
    plain_items,
    tables_of,
)
from capskin.protocol.keys import PARAMS, TANK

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


def _tank(name: str, doc: str, **kw: Any) -> Any:
    spec = TANK[name]
    return setting(spec.default, f"{doc}, {spec.unit}" if spec.unit else doc, lo=spec.low, hi=spec.high, **kw)


class _Channel(Custom):
    """A sensor's channel: required, 0 .. 4 * chips - 1 of its board."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        value = t.get(key, int, t.require(key))
        chips = ctx["chips"]
        top = CHANNELS_PER_CHIP * chips - 1
        if not 0 <= value <= top:
            problem = (
                f"{value!r} is out of range [0, {top}] ({ctx['board']}.chips = {chips}, 4 channels each)"
            )
            raise t.fail(key, problem)
        return value

    def dump(self, value: Any, path: str) -> Tables:
        return [(None, {"channel": value})]

    def example(self, default: Any, path: str) -> Tables:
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

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        pt = t.table(key)
        params = {k: pt.integer(k, 0, *PARAM_RANGES[k]) for k in pt.data if k in PARAM_RANGES}
        pt.done()
        _check_hysteresis(pt, params)
        return params

    def dump(self, value: Any, path: str) -> Tables:
        return [(f"[{path}.params]", dict(value))]

    def example(self, default: Any, path: str) -> Tables:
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

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        sub = {**ctx, "chips": values["chips"], "board": t.where}
        sensors = tuple(read(st, SensorConfig, sub) for st in t.tables(key))
        if not sensors:
            raise t.fail(key, "a board needs at least one [[boards.sensors]]")
        unique(t, key, [s.channel for s in sensors], "channel")
        return sensors

    def dump(self, value: Any, path: str) -> Tables:
        return [(f"[[{path}.sensors]]", plain_items(s)) for s in value]

    def example(self, default: Any, path: str) -> Tables:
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


class BoardsField(Custom):
    """[[boards]]: names unique, sensor names unique over all boards."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        boards = tuple(read(bt, BoardConfig, {"index": i}) for i, bt in enumerate(t.tables(key)))
        unique(t, key, [b.name for b in boards], "board name")
        unique(t, key, [s.name for b in boards for s in b.sensors], "sensor name")
        return boards

    def dump(self, value: Any, path: str) -> Tables:
        out = []
        for b in value:
            tables = tables_of(b, "boards")
            out += [("[[boards]]", tables[0][1])] + tables[1:]
        return out

    def example(self, default: Any, path: str) -> Tables:
        tables = example_tables(BoardConfig, "boards", {"name": "board0"})
        lines = ["[[boards]]" if x == "[boards]" else x for x in tables[0][1]]
        return [("[[boards]]", lines)] + tables[1:]


def _check_hysteresis(pt: Table, params: dict[str, int]) -> None:
    """The board nacks hysteresis_ff >= touch_offset_ff (standstill.set_params): say so at --check."""
    touch = params.get("touch_offset_ff", PARAMS["touch_offset_ff"].default)
    hysteresis = params.get("hysteresis_ff", PARAMS["hysteresis_ff"].default)
    if hysteresis >= touch:
        where = "hysteresis_ff" if "hysteresis_ff" in params else "touch_offset_ff"
        raise pt.fail(
            where, f"hysteresis_ff {hysteresis} must be below touch_offset_ff {touch} (the board refuses it)"
        )
