"""Config fields declared once: documents generated from the declarations round-trip through
parse -> dumps_config -> parse, and `capskin config --example` parses and shows every field."""

from __future__ import annotations

import dataclasses
import re
import tomllib
from typing import Any

from capskin.config import EXAMPLE_TOML, dumps_config, loads_config, parse_config
from capskin.config.fields import NAME_RE, declared, split_key
from capskin.config.schema import PARAM_RANGES, BoardConfig, Config, JointMap, SensorConfig
from capskin.protocol.keys import PARAMS
from hypothesis import given, settings
from hypothesis import strategies as st

NAMES = st.from_regex(NAME_RE.pattern.replace("{0,31}", "{0,8}"), fullmatch=True)
TEXT = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)
TEXT_CHECKS = {
    "name": NAMES,
    "host": st.from_regex(r"[a-z0-9][a-z0-9.\-]{0,15}", fullmatch=True),
    "topic": st.from_regex(r"(/[a-z_][a-z0-9_]{0,6}){1,3}", fullmatch=True),
    "topic_or_empty": st.just("") | st.from_regex(r"(/[a-z_][a-z0-9_]{0,6}){1,3}", fullmatch=True),
}
LIST_CHECKS = {
    "endpoints": st.lists(st.integers(0, 65535).map(lambda p: f"tcp/127.0.0.1:{p}"), max_size=3),
    "names": st.lists(NAMES, max_size=4, unique=True),
}
# custom fields: strategies of their TOML values (the reader's own rules are in schema.py)
PARAM_VALUES = {
    n: st.integers(*PARAM_RANGES[n]) for n in PARAMS if n not in ("hysteresis_ff", "touch_offset_ff")
}


def _value(kind: Any, spec) -> st.SearchStrategy:
    if kind is bool:
        return st.booleans()
    if kind is int:
        return st.integers(int(spec.lo), int(spec.hi))
    if kind is float:
        return st.floats(spec.lo, spec.hi, allow_nan=False)
    if kind is str:
        if spec.choices:
            return st.sampled_from(spec.choices)
        return TEXT_CHECKS[spec.check] if spec.check else TEXT
    return LIST_CHECKS[spec.check]


@st.composite
def table(draw, cls: type, skip: frozenset[str] = frozenset()) -> dict[str, Any]:
    """A TOML table for cls: every plain declared field drawn from its declaration, or left out."""
    out: dict[str, Any] = {}
    for f, spec, kind in declared(cls):
        if spec.custom is not None or f.name in skip:
            continue
        sub, key = split_key(f, spec)
        if dataclasses.is_dataclass(kind):
            out[key] = draw(table(kind))
        elif spec.required or draw(st.booleans()):
            (out.setdefault(sub, {}) if sub else out)[key] = draw(_value(kind, spec))
    return out


@st.composite
def documents(draw) -> dict[str, Any]:
    doc = draw(table(Config))
    n_boards = draw(st.integers(1, 2))
    sensor_names = iter(draw(st.lists(NAMES, min_size=6, max_size=6, unique=True)))
    boards = []
    for _ in range(n_boards):
        b = draw(table(BoardConfig, frozenset({"name"})))
        chips = b.get("chips", 1)
        channels = draw(st.lists(st.integers(0, 4 * chips - 1), min_size=1, max_size=3, unique=True))
        b["sensors"] = [
            {**draw(table(SensorConfig)), "name": next(sensor_names), "channel": c} for c in channels
        ]
        b["params"] = draw(st.fixed_dictionaries({}, optional=PARAM_VALUES))
        boards.append(b)
    names = [f"b{i}" for i in range(n_boards)]
    for b, name in zip(boards, names, strict=True):
        b["name"] = name
    doc["boards"] = boards
    joints = doc.setdefault("joints", {})
    jn = joints.get("names", [])
    if joints.get("source") in ("zenoh", "board") and not jn:
        joints["source"] = "none"
    if joints.get("source") == "file" and not joints.get("file"):
        joints["file"] = "joints.csv"
    if jn:
        joints["map"] = {n: draw(table(JointMap)) for n in draw(st.lists(st.sampled_from(jn), unique=True))}
        if draw(st.booleans()):
            joints["range_rad"] = [[-1.0 - i, 0.5 + i] for i in range(len(jn))]
        doc.setdefault("bag", {})["tf_frames"] = {n: f"link_{n}" for n in jn[:1]}
    zenoh = doc.get("zenoh", {})
    if zenoh.get("config_file"):
        for key in ("mode", "listen", "connect", "multicast_scouting"):
            zenoh.pop(key, None)
    doc["model"] = draw(
        st.fixed_dictionaries({}, optional={"settle_s": st.floats(0.0, 100.0), "degree": st.integers(0, 4)})
    )
    return doc


