"""`capskin sim`: a virtual board running the real firmware behind a pty, until Ctrl-C."""

from __future__ import annotations

import argparse
import sys
import time

from capskin.sim.virtual_board import ConstantSource, SkinSourceLike, VirtualBoard, VirtualBoardError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sim",
        help="start a virtual board (real firmware on MicroPython) on a pty",
        description="Runs firmware/ on MicroPython (WebAssembly under Node) with simulated FDC2214 chips "
        "driven by a skin scenario, and serves it on a pseudo-terminal: give the printed path to "
        "`capskin run --port`, `capskin flash --port` or `mpremote connect`.",
    )
    p.add_argument("--scenario", help="skin scenario (see `capskin score --list`); default: nobody near")
    p.add_argument("--seed", type=int, default=0, help="scenario random seed")
    p.add_argument("--fast", action="store_true", help="simulated time as fast as it goes, not wall time")
    p.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second (paced)")
    p.add_argument("--blank", action="store_true", help="a board with an empty filesystem (REPL only)")
    p.set_defaults(func=run)


def source_for(name: str | None, seed: int) -> SkinSourceLike:
    if name is None:
        return ConstantSource()
    from capskin.sim import scenarios

    return scenarios.get(name, seed)


def _reader_gone_check(stream):
    """A check that is true once the reading end of `stream` (a pipe) has closed (POLLERR)."""
    try:
        import select

        poll = select.poll()
        poll.register(stream.fileno(), select.POLLERR)
    except (AttributeError, OSError, ValueError):  # not a file (tests), or no poll: never gone
        return lambda: False
    return lambda: bool(poll.poll(0))


def run(args: argparse.Namespace) -> int:
    try:
        source = source_for(args.scenario, args.seed)
        board = VirtualBoard(source, files={} if args.blank else None, fast=args.fast, speed=args.speed)
        board.start()
    except KeyError as exc:
        print(f"capskin sim: {exc.args[0]}", file=sys.stderr)
        return 2
    except (VirtualBoardError, ValueError) as exc:
        print(f"capskin sim: {exc}", file=sys.stderr)
        return 1
    try:
        print(board.port, flush=True)
        print(f"capskin sim: virtual board on {board.port} ({board.mode}); Ctrl-C stops it", file=sys.stderr)
        gone = _reader_gone_check(sys.stdout)
        while board.error is None:
            if gone():  # `capskin sim | head -1`: the reader took the port and left
                return 0
            time.sleep(0.2)
        print(f"capskin sim: {board.error}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, BrokenPipeError):
        return 0
    finally:
        board.stop()
