"""Plain `capskin run` as a new user types it: no arguments, and the `config --example` file."""

from __future__ import annotations

import json
import subprocess
import sys

CLI = [sys.executable, "-m", "capskin"]


def _run(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(CLI + args, capture_output=True, text=True, timeout=180)


def test_plain_run_starts_the_virtual_board_and_stops_after_seconds():
    r = _run(["run", "--seconds", "3", "--jsonl", "--no-status"])
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert "simulated board nobody near (until stopped) on /dev/" in r.stderr
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert lines, r.stderr[-2000:]  # the board connected and sent frames within 3 s of wall time
    assert set(lines[-1]["sensors"]) == {"s0", "s1", "s2", "s3"}  # the built-in default board
    assert not any(s["contact"] for m in lines for s in m["sensors"].values())  # nobody near


def test_run_with_the_example_config_file(tmp_path):
    example = _run(["config", "--example"])
    assert example.returncode == 0
    path = tmp_path / "capskin.toml"
    path.write_text(example.stdout)
    r = _run(["run", "--config", str(path), "--seconds", "3"])
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert "simulated board nobody near" in r.stderr
    assert "board0 " in r.stderr  # the status line's final state is written when the run ends


def test_run_with_the_live_view():
    r = _run(["run", "--view", "--seconds", "3"])
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    tail = r.stderr.rsplit("boards", 1)[-1]  # the final table (not a terminal: drawn once at the end)
    assert "board0" in tail and "sensors" in tail and all(f"s{k}" in tail for k in range(4))
