"""`capskin flash` end to end against the virtual board's pty, with the real mpremote and mpy-cross."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest
import serial
from capskin.flash import board as board_mod
from capskin.flash import build, install
from capskin.flash.board import BoardInfo, FlashError
from capskin.flash.flow import flash
from capskin.sim.virtual_board import VirtualBoard, firmware_files

TOML = """
[[boards]]
name = "arm"
port = "sim"
[boards.params]
alpha_ff = 700
[[boards.sensors]]
name = "upper"
channel = 0
[[boards.sensors]]
name = "fore"
channel = 1
l_nh = 18000
c_tank_ff = 47000
"""


def capskin(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    """`capskin ...`; flash gets a hello timeout for a loaded CI machine (the board boots in wasm)."""
    extra = ["--hello-timeout", "60"] if args[0] == "flash" else []
    return subprocess.run(
        [sys.executable, "-m", "capskin", *args, *extra], capture_output=True, text=True, timeout=timeout
    )


def board_eval(port: str, expr: str) -> str:
    r = subprocess.run(
        [sys.executable, "-m", "mpremote", "connect", port, "exec", f"print({expr})"],
        capture_output=True,
        text=True,
        timeout=90,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_flash_a_blank_board_then_config_only(tmp_path: Path):
    cfg = tmp_path / "capskin.toml"
    cfg.write_text(TOML)
    with VirtualBoard(files={}, fast=True) as board:
        board.wait_for_mode("repl")
        dry = capskin("flash", "--port", board.port, "--dry-run", "--config", str(cfg))
        assert dry.returncode == 0, dry.stderr
        assert "would copy /main.py" in dry.stdout and "would copy /wire.mpy" in dry.stdout
        assert "would copy /capskin_board.json" in dry.stdout
        assert board_eval(board.port, "'main.py' in __import__('os').listdir('/')") == "False"

        r = capskin("flash", "--port", board.port, "--config", str(cfg))
        assert r.returncode == 0, r.stderr + r.stdout
        assert "board says hello: firmware 0.1.0, board 'arm'" in r.stdout
        board.wait_for_mode("app")

        # What is on the board now: .mpy modules, main.py source, no staging left, hashes recorded.
        r = capskin(
            "flash",
            "--port",
            board.port,
            "--config-only",
            "--config",
            str(cfg),
            "--dry-run",
            "--stay-in-repl",
        )
        assert r.returncode == 0, r.stderr  # stops the firmware (via `stop`), lists, stays at the REPL
        assert "restarted" not in r.stdout
        assert f"`capskin board start --port {board.port}` starts the firmware" in r.stdout
        board.wait_for_mode("repl")
        names = json.loads(board_eval(board.port, "__import__('json').dumps(__import__('os').listdir('/'))"))
        assert ".capskin_stage" not in names and "main.py" in names and "wire.mpy" in names
        assert "wire.py" not in names
        manifest = json.loads(board_eval(board.port, "open('/capskin_manifest.json').read()"))
        local_main = hashlib.sha256(firmware_files()["/main.py"]).hexdigest()
        assert manifest["files"]["/main.py"] == local_main
        on_board = json.loads(board_eval(board.port, "open('/capskin_board.json').read()"))
        assert on_board["board"] == "arm" and on_board["params"] == {"alpha_ff": 700}
        assert [c["name"] for c in on_board["channels"]] == ["upper", "fore", "ch2", "ch3"]
        assert on_board["channels"][1]["c_tank_ff"] == 47000

        # --config-only: a new configuration, firmware untouched, the board restarts with it.
        cfg.write_text(TOML.replace('name = "arm"', 'name = "arm2"'))
        r = capskin("flash", "--port", board.port, "--config-only", "--config", str(cfg))
        assert r.returncode == 0, r.stderr + r.stdout
        assert "board 'arm2'" in r.stdout and "staged /main.py" not in r.stdout


def test_a_board_with_old_sources_gets_them_replaced_not_shadowed():
    files = firmware_files()
    files["/capskin_version.py"] = b'FIRMWARE_VERSION = "0.0.1-old"\n'
    with VirtualBoard(files=files, fast=True) as board:
        board.wait_for_mode("app")
        r = capskin("flash", "--port", board.port)
        assert r.returncode == 0, r.stderr + r.stdout
        assert "firmware 0.1.0" in r.stdout  # the old .py would have shadowed the new .mpy


def test_a_bad_board_file_on_the_board_fails_the_flash_naming_the_field():
    """The firmware flashes and runs, but the board file already on the board has a bad field: the
    firmware uses the default and reports it after every hello; flash says so and exits 1."""
    files = firmware_files()
    files["/capskin_board.json"] = json.dumps({"period_us": "fast"}).encode()
    with VirtualBoard(files=files, fast=True) as board:
        board.wait_for_mode("app")
        check = install.read_hello(board.port, 60)  # a host connecting after the boot sees it too
        assert any("period_us" in p for p in check.problems()), check.problems()
        r = capskin("flash", "--port", board.port)
        assert r.returncode == 1, r.stdout + r.stderr
        assert "board says hello: firmware 0.1.0" in r.stdout
        assert "installed and running, but the board reports: fault config/config" in r.stderr
        assert "period_us" in r.stderr


def test_dry_run_restarts_the_firmware_it_stopped():
    with VirtualBoard(fast=True) as board:
        board.wait_for_mode("app")
        r = capskin("flash", "--port", board.port, "--dry-run")
        assert r.returncode == 0, r.stderr
        assert "would copy /main.py" in r.stdout and "restarted the firmware" in r.stdout
        board.wait_for_mode("app", timeout_s=60)
        with serial.serial_for_url(board.port, timeout=0.05) as ser:
            hello = install.read_hello(board.port, 60).hello  # the firmware answers again
        assert hello.fw_version == "0.1.0" and ser is not None


def test_a_damaged_copy_switches_nothing_in_and_names_the_file():
    """The staged wire.mpy is damaged between copy and hash check: nothing switched, old firmware back."""
    files = firmware_files()
    files["/capskin_version.py"] = b'FIRMWARE_VERSION = "0.0.1-old"\n'
    damaged = []

    def damage(transport, item):
        if item.dest == "/wire.mpy":
            transport.exec(f"f = open('{install.STAGE}/wire.mpy', 'ab')\nf.write(b'x')\nf.close()")
            damaged.append(item.dest)

    with VirtualBoard(files=files, fast=True) as board:
        board.wait_for_mode("app")
        said = []
        with pytest.raises(FlashError) as err:
            flash(board.port, None, say=said.append, hello_timeout_s=60, after_copy=damage)
        assert damaged == ["/wire.mpy"]
        assert "copy of /wire.mpy failed: board has SHA-256" in str(err.value)
        assert "old firmware is untouched" in str(err.value)
        assert any("restarted the firmware" in line for line in said)
        board.wait_for_mode("app", timeout_s=60)
        assert install.read_hello(board.port, 60).hello.fw_version == "0.0.1-old"
        transport, was_running = board_mod.connect(board.port)
        try:
            names = json.loads(transport.exec("import os, json; print(json.dumps(os.listdir('/')))"))
            version = transport.exec("print(open('/capskin_version.py').read())").decode()
        finally:
            transport.exit_raw_repl()
            transport.close()
    assert was_running
    assert ".capskin_stage" not in names and "wire.mpy" not in names and "wire.py" in names
    assert "capskin_manifest.json" not in names and "0.0.1-old" in version


def test_no_board_on_the_port_is_a_clear_error(tmp_path: Path):
    r = capskin("flash", "--port", str(tmp_path / "ttyNOPE"))
    assert r.returncode == 1
    assert r.stderr.startswith("capskin flash: cannot open") and "ttyNOPE" in r.stderr


def test_bad_config_is_rejected_before_touching_the_board(tmp_path: Path):
    bad = tmp_path / "board.json"
    bad.write_text(json.dumps({"board": "x", "chips": [{"address": 7}]}))
    r = capskin("flash", "--port", "/dev/null", "--config", str(bad))
    assert r.returncode == 1
    assert "chips[0].address" in r.stderr


def info(version=(1, 27, 0), mpy=774, free=2_000_000) -> BoardInfo:
    return BoardInfo(version, mpy, "rp2", "Raspberry Pi Pico with RP2040", free)


def test_version_and_space_checks():
    build.check_board(info())
    with pytest.raises(FlashError, match="unsupported MicroPython 1.19.1"):
        build.check_board(info(version=(1, 19, 1), mpy=6))
    items = [build.Item("/a.mpy", b"x" * 50_000, "a.py")]
    build.check_space(items, info())
    with pytest.raises(FlashError, match="not enough flash: .* needs 66384 bytes .* has 30000"):
        build.check_space(items, info(free=30_000))


def test_arch_from_mpy_field():
    assert info(mpy=774).arch is None  # the wasm port: no native emitter
    assert info(mpy=774 | (4 << 10)).arch == "armv6m"  # RP2040
    assert info(mpy=774 | (10 << 10)).arch == "xtensawin"  # ESP32
    compiled = build.build(info(mpy=774 | (4 << 10)))
    assert compiled[-1].dest == "/main.py"
    assert all(i.data[:2] == b"M\x06" for i in compiled if i.dest.endswith(".mpy"))
