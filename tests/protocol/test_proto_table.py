"""One table (protocol/keys.toml) for the wire: the layouts both decoders use, the parameter and tank
defaults and ranges both sides apply, and the generator's refusals of a table that cannot work."""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import io
import re
import tokenize
import tomllib

import pytest
from capskin.config import ConfigError, parse_config
from capskin.config.schema import PARAM_RANGES
from capskin.model.config import MAX_DEBOUNCE, MAX_DEBOUNCE_MS, FusionConfig
from capskin.paths import PROTOCOL_DIR, REPO_ROOT, import_firmware_module
from capskin.protocol import keys as host_keys
from capskin.protocol.messages import MESSAGE_CLASSES, ChannelConfig
from hypothesis import given, settings
from hypothesis import strategies as st

TABLE_TEXT = (PROTOCOL_DIR / "keys.toml").read_text()
TABLE = tomllib.loads(TABLE_TEXT)
standstill = import_firmware_module("standstill")
board_config = import_firmware_module("board_config")
fw_keys = import_firmware_module("keys")


def _gen_keys():
    spec = importlib.util.spec_from_file_location("gen_keys", REPO_ROOT / "tools" / "gen_keys.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_message_class_has_its_layout_and_only_its_fields():
    for cls in (*MESSAGE_CLASSES.values(), ChannelConfig):
        name = "channel" if cls is ChannelConfig else cls.TYPE.name.lower()
        assert cls.FIELDS is host_keys.LAYOUTS[name]
        attrs = {f.name: f for f in dataclasses.fields(cls)}
        assert {row[0] for row in cls.FIELDS} == set(attrs), name
        for attr, _key, _kind, required, _largest in cls.FIELDS:
            if not required:  # optional on the wire: absent is None on the host
                assert attrs[attr].default is None, (name, attr)


def test_firmware_layouts_are_the_hosts():
    for name, rows in host_keys.LAYOUTS.items():
        fw = fw_keys.LAYOUT_CHANNEL if name == "channel" else fw_keys.LAYOUTS[host_keys.MsgType[name.upper()]]
        assert [(int(k), kind, bool(req), top) for _, k, kind, req, top in rows] == [
            (k, kind, bool(req), top) for k, kind, req, top in fw
        ]
    assert fw_keys.LAYOUT_SAMPLE is import_firmware_module("wire")._SCHEMA[fw_keys.MSG_SAMPLE]


def test_parameter_defaults_and_ranges_are_one_table():
    for name, spec in host_keys.PARAMS.items():
        entry = TABLE["param"][name]
        assert spec == (entry["default"], entry["min"], entry["max"], entry["unit"])
        assert tuple(fw_keys.PARAMS[name]) == spec[:3]
        assert PARAM_RANGES[name] == (spec.low, spec.high)
        fw = standstill.PERIOD_US if name == "period_us" else standstill.PARAMS[name]
        assert tuple(fw) == spec[:3]
    assert standstill.Channel().params() == {
        n: s.default for n, s in host_keys.PARAMS.items() if n != "period_us"
    }
    assert board_config.defaults()["period_us"] == host_keys.PARAMS["period_us"].default
    for name, spec in host_keys.TANK.items():
        assert tuple(fw_keys.TANK[name]) == spec[:3]


def test_contracts_table_shows_the_tables_defaults():
    contracts = (REPO_ROOT / "docs" / "CONTRACTS.md").read_text()
    rows = dict(re.findall(r"^\| ([a-z_]+) \| [^|]+ \| (\d+) \| [^|]+ \|$", contracts, re.M))
    assert {name: int(v) for name, v in rows.items()} == {n: s.default for n, s in host_keys.PARAMS.items()}


NAMES = sorted(n for n in host_keys.PARAMS if n not in ("period_us", "hysteresis_ff", "touch_offset_ff"))


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(NAMES), value=st.integers(-10, 2**31))
def test_board_accepts_a_parameter_exactly_when_the_host_check_does(name, value):
    """One range: the board's set_params, its board file and `capskin config --check` agree."""
    lo, hi = PARAM_RANGES[name]
    params = {name: value}
    if name == "debounce":  # no time: the floor alone decides
        params["debounce_us"] = 0
    try:
        standstill.Channel(**params)
        board_ok = True
    except ValueError:
        board_ok = False
    assert board_ok == (lo <= value <= hi)
    _, errors = board_config.validate({"params": {name: value}})
    assert (not errors) == (lo <= value <= hi)
    data = {"boards": [{"port": "sim", "params": {name: value}, "sensors": [{"name": "s", "channel": 0}]}]}
    try:
        parse_config(data)
        host_ok = True
    except ConfigError:
        host_ok = False
    assert host_ok == (lo <= value <= hi)


