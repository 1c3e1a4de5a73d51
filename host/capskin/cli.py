"""The `capskin` command: thin sub-commands over the package."""

from __future__ import annotations

import argparse
import sys

from capskin import __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="capskin", description=__doc__)
    parser.add_argument("--version", action="version", version=f"capskin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="connect to a board (default: the simulated board) and process frames")
    run.add_argument("--port", help="serial port or pyserial URL; default: the simulated board")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "run":
        print("capskin run: no simulated board yet (foundation only)", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
