"""The built-in virtual board's death (its Node process killed) is a replugged board, not the end
of `capskin run`: unknown records while it is gone, then frames again from the restarted firmware."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

from support.daemon_process import CLI, stop

DEADLINE_S = 240.0  # generous: two firmware boots on a loaded 2-core machine


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out += [int(x) for x in text]
    return out


def _node_child(pid: int) -> int:
    for child in _children(pid):
        if "node" in Path(f"/proc/{child}/cmdline").read_bytes().decode(errors="replace"):
            return child
    raise AssertionError("no node child process (the virtual board)")


def test_killed_virtual_board_is_restarted_and_frames_resume():
    p = subprocess.Popen(
        CLI + ["run", "--scenario", "demo", "--jsonl", "--no-status"],  # paced: 45 s of scenario
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        end = time.monotonic() + DEADLINE_S
        records: list[dict] = []
        while time.monotonic() < end and sum("link" not in r for r in records) < 50:
            line = p.stdout.readline()
            assert line, "capskin run ended before its first frames"
            records.append(json.loads(line))
        os.kill(_node_child(p.pid), signal.SIGKILL)  # the board's process, started by this test's child
        killed_at = len(records)
        while time.monotonic() < end:
            line = p.stdout.readline()
            assert line, "capskin run ended when its virtual board died"
            records.append(json.loads(line))
            after = records[killed_at:]
            first_unknown = next((i for i, r in enumerate(after) if "link" in r), None)
            if first_unknown is not None and sum("link" not in r for r in after[first_unknown:]) >= 50:
                break
        else:
            raise AssertionError("no frames after the restart")
    finally:
        out, err = stop(p, signal.SIGINT)
    assert p.returncode == 0, err[-3000:]
    assert "restarting it" in err
    assert "restart failed" not in err, err[-3000:]  # the first restart works (a retry hid a failing one)
    unknown = [r for r in records[killed_at:] if "link" in r]
    assert unknown and all(
        s["mode"] == "unknown" and s["degraded"] for r in unknown for s in r["sensors"].values()
    )
