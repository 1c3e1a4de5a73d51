"""`capskin flash` end to end: reach the board, check it, build, install, reset, verify `hello`."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from capskin.flash import board as board_mod
from capskin.flash import build, install
from capskin.flash.board import FlashError
from capskin.paths import FIRMWARE_DIR


@dataclass
class FlashResult:
    port: str
    info: board_mod.BoardInfo | None
    items: list[build.Item]
    hello_fw: str | None = None
    seconds: float = 0.0


def flash(
    port: str | None,
    board_json: dict[str, Any] | None,
    *,
    dry_run: bool = False,
    config_only: bool = False,
    stay_in_repl: bool = False,
    firmware_dir: Path = FIRMWARE_DIR,
    say: install.Say = print,
    hello_timeout_s: float = 10.0,
    after_copy: install.CopyHook | None = None,
) -> FlashResult:
    """Install firmware (unless config_only) and configuration on the board at `port` (or the one found).

    A dry run, or a failure before the new files are switched in, leaves the board as it was:
    a firmware that was running is restarted (soft reset) unless `stay_in_repl`."""
    t0 = time.monotonic()
    if config_only and board_json is None:
        raise FlashError("--config-only needs a configuration: give --config FILE")
    version = build.firmware_version(firmware_dir)
    try:
        port = port or board_mod.find_port()
        transport, was_running = board_mod.connect(port)
    except FlashError as exc:
        if not dry_run:
            raise
        return _plan_without_board(port or "", board_json, config_only, firmware_dir, say, str(exc), t0)
    switched = False
    try:
        info = board_mod.probe(transport)
        say(
            f"board on {port}: MicroPython {info.version_text} ({info.platform}, {info.machine}), "
            f"mpy v{info.mpy_version[0]}.{info.mpy_version[1]}, {info.free_bytes} bytes free"
        )
        build.check_board(info)
        items = [] if config_only else build.build(info, firmware_dir)
        cfg = [install.config_item(board_json)] if board_json is not None else []
        build.check_space(items + cfg, info)
        if dry_run:
            _say_plan(cfg + items, info.arch, say)
            return FlashResult(port, info, items, None, time.monotonic() - t0)
        say(f"installing firmware {version}" if items else "installing the configuration")
        install.install(transport, items, board_json, None if config_only else version, say, after_copy)
        switched = True
        install.soft_reset(transport)
        transport = None
    finally:
        if transport is not None:
            _restore(transport, was_running and not stay_in_repl and not switched, say)
            if stay_in_repl and not switched:
                say(f"the board stays at the REPL: `capskin board start --port {port}` starts the firmware")
    check = install.read_hello(port, hello_timeout_s)
    if not config_only:
        install.check_hello(check, version)
    say(
        f"board says hello: firmware {check.hello.fw_version}, board {check.hello.board!r}, "
        f"{len(check.hello.channels)} channels ({check.seconds:.1f} s after reset)"
    )
    problems = check.problems()
    if problems:  # installed and running, but not as configured: a bring-up must not pass silently
        raise FlashError(
            f"firmware {check.hello.fw_version} is installed and running, but the board reports: "
            + "; ".join(problems)
            + " (fix the board file or the wiring, then `capskin flash --config-only`)"
        )
    return FlashResult(port, info, items, check.hello.fw_version, time.monotonic() - t0)


def _say_plan(items: list[build.Item], arch: str | None, say: install.Say) -> None:
    for item in items:
        size = f"{len(item.data)} bytes, sha256 {item.sha256[:12]}"
        say(f"would copy {item.dest} ({size}) from {item.source}")
    total = sum(len(i.data) for i in items)
    say(f"{len(items)} files, {total} bytes, staged beside the old firmware until the switch")
    if any(i.dest.endswith(".mpy") for i in items):
        mpy = f"compiled for mpy v{build.MPY_VERSION[0]}.{build.MPY_VERSION[1]}"
        say(f"{mpy}, -march={arch}" if arch else f"{mpy}, no -march (bytecode only, no native code)")


def _plan_without_board(
    port: str,
    board_json: dict[str, Any] | None,
    config_only: bool,
    firmware_dir: Path,
    say: install.Say,
    reason: str,
    t0: float,
) -> FlashResult:
    """`--dry-run` with no board to reach: the files it would copy, built as for an unknown board,
    and what only a board can tell."""
    say(f"dry run without a board ({reason})")
    items = [] if config_only else build.build(None, firmware_dir)
    cfg = [install.config_item(board_json)] if board_json is not None else []
    _say_plan(cfg + items, None, say)
    need = ".".join(map(str, build.MIN_VERSION))
    say(
        f"not checked without a board: its MicroPython version (needs {need} or newer with mpy "
        f"v{build.MPY_VERSION[0]}.{build.MPY_VERSION[1]}), its native arch (-march), its free flash, "
        "and the firmware's hello after the reset"
    )
    return FlashResult(port, None, items, None, time.monotonic() - t0)


def _restore(transport: Any, restart: bool, say: install.Say) -> None:
    """Leave the raw REPL; restart the firmware that ran before (nothing of it was changed)."""
    try:
        if restart:
            install.soft_reset(transport)
            say("restarted the firmware that was running (soft reset)")
        else:
            transport.exit_raw_repl()
            transport.close()
    except Exception as exc:  # noqa: BLE001 - best effort on the way out; the first error matters
        say(f"could not restore the board's previous state: {exc}")