@settings(max_examples=300, deadline=None)
@given(
    floor=st.integers(1, host_keys.PARAMS["debounce"].high),
    debounce_us=st.integers(0, host_keys.PARAMS["debounce_us"].high),
    period_us=st.integers(host_keys.PARAMS["period_us"].low, host_keys.PARAMS["period_us"].high),
    debounce_ms=st.none() | st.floats(0.0, MAX_DEBOUNCE_MS),
)
def test_contact_debounce_has_one_range(floor, debounce_us, period_us, debounce_ms):
    """Every debounce/debounce_us/period_us in the table's ranges is valid on the board at every
    period and never more conversions than `debounce` may be; the host's own contact debounce, from
    the device's or its own time, stays in the same range and equals the board's."""
    params = {"debounce": floor, "debounce_us": debounce_us, "period_us": period_us}
    channel = standstill.Channel(**params)  # accepted
    assert channel._debounce_n == standstill.debounce_samples(floor, debounce_us, period_us) <= MAX_DEBOUNCE
    host = FusionConfig(debounce_ms=debounce_ms).with_device_params(params)  # never raises
    assert 1 <= host.debounce_samples <= MAX_DEBOUNCE == host_keys.PARAMS["debounce"].high
    if debounce_ms is None:
        assert host.debounce_samples == channel._debounce_n


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(["l_nh", "c_tank_ff"]), value=st.integers(-10, 2**31))
def test_tank_ranges_are_the_boards_and_the_hosts(name, value):
    spec = host_keys.TANK[name]
    ok = spec.low <= value <= spec.high
    chips = {"chips": [{"channels": 1}], "channels": [{"name": "a", name: value}]}
    _, errors = board_config.validate(chips)
    assert (not errors) == ok
    data = {"boards": [{"port": "sim", "sensors": [{"name": "s", "channel": 0, name: value}]}]}
    try:
        assert getattr(parse_config(data).boards[0].sensors[0], name) == value
        assert ok
    except ConfigError:
        assert not ok


def _table_with(edit) -> dict:
    raw = copy.deepcopy(TABLE)
    edit(raw)
    return raw


@pytest.mark.parametrize(
    "edit, problem",
    [
        (lambda t: t["key"].__setitem__("raw", 99), "one CBOR byte"),
        (lambda t: t["key"].__setitem__("raw", 3), "reuses a number"),
        (lambda t: t["param"]["n"].__setitem__("default", 1), "outside"),
        (lambda t: t["layout"]["ping"].append({"key": "nope", "kind": "uint"}), "unknown key"),
        (lambda t: t["layout"]["ping"].append({"key": "ch", "kind": "float"}), "unknown key or kind"),
        (lambda t: t["layout"].__setitem__("pong", []), "not a"),
        (lambda t: t["layout"].pop("stop"), "exactly the"),
        (lambda t: t["layout"]["ping"].append({"key": "seq", "kind": "uint"}), "a key twice"),
        (lambda t: t["param"]["n"].__setitem__("key", 99), "0, 1, 2"),
        (lambda t: t["param"]["debounce_us"].__setitem__("max", 10_000_000), "exceeds debounce max"),
    ],
)
def test_generator_refuses_a_table_that_cannot_work(edit, problem):
    gen = _gen_keys()
    gen.build(copy.deepcopy(TABLE))  # the table itself is fine
    with pytest.raises(ValueError, match=problem):
        gen.build(_table_with(edit))


def test_generator_output_is_what_is_committed():
    gen = _gen_keys()
    table = gen.load()
    assert gen.firmware_source(table) == (REPO_ROOT / "firmware" / "keys.py").read_text()
    assert gen.host_source(table) == (REPO_ROOT / "host" / "capskin" / "protocol" / "keys.py").read_text()


# Names whose default or range lives in the table: a number right after one of them (`l_nh=18000`,
# `"l_nh": (100, ...)`, `touch_offset_pf: float = 1.0`) is a copy. Docstrings and comments may
# spell numbers out, and so may tests.
TABLE_NAMES = {"l_nh", "c_tank_ff", "f_ref_hz", "fin_sel", "debounce", "debounce_us"}
TABLE_NAMES |= {f"{n}_{u}" for n in ("max_offset", "touch_offset", "hysteresis") for u in ("ff", "pf")}
GENERATED = {REPO_ROOT / "firmware" / "keys.py", REPO_ROOT / "host" / "capskin" / "protocol" / "keys.py"}


def _copies(text: str, label: str) -> list[str]:
    toks = [
        t
        for t in tokenize.generate_tokens(io.StringIO(text).readline)
        if t.type in (tokenize.NAME, tokenize.STRING, tokenize.OP, tokenize.NUMBER)
    ]
    found = []
    for i, tok in enumerate(toks[:-2]):
        name = tok.string.strip("\"'") if tok.type == tokenize.STRING else tok.string
        if name not in TABLE_NAMES:
            continue
        rest = [t.string for t in toks[i + 1 : i + 6]]
        if rest[0] in ("=", ":"):  # skip an annotation (`: float =`) and an opening bracket
            j = 1
            while j < len(rest) and rest[j] in ("int", "float", "=", "(", "-"):
                j += 1
            if j < len(rest) and toks[i + 1 + j].type == tokenize.NUMBER:
                found.append(f"{label}:{tok.start[0]}: {tok.line.strip()}")
    return found


def test_no_literal_copy_of_a_table_default():
    """Host, firmware and tools take these defaults and ranges from the table (a moved default must
    not leave a stale copy behind)."""
    found = []
    for root in ("host", "firmware", "tools"):
        for path in sorted((REPO_ROOT / root).rglob("*.py")):
            if path not in GENERATED and "node_modules" not in path.parts:
                found += _copies(path.read_text(), str(path.relative_to(REPO_ROOT)))
    assert not found, "\n".join(found)


def test_the_copy_finder_finds_copies():
    cases = {
        "x = dict(l_nh=18000)\n": True,
        'T = {"c_tank_ff": (0, 100)}\n': True,
        "class F:\n    touch_offset_pf: float = 1.0\n": True,
        "y = f(debounce=spec.default)\n": False,
        '"""l_nh = 18000 in a docstring"""\n': False,
        "z = 1  # hysteresis_ff = 150\n": False,
    }
    for text, copy_ in cases.items():
        assert bool(_copies(text, "example")) == copy_, text
