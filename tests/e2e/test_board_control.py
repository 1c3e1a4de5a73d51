"""A board that is not running capskin: what `capskin run` and `capskin board` say, and how the
firmware comes back (`capskin board start|stop|reset`); `flash --config` uses the file's port;
`flash --dry-run` without a board prints the plan. Against the virtual board and a silent pty."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from capskin.sim.virtual_board import VirtualBoard

CLI = [sys.executable, "-m", "capskin"]


def capskin(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def silent_port():
    """A pty nobody writes to: a port that sends nothing."""
    master, slave = os.openpty()
    yield os.ttyname(slave)
    os.close(master)
    os.close(slave)


def test_run_on_a_silent_port_says_no_bytes_and_what_to_do(silent_port):
    r = capskin("run", "--port", silent_port, "--seconds", "6")
    assert r.returncode == 0, r.stderr
    assert f"no bytes from {silent_port} in 3 s" in r.stderr and "capskin board status" in r.stderr
    assert r.stderr.count("no bytes from") == 1  # said once, not at every retry
    assert "board0 DOWN (no bytes)" in r.stderr  # the status line says it too


def test_board_status_on_a_silent_port(silent_port):
    r = capskin("board", "status", "--port", silent_port)
    assert r.returncode == 1 and f"no bytes from {silent_port}" in r.stdout


def test_stopped_firmware_is_named_by_run_and_brought_back_by_board_start():
    with VirtualBoard(fast=True) as board:
        board.wait_for_mode("app")
        port = board.port
        r = capskin("board", "status", "--port", port)
        assert r.returncode == 0 and "capskin firmware 0.1.0 running" in r.stdout, r.stdout + r.stderr
        r = capskin("board", "stop", "--port", port)
        assert r.returncode == 0 and "capskin firmware stopped" in r.stdout, r.stderr
        board.wait_for_mode("repl", timeout_s=30)
        r = capskin("run", "--port", port, "--seconds", "6")
        assert "a MicroPython REPL answers, not the capskin firmware" in r.stderr, r.stderr[-2000:]
        assert f"capskin board start --port {port}" in r.stderr
        assert "DOWN (at the MicroPython REPL)" in r.stderr
        r = capskin("board", "start", "--port", port, "--hello-timeout", "60")
        assert r.returncode == 0 and "started" in r.stdout, r.stderr
        board.wait_for_mode("app", timeout_s=30)
        r = capskin("board", "reset", "--port", port, "--hello-timeout", "60")
        assert r.returncode == 0 and "capskin firmware 0.1.0 running" in r.stdout, r.stderr
        r = capskin("board", "start", "--port", port)
        assert r.returncode == 0 and "already running" in r.stdout, r.stderr


def test_board_start_on_a_blank_board_says_the_firmware_is_missing():
    with VirtualBoard(files={}) as board:
        r = capskin("board", "status", "--port", board.port)
        assert r.returncode == 1 and "a MicroPython REPL answers" in r.stdout
        r = capskin("board", "start", "--port", board.port, "--hello-timeout", "3")
        assert r.returncode == 1 and "is the firmware installed? `capskin flash --port" in r.stderr


def test_flash_config_uses_the_files_port(tmp_path: Path):
    with VirtualBoard(fast=True) as board:
        board.wait_for_mode("app")
        toml = tmp_path / "capskin.toml"
        toml.write_text(
            f'[[boards]]\nname = "arm"\nport = "{board.port}"\n[[boards.sensors]]\nname = "s0"\nchannel = 0\n'
        )
        r = capskin("flash", "--config", str(toml), "--dry-run", "--config-only")
        assert r.returncode == 0, r.stderr
        assert f"board on {board.port}: MicroPython" in r.stdout
        assert "would copy /capskin_board.json" in r.stdout


def test_flash_dry_run_without_a_board_prints_the_plan(tmp_path: Path):
    r = capskin("flash", "--dry-run", "--port", str(tmp_path / "ttyNOPE"))
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "dry run without a board (cannot open" in out
    assert "would copy /main.py (" in out and "would copy /wire.mpy (" in out
    assert "compiled for mpy v6.3, no -march" in out
    assert "not checked without a board: its MicroPython version" in out and "free flash" in out
