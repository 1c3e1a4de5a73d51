"""`capskin run` as a process: SIGINT closes the recording, rotation, two boards at once."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

from capskin.config import EXAMPLE_TOML
from capskin.link.fake_board import FakeBoard
from capskin.record.mcap_reader import read_recording

CLI = [sys.executable, "-m", "capskin"]


def _touch(t: float):
    return (20.0 + (2.0 if (t % 1.0) > 0.5 else 0.0), 20.0, 20.5, 20.0)


def _run(cfg_path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        CLI + ["run", "--config", str(cfg_path), "--no-status", "--jsonl", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _lines(p: subprocess.Popen, n: int, timeout_s: float = 40.0) -> list[str]:
    out, end = [], time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < end:
        line = p.stdout.readline()
        if not line:
            break
        out.append(line)
    return out


def _stop(p: subprocess.Popen, sig: int) -> tuple[str, str]:
    p.send_signal(sig)
    try:
        p.wait(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
    out, err = p.stdout.read(), p.stderr.read()
    p.stdout.close()
    p.stderr.close()
    return out, err


def test_sigint_closes_the_recording_cleanly(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(EXAMPLE_TOML)
    rec = tmp_path / "int.mcap"
    with FakeBoard(_touch) as fb:
        p = _run(cfg, "--port", fb.url, "--record", str(rec))
        first = _lines(p, 60)
        out, err = _stop(p, signal.SIGINT)
    assert p.returncode == 0, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    info, msgs = read_recording(rec)
    assert not info.truncated  # summary and footer written
    seqs = [m.json()["seq"] for m in msgs if m.topic == "/capskin/decisions"]
    printed = [json.loads(x)["seq"] for x in first + out.splitlines()]
    assert seqs == printed  # every decision printed is in the file, none lost at the end


def test_rotation_by_time_gives_complete_parts_that_each_replay(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(EXAMPLE_TOML.replace("rotate_s = 0 ", "rotate_s = 1 "))
    rec = tmp_path / "rot.mcap"
    with FakeBoard(_touch) as fb:
        p = _run(cfg, "--port", fb.url, "--record", str(rec), "--seconds", "3.5")
        out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    live = [json.loads(x) for x in out.splitlines()]
    parts = [rec] + sorted(tmp_path.glob("rot.0*.mcap"))
    assert len(parts) >= 3, parts
    seqs = []
    for part in parts:
        info, msgs = read_recording(part)
        assert not info.truncated and "config_toml" in info.metadata["run"]
        assert "board:board0" in info.metadata
        seqs += [m.json()["seq"] for m in msgs if m.topic == "/capskin/decisions"]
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
    with FakeBoard(_touch) as left, FakeBoard(right_c) as right:
        p = _run(cfg, "--port", left.url, "--port", right.url, "--record", str(rec), "--seconds", "3")
        out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    live = [json.loads(x) for x in out.splitlines()]
    by_board = {b: [m for m in live if m["board"] == b] for b in ("left", "right")}
    assert len(by_board["left"]) > 50 and len(by_board["right"]) > 50
    assert all(set(m["sensors"]) == {"l0", "l1"} for m in by_board["left"])
    assert all(set(m["sensors"]) == {"r0", "r3"} for m in by_board["right"])
    assert any(m["sensors"]["r3"]["contact"] for m in by_board["right"])
    assert not any(m["sensors"]["r0"]["contact"] for m in by_board["right"])
    info, msgs = read_recording(rec)
    assert {"/capskin/left/device", "/capskin/right/device"} <= {m.topic for m in msgs}
    assert {"board:left", "board:right"} <= set(info.metadata)
