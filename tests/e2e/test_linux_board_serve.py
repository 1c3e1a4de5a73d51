"""`capskin board serve` (the firmware's App on CPython, smbus2 path, simulated chip) against
`capskin run --port`, over a TCP socket and over a pty: the same decisions as the virtual board
(real MicroPython) for the same scenario, frame by frame by device sequence number. Both boards
run in simulated time (--fast), so nothing here depends on the machine's speed."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "capskin"]
SCENARIO = "demo"  # a hand touches link1 at standstill from about 6 s (45 s, 10 ms period)
CONFIG = """
[[boards]]
name = "board0"
port = "{port}"
clock = "device"
[boards.params]
period_us = 10000
[[boards.sensors]]
name = "link1"
channel = 0
[[boards.sensors]]
name = "link2"
channel = 1
[joints]
source = "none"
"""


def _decisions(path) -> dict[int, dict]:
    return {m["seq"]: m["sensors"] for m in map(json.loads, path.read_text().splitlines())}


@pytest.fixture(scope="module")
def virtual_board_decisions(tmp_path_factory):
    d = tmp_path_factory.mktemp("vboard")
    cfg = d / "vb.toml"
    cfg.write_text(CONFIG.format(port=""))
    out = d / "vb.jsonl"
    with out.open("w") as f:
        r = subprocess.run(
            CLI + ["run", "--config", str(cfg), "--scenario", SCENARIO, "--fast", "--jsonl", "--no-status"],
            stdout=f,
            stderr=subprocess.PIPE,
            text=True,
            timeout=900,
        )
    assert r.returncode == 0, r.stderr[-2000:]
    return _decisions(out)


def _serve_and_run(tmp_path, serve_args: list[str], port_of) -> dict[int, dict]:
    serve = subprocess.Popen(
        CLI + ["board", "serve", "--simulate", SCENARIO, "--fast", *serve_args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    run = None
    try:
        printed = serve.stdout.readline().strip()
        assert printed, serve.stderr.read()
        cfg = tmp_path / "lx.toml"
        cfg.write_text(CONFIG.format(port="unused"))
        out = tmp_path / "lx.jsonl"
        with out.open("w") as f:
            run = subprocess.Popen(
                CLI + ["run", "--config", str(cfg), "--port", port_of(printed), "--jsonl", "--no-status"],
                stdout=f,
                stderr=subprocess.PIPE,
                text=True,
            )
            assert serve.wait(timeout=900) == 0, serve.stderr.read()[-2000:]  # the scenario is over
            run.send_signal(signal.SIGINT)
            _, err = run.communicate(timeout=60)
        assert run.returncode == 0, err[-2000:]
        assert "connected: capskin firmware" in err
        return _decisions(out)
    finally:
        for p in (serve, run):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=10)


def _same_decisions(linux: dict[int, dict], vboard: dict[int, dict]) -> None:
    common = sorted(set(linux) & set(vboard))
    assert len(common) > 4000, (len(linux), len(vboard))  # 45 s at 100 Hz, less what preceded a host
    assert [s for s in common if linux[s] != vboard[s]] == []
    touched = [s for s in common if linux[s]["link1"]["contact"]]
    assert touched and not any(linux[s]["link2"]["contact"] for s in common if s < 2500)


def test_board_serve_over_tcp_gives_the_virtual_boards_decisions(tmp_path, virtual_board_decisions):
    linux = _serve_and_run(tmp_path, ["--tcp", "0"], lambda url: url)
    _same_decisions(linux, virtual_board_decisions)


def test_board_serve_over_a_pty_symlink_gives_the_virtual_boards_decisions(tmp_path, virtual_board_decisions):
    link = tmp_path / "capskin-board0"
    linux = _serve_and_run(tmp_path, ["--link", str(link)], lambda path: str(link))
    _same_decisions(linux, virtual_board_decisions)
    assert not link.exists()  # the symlink goes with the service


def test_board_serve_names_a_missing_bus_and_refuses_a_bad_tcp_port():
    r = subprocess.run(CLI + ["board", "serve", "--bus", "250"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "/dev/i2c-250 does not exist" in r.stderr
    r = subprocess.run(CLI + ["board", "serve", "--tcp", "x:y"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--tcp 'x:y'" in r.stderr
