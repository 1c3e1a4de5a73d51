"""Configuration validation: the example passes, every bad field is named with its problem."""

from __future__ import annotations

import copy
import re
import subprocess
import sys
import tomllib

import pytest
from capskin.cli import main
from capskin.config import EXAMPLE_TOML, ConfigError, load_config, loads_config, parse_config
from hypothesis import given, settings
from hypothesis import strategies as st
from support.example_config import example_with

BASE = tomllib.loads(EXAMPLE_TOML)


def test_example_passes_check_via_cli(tmp_path, capsys):
    assert main(["config", "--example"]) == 0
    text = capsys.readouterr().out
    assert text == EXAMPLE_TOML
    f = tmp_path / "c.toml"
    f.write_text(text)
    assert main(["config", "--check", str(f)]) == 0
    assert "4 sensor(s)" in capsys.readouterr().out


def test_example_values_are_read():
    cfg = loads_config(EXAMPLE_TOML)
    assert cfg.sensor_names() == ["s0", "s1", "s2", "s3"]
    b = cfg.boards[0]
    assert b.params["touch_offset_ff"] == 1000 and b.sensors[1].channel == 1
    assert cfg.outputs.udp_port == 9870 and cfg.outputs.foxglove_host == "127.0.0.1"
    assert cfg.joints.mapping[0].source == "j1"


