"""`capskin flash`: install the firmware and the board configuration on a MicroPython board."""

from __future__ import annotations

import argparse
import sys

from capskin.flash import board_json
from capskin.flash.board import FlashError
from capskin.flash.flow import flash


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "flash",
        help="install firmware and configuration on a board",
        description="Compile firmware/ with mpy-cross, copy it with mpremote (staged, verified, then "
        "switched), write /capskin_board.json, reset, and check the board's hello.",
    )
    p.add_argument(
        "--port",
        help="serial port or URL (default: the --config board's `port`, else the one board found)",
    )
    p.add_argument("--config", help="daemon TOML (its [[boards]]) or a board JSON file to write to the board")
    p.add_argument("--board", help="which [[boards]] entry of the TOML (by name) when it has several")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="list what would be copied (also without a board: then it says what it could not check)",
    )
    p.add_argument(
        "--config-only", action="store_true", help="write only the configuration, keep the firmware"
    )
    p.add_argument(
        "--stay-in-repl",
        action="store_true",
        help="after --dry-run (or a failure) leave the board at the REPL instead of restarting its firmware",
    )
    p.add_argument("--hello-timeout", type=float, default=10.0, help="seconds to wait for hello after reset")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        cfg = board_json.load(args.config, args.board) if args.config else None
        port = args.port or (board_json.configured_port(args.config, args.board) if args.config else None)
        flash(
            port,
            cfg,
            dry_run=args.dry_run,
            config_only=args.config_only,
            stay_in_repl=args.stay_in_repl,
            hello_timeout_s=args.hello_timeout,
        )
    except FlashError as exc:
        print(f"capskin flash: {exc}", file=sys.stderr)
        return 1
    return 0
