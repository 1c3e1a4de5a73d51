"""A two-chip (8-channel) board end to end: `capskin run` against the fake board, reference_update
frames recorded byte-exact and as link events, every chip's ids in the metadata; refused when the
board lacks a configured channel."""

from __future__ import annotations

import json
import signal
import subprocess

import pytest
from capskin.protocol import ReferenceUpdate, decode, encode
from capskin.record.mcap_reader import read_recording
from support.daemon_process import CLI, frame_records, read_lines, stop
from support.fake_board import FakeBoard

LINES_TIMEOUT_S = 40.0
TOUCHED = 6  # a channel of the second chip


def _toml(rec: str, n_sensors: int = 8) -> str:
    head = f"""
[[boards]]
name = "board0"
chips = 2

[boards.params]
touch_offset_ff = 1000

[outputs.record]
path = "{rec}"
flush_s = 0.2
"""
    sensors = "".join(f'\n[[boards.sensors]]\nname = "s{i}"\nchannel = {i}\n' for i in range(n_sensors))
    return head + sensors


def _c(t: float):
    return tuple(20.0 + (2.0 if i == TOUCHED and t > 0.5 else 0.0) for i in range(8))


def test_two_chip_board_reference_updates_and_chip_ids(tmp_path):
    rec = tmp_path / "two.mcap"
    cfg = tmp_path / "two.toml"
    cfg.write_text(_toml(str(rec)))
    check = subprocess.run(CLI + ["config", "--check", str(cfg)], capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr
    with FakeBoard(_c, n_channels=8) as fb:
        p = subprocess.Popen(
            CLI + ["run", "--config", str(cfg), "--port", fb.url, "--jsonl"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            live = read_lines(p, 80, LINES_TIMEOUT_S)
            sent = fb.move_reference(5, 20.3)
            live += read_lines(p, 80, LINES_TIMEOUT_S)
        finally:
            out, err = stop(p, signal.SIGTERM)  # drains the pipes while it waits
        live += out.splitlines()
    assert p.returncode == 0, err
    decisions = frame_records(live)
    assert len(decisions) >= 150  # 160 lines read, a few of them "unknown" records before the hello
    assert all(sorted(d["sensors"]) == [f"s{i}" for i in range(8)] for d in decisions)
    last = decisions[-1]["sensors"]
    assert last[f"s{TOUCHED}"]["contact"] and not any(
        last[f"s{i}"]["contact"] for i in range(8) if i != TOUCHED
    )
    assert last["s5"]["base"] == pytest.approx(20.3, abs=1e-3)  # the moved reference is the one in use
    status = [x for x in err.splitlines() if x.startswith("board0 ")]
    assert status and " ref 1 " in status[-1]  # the final status line counts reference updates
    info, msgs = read_recording(rec)
    assert info.metadata["board:board0"]["chips"] == "0x5449/0x3055 0x5449/0x3055"
    device = [m.data for m in msgs if m.topic == "/capskin/board0/device"]
    refs = [d for d in device if isinstance(decode(d), ReferenceUpdate)]
    assert refs == [encode(sent)]  # recorded as it came, byte-exact
    events = [m.json() for m in msgs if m.topic == "/capskin/board0/link"]
    ru = [e for e in events if e["event"] == "reference_update"]
    assert len(ru) == 1 and ru[0]["sensor"] == "s5" and ru[0]["ch"] == 5
    assert ru[0]["old_pf"] == pytest.approx(20.0, abs=1e-3) and ru[0]["new_pf"] == pytest.approx(
        20.3, abs=1e-3
    )
    t_dec = [d["timestamp"] for d in decisions]
    assert t_dec[0] <= ru[0]["timestamp"] <= t_dec[-1]  # on the decisions' time axis
    r = subprocess.run(
        CLI + ["replay", str(rec), "--jsonl", "--no-progress"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    assert [json.loads(x) for x in r.stdout.splitlines()] == [json.loads(x) for x in live]  # unknown too


def test_a_sensor_on_a_channel_the_board_lacks_is_refused(tmp_path):
    cfg = tmp_path / "two.toml"
    cfg.write_text(_toml(str(tmp_path / "x.mcap")))
    with FakeBoard(lambda t: (20.0,) * 4, n_channels=4) as fb:
        r = subprocess.run(
            CLI + ["run", "--config", str(cfg), "--port", fb.url, "--no-status", "--seconds", "30"],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert r.returncode == 3  # at once: the only board is refused, nothing is left to serve
    assert "sensor s4 is on channel 4 but the board has 4 channel(s)" in r.stderr