def test_check_bad_file_names_file_and_field(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(example_with(("udp_port = 9871", 'udp_port = "x"')))
    r = subprocess.run(
        [sys.executable, "-m", "capskin", "config", "--check", str(f)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2
    assert str(f) in r.stderr and "joints.udp_port" in r.stderr and "expected an integer" in r.stderr
    assert r.stderr.count("\n") == 1


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        loads_config("a = [", "x.toml")


# (path into the document, bad value, fragment of the expected message)
BAD_FIELDS = [
    (("log_level",), "loud", "is not one of"),
    (("boards", 0, "port"), 5, "expected a string"),
    (("boards", 0, "reconnect_s"), -1, "out of range"),
    (("boards", 0, "params", "n"), 1, "out of range"),
    (("boards", 0, "params", "freeze"), True, "got a boolean"),
    (("boards", 0, "params", "bogus"), 1, "unknown key"),
    (("boards", 0, "sensors", 0, "channel"), 4, "out of range"),
    (("boards", 0, "sensors", 1, "name"), "s0", "appears twice"),
    (("boards", 0, "sensors", 0, "name"), "bad name", "is not a name"),
    (("boards", 0, "sensors", 0, "fin_sel"), 3, "out of range"),
    (("joints", "source"), "telepathy", "is not one of"),
    (("joints", "names"), ["j1", "j1"], "appears twice"),
    (("joints", "map", "j1", "scale"), "1", "expected a number"),
    (("outputs", "udp", "encoding"), "xml", "is not one of"),
    (("outputs", "foxglove", "host"), "", "not a host"),
    (("outputs", "record", "flush_s"), 0, "out of range"),
    (("outputs", "record", "colour"), 0, "unknown key"),
    (("model", "beta_pf"), -1.0, "must be a finite number > 0"),
    (("model", "gamma"), 2.5, "whole number"),
    (("model", "nonsense"), 1, "unknown parameter"),
]


def _set(doc, path, value):
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


def _dotted(path) -> str:
    out = ""
    for key in path:
        out += f"[{key}]" if isinstance(key, int) else (f".{key}" if out else key)
    return out


@pytest.mark.parametrize("path,value,fragment", BAD_FIELDS)
def test_bad_field_is_named(path, value, fragment):
    doc = copy.deepcopy(BASE)
    _set(doc, path, value)
    with pytest.raises(ConfigError) as info:
        parse_config(doc, "f.toml")
    msg = str(info.value)
    assert msg.startswith("f.toml: ") and fragment in msg
    # the message names the field (or, for duplicates, the list that holds it)
    where = _dotted(path[:-1]) if fragment == "appears twice" else _dotted(path)
    assert where.split("[")[0] in msg


def test_missing_required_sensor_channel():
    doc = copy.deepcopy(BASE)
    del doc["boards"][0]["sensors"][2]["channel"]
    with pytest.raises(ConfigError, match=r"boards\[0\]\.sensors\[2\]\.channel: is required"):
        parse_config(doc, "f.toml")


def test_board_source_needs_joint_names():
    doc = copy.deepcopy(BASE)
    doc["joints"] = {"source": "board"}
    with pytest.raises(ConfigError, match="joints.names"):
        parse_config(doc)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(-10, 2000),  # the firmware takes 2..1000
    period_us=st.integers(0, 20_000_000),
    port=st.integers(-5, 70000),
    max_age=st.floats(-1, 100, allow_nan=False),
)
def test_ranges_accept_exactly_the_documented_intervals(n, period_us, port, max_age):
    doc = copy.deepcopy(BASE)
    doc["boards"][0]["params"].update(n=n, period_us=period_us)
    doc["joints"]["udp_port"] = port
    doc["joints"]["max_age_s"] = max_age
    ok = 2 <= n <= 1000 and 1000 <= period_us <= 10_000_000 and 1 <= port <= 65535 and 0.001 <= max_age <= 60
    if ok:
        cfg = parse_config(doc)
        assert cfg.boards[0].params["n"] == n and cfg.joints.udp_port == port
        assert cfg.joints.max_age_s == pytest.approx(max_age)
    else:
        with pytest.raises(ConfigError, match="out of range"):
            parse_config(doc)


@settings(max_examples=40, deadline=None)
@given(
    names=st.lists(st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True), min_size=1, max_size=4, unique=True)
)
def test_sensor_names_round_trip(names):
    doc = copy.deepcopy(BASE)
    doc["boards"][0]["sensors"] = [{"name": n, "channel": i} for i, n in enumerate(names)]
    assert parse_config(doc).sensor_names() == names


def test_board_clock_defaults_to_device_time_for_the_simulated_board_only():
    def clock(port: str, extra: str = "") -> str:
        text = f'[[boards]]\nport = "{port}"\n{extra}[[boards.sensors]]\nname = "s0"\nchannel = 0\n'
        return loads_config(text, "t.toml").boards[0].clock

    assert clock("") == "device" and clock("sim") == "device"
    assert clock("/dev/ttyACM0") == "host" and clock("socket://127.0.0.1:5000") == "host"
    assert clock("/dev/ttyACM0", 'clock = "device"\n') == "device"
    with pytest.raises(ConfigError, match="clock") as err:
        clock("", 'clock = "wall"\n')
    assert "'wall' is not one of host, device" in str(err.value)


def test_joint_ranges_are_checked_and_reach_the_pose_model():
    import dataclasses

    import numpy as np
    from capskin.config import dumps_config
    from capskin.joints.sources import JointInput
    from capskin.link.session import DeviceMessage
    from capskin.outputs.base import Fanout
    from capskin.pipeline.live import Pipeline
    from support.fake_board import FakeBoard

    def joints(extra: str) -> str:
        return (
            '[[boards]]\nport = "sim"\n[[boards.sensors]]\nname = "s0"\nchannel = 0\n'
            f'[joints]\nsource = "board"\nnames = ["j1", "j2"]\n{extra}'
        )

    cfg = loads_config(joints("range_rad = [[-0.5, 0.5], [-1, 2]]\n"), "t.toml")
    assert cfg.joints.range_rad == ((-0.5, 0.5), (-1.0, 2.0))
    assert loads_config(dumps_config(cfg), "again").joints.range_rad == cfg.joints.range_rad
    for bad, where in (
        ("[[-0.5, 0.5]]", "range_rad: 1 ranges for 2 joints"),
        ("[[0.5, -0.5], [0, 1]]", "range_rad[0]"),
        ('[[0, 1], [0, "x"]]', "range_rad[1]"),
        ("[[0, 1], [0, inf]]", "range_rad[1]"),
    ):
        with pytest.raises(ConfigError, match=re.escape(where)):
            loads_config(joints(f"range_rad = {bad}\n"), "t.toml")
    fb = FakeBoard(joints=lambda t: (0.0, 0.0))
    fb.close()
    cfg = dataclasses.replace(cfg, boards=(dataclasses.replace(cfg.boards[0], name="board0"),))
    pipe = Pipeline(cfg, Fanout(), JointInput(("j1", "j2"), 0.1))
    pipe.on_device(DeviceMessage("board0", b"", fb.hello(), 0))
    basis = pipe.boards["board0"].fusion.bank.basis
    assert np.allclose(basis.lo_rad, [-0.5, -1.0]) and np.allclose(basis.span_rad, [1.0, 3.0])
