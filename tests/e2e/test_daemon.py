"""`capskin run` / `capskin replay` as real processes against a fake board on socket://127.0.0.1."""

from __future__ import annotations

import json
import signal
import subprocess
import time

from capskin.record.mcap_reader import read_recording
from support.daemon_process import CLI, frame_records, read_lines, stop, touch_pf
from support.example_config import example_with
from support.fake_board import FakeBoard

LINES_TIMEOUT_S = 30.0


def _start(fb: FakeBoard, tmp_path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        CLI + ["run", "--port", fb.url, "--no-status", "--jsonl", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_record_sigterm_then_replay_equals_live(tmp_path):
    rec = tmp_path / "live.mcap"
    with FakeBoard(touch_pf) as fb:
        p = _start(fb, tmp_path, "--record", str(rec))
        first = read_lines(p, 200, LINES_TIMEOUT_S)  # a few "unknown" records before the hello
        out, err = stop(p, signal.SIGTERM)
    assert p.returncode == 0, err
    everything = [json.loads(x) for x in first + out.splitlines()]
    live = frame_records(first + out.splitlines())
    assert len(live) >= 150 and any(m["sensors"]["s0"]["contact"] for m in live)
    assert any("link" in m for m in everything)  # unknown while the handshake ran
    info, msgs = read_recording(rec)
    assert not info.truncated  # SIGTERM closed the file cleanly (summary + footer)
    assert "config_toml" in info.metadata["run"] and info.metadata["board:board0"]["fw_version"] == "fake-0.1"
    topics = {m.topic for m in msgs}
    assert {"/capskin/board0/device", "/capskin/decisions", "/capskin/board0/link"} <= topics
    cmd = CLI + ["replay", str(rec), "--jsonl", "--no-progress"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    replayed = [json.loads(x) for x in r.stdout.splitlines()]
    assert replayed == everything  # same decisions and unknown records, same times, same order


def test_kill_9_while_recording_leaves_a_readable_file(tmp_path):
    rec = tmp_path / "killed.mcap"
    cfg = tmp_path / "c.toml"

    cfg.write_text(example_with(("flush_s = 1.0", "flush_s = 0.1")))
    with FakeBoard(touch_pf) as fb:
        p = _start(fb, tmp_path, "--config", str(cfg), "--record", str(rec))
        lines = read_lines(p, 100, LINES_TIMEOUT_S)
        time.sleep(0.3)  # > flush_s
        stop(p, signal.SIGKILL)
    assert len(lines) == 100
    info, msgs = read_recording(rec)
    assert info.truncated
    recorded = [m.json() for m in msgs if m.topic == "/capskin/decisions"]
    decided = [d["seq"] for d in recorded if "link" not in d]  # frame decisions (unknown ones have no seq)
    live_seqs = [m["seq"] for m in frame_records(lines)]
    assert decided[: len(live_seqs)] == live_seqs  # everything printed before the last flush is there
    r = subprocess.run(
        CLI + ["replay", str(rec), "--no-progress"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and "recording ends early" in r.stderr


def test_bad_config_and_sim_joints_without_scenario(tmp_path):

    bad = tmp_path / "bad.toml"
    bad.write_text("[[boards]]\nname = 'b'\n")
    r = subprocess.run(CLI + ["run", "--config", str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and f"{bad}: boards[0].sensors: a board needs at least one" in r.stderr
    sim = tmp_path / "sim.toml"
    sim.write_text(example_with(('source = "none"', 'source = "sim"')))
    r = subprocess.run(CLI + ["run", "--config", str(sim)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and 'joints.source: "sim" needs --scenario' in r.stderr
    r = subprocess.run(CLI + ["replay", str(tmp_path / "x.txt")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "expected .mcap or .csv" in r.stderr
