"""`capskin board status|start|stop|reset`: what runs on a board's port, and bring its firmware back;
`capskin board serve`: the firmware on this Linux board (its own module, board_serve.py)."""

from __future__ import annotations

import argparse
import sys

from capskin.flash import board_json
from capskin.flash.board import FlashError, find_port

ACTIONS = ("status", "start", "stop", "reset")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "board",
        help="status, start, stop or reset the firmware on a board; serve it on a Linux board",
        description="status: what answers on the port (the capskin firmware, a MicroPython REPL, "
        "nothing). start: run the firmware from the REPL (after `capskin flash --stay-in-repl` or "
        "`board stop`). stop: end the firmware's loop, leaving the REPL (for mpremote). reset: "
        "stop and soft-reset, so the firmware starts afresh. serve: run the firmware on this Linux "
        "board (FDC2214 on /dev/i2c-N) and serve it on a pty or TCP.",
    )
    port_options = argparse.ArgumentParser(add_help=False)
    port_options.add_argument(
        "--port", help="serial port or URL (default: the --config board's `port`, else the one found)"
    )
    port_options.add_argument("--config", help="daemon TOML whose board's `port` to use")
    port_options.add_argument(
        "--board", help="which [[boards]] entry of the TOML (by name) when it has several"
    )
    port_options.add_argument(
        "--hello-timeout", type=float, default=10.0, help="seconds to wait for hello after start"
    )
    sub = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    helps = {
        "status": "what answers on a board's port",
        "start": "run the firmware from the REPL",
        "stop": "end the firmware's loop, leaving the REPL",
        "reset": "stop and soft-reset: the firmware starts afresh",
    }
    for action in ACTIONS:
        a = sub.add_parser(action, parents=[port_options], help=helps[action])
        a.set_defaults(func=run)
    from capskin.cli import board_serve

    board_serve.register(sub)


def run(args: argparse.Namespace) -> int:
    from capskin.flash import control

    try:
        port = args.port or (board_json.configured_port(args.config, args.board) if args.config else None)
        port = port or find_port()
        if args.action == "status":
            st = control.status(port)
            print(st.text)
            return 0 if st.running else 1
        if args.action == "start":
            print(control.start(port, args.hello_timeout))
        elif args.action == "stop":
            print(control.stop(port))
        else:
            print(control.reset(port, args.hello_timeout))
    except FlashError as exc:
        print(f"capskin board: {exc}", file=sys.stderr)
        return 1
    return 0
