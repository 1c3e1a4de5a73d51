"""`capskin board ...`: commands about one board. Each sub-command is a module of its own in
SUBCOMMANDS with `register(subparsers)` (as the top-level COMMANDS table)."""

from __future__ import annotations

import argparse
import importlib

SUBCOMMANDS = ["board_serve"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("board", help="commands about a board (serve: the firmware on a Linux board)")
    sub = p.add_subparsers(dest="board_command", required=True, metavar="SUBCOMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"capskin.cli.{name}").register(sub)
