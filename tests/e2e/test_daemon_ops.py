"""`capskin run` as a process: SIGINT closes the recording, rotation, two boards at once."""

from __future__ import annotations

import json
import signal
import subprocess

from capskin.config import EXAMPLE_TOML
from capskin.record.mcap_reader import read_recording
from support.daemon_process import CLI, frame_records, read_lines, stop, touch_pf
from support.example_config import example_with
from support.fake_board import FakeBoard

LINES_TIMEOUT_S = 40.0


def _run(cfg_path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        CLI + ["run", "--config", str(cfg_path), "--no-status", "--jsonl", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_sigint_closes_the_recording_cleanly(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(EXAMPLE_TOML)
    rec = tmp_path / "int.mcap"
    with FakeBoard(touch_pf) as fb:
        p = _run(cfg, "--port", fb.url, "--record", str(rec))
        first = read_lines(p, 60, LINES_TIMEOUT_S)
        out, err = stop(p, signal.SIGINT)
    assert p.returncode == 0, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    info, msgs = read_recording(rec)
    assert not info.truncated  # summary and footer written
    recorded = [m.json() for m in msgs if m.topic == "/capskin/decisions"]
    printed = [json.loads(x) for x in first + out.splitlines()]
    assert recorded == printed  # every record printed (unknown ones too) is in the file, none lost at the end


def test_rotation_by_time_gives_complete_parts_that_each_replay(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(example_with(("rotate_s = 0.0", "rotate_s = 1.0")))
    rec = tmp_path / "rot.mcap"
    with FakeBoard(touch_pf) as fb:
        p = _run(cfg, "--port", fb.url, "--record", str(rec), "--seconds", "3.5")
        out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    live = frame_records(out.splitlines())
    parts = [rec] + sorted(tmp_path.glob("rot.0*.mcap"))
    assert len(parts) >= 3, parts
    seqs = []
    for part in parts:
        info, msgs = read_recording(part)
        assert not info.truncated and "config_toml" in info.metadata["run"]
        assert "board:board0" in info.metadata
        seqs += [m.json()["seq"] for m in msgs if m.topic == "/capskin/decisions" and "link" not in m.json()]
        cmd = CLI + ["replay", str(part), "--jsonl", "--no-progress"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip(), f"{part} does not replay on its own (no hello in it?)"
    assert seqs == [m["seq"] for m in live]  # the parts together hold every decision, in order


TWO_BOARDS = """
[[boards]]
name = "left"
[[boards.sensors]]
name = "l0"
channel = 0
[[boards.sensors]]
name = "l1"
channel = 1

[[boards]]
name = "right"
[[boards.sensors]]
name = "r0"
channel = 0
[[boards.sensors]]
name = "r3"
channel = 3
"""


def test_two_boards_at_once(tmp_path):
    cfg = tmp_path / "two.toml"
    cfg.write_text(TWO_BOARDS)
    rec = tmp_path / "two.mcap"
    right_c = lambda t: (20.0, 20.0, 20.0, 22.0 if t > 0.5 else 20.0)  # noqa: E731
    with FakeBoard(touch_pf) as left, FakeBoard(right_c) as right:
        p = _run(cfg, "--port", left.url, "--port", right.url, "--record", str(rec), "--seconds", "3")
        out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    live = frame_records(out.splitlines())
    by_board = {b: [m for m in live if m["board"] == b] for b in ("left", "right")}
    assert len(by_board["left"]) > 50 and len(by_board["right"]) > 50
    assert all(set(m["sensors"]) == {"l0", "l1"} for m in by_board["left"])
    assert all(set(m["sensors"]) == {"r0", "r3"} for m in by_board["right"])
    assert any(m["sensors"]["r3"]["contact"] for m in by_board["right"])
    assert not any(m["sensors"]["r0"]["contact"] for m in by_board["right"])
    info, msgs = read_recording(rec)
    assert {"/capskin/left/device", "/capskin/right/device"} <= {m.topic for m in msgs}
    assert {"board:left", "board:right"} <= set(info.metadata)