def _same(a: Config, b: Config) -> bool:
    return dataclasses.replace(a, source="x") == dataclasses.replace(b, source="x")


@settings(max_examples=150, deadline=None)
@given(documents())
def test_generated_configs_round_trip_through_dumps_config(doc):
    cfg = parse_config(doc, "generated")
    text = dumps_config(cfg)
    again = loads_config(text, "dumped")
    assert _same(again, cfg)
    assert dumps_config(again).split("\n", 1)[1] == text.split("\n", 1)[1]  # stable after one trip


def _uncommented(text: str) -> str:
    """The example with every commented-out `# key = value` line set (except config_file, which
    excludes the session keys shown beside it)."""
    out = []
    for line in text.splitlines():
        m = re.match(r"^# ([a-z_0-9]+ = .*)$", line)
        out.append(m.group(1) if m and not line.startswith("# config_file") else line)
    return "\n".join(out) + "\n"


def _paths(data: Any, prefix: str = "") -> set[str]:
    out: set[str] = set()
    if isinstance(data, dict):
        for k, v in data.items():
            path = f"{prefix}.{k}" if prefix else k
            out.add(path)
            if isinstance(v, dict) or (isinstance(v, list) and v and isinstance(v[0], dict)):
                out |= _paths(v, path)
    elif isinstance(data, list):
        for item in data:
            out |= _paths(item, prefix)
    return out


CUSTOM_PATHS = {  # custom fields: what they show in the example
    "boards": "boards",
    "channel": "boards.sensors.channel",
    "sensors": "boards.sensors",
    "params": "boards.params",
    "map": "joints.map.j1",
    "range_rad": "joints.range_rad",
    "model": "model",
    "tf_axis": "bag.tf_axis",
    "tf_frames": "bag.tf_frames",
}


def _declared_paths(cls: type, prefix: str) -> set[str]:
    out: set[str] = set()
    for f, spec, kind in declared(cls):
        sub, key = split_key(f, spec)
        if spec.custom is not None:
            out.add(CUSTOM_PATHS[key])
            inner = {"boards": (BoardConfig, "boards"), "sensors": (SensorConfig, "boards.sensors")}
            inner["map"] = (JointMap, "joints.map.j1")
            if key in inner:
                out |= _declared_paths(*inner[key])
            continue
        path = ".".join(p for p in (prefix, sub, key) if p)
        out.add(path)
        if dataclasses.is_dataclass(kind):
            out |= _declared_paths(kind, path)
    return out


def test_example_shows_every_declared_field_and_every_board_parameter():
    shown = _paths(tomllib.loads(_uncommented(EXAMPLE_TOML)))
    missing = _declared_paths(Config, "") - shown
    assert missing == {"zenoh.config_file"}, missing  # shown commented: it excludes the session keys
    assert re.search(r"^# config_file = ", EXAMPLE_TOML, re.M)
    assert {f"boards.params.{p}" for p in PARAMS} <= shown


def test_example_parses_with_its_commented_lines_set_too():
    cfg = loads_config(EXAMPLE_TOML)
    assert cfg.boards[0].params == {n: PARAMS[n].default for n in cfg.boards[0].params}
    full = loads_config(_uncommented(EXAMPLE_TOML))
    assert full.boards[0].params == {n: p.default for n, p in PARAMS.items()}  # the table's defaults
    assert full.joints.range_rad and full.bag.tf_frames and full.model


def test_example_values_are_the_declared_defaults():
    cfg = loads_config(EXAMPLE_TOML)
    s = cfg.boards[0].sensors[0]
    assert (s.l_nh, s.c_tank_ff, s.f_ref_hz, s.fin_sel) == (
        SensorConfig.l_nh,
        SensorConfig.c_tank_ff,
        SensorConfig.f_ref_hz,
        SensorConfig.fin_sel,
    )
    assert cfg.outputs == type(cfg.outputs)()
    assert cfg.zenoh == type(cfg.zenoh)()
