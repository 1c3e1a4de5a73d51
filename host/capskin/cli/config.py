"""`capskin config`: check a configuration file or print the commented example."""

from __future__ import annotations

import argparse
import sys

from capskin.config import EXAMPLE_TOML, ConfigError, load_config
from capskin.config.schema import require_boards


def register(subparsers) -> None:
    p = subparsers.add_parser("config", help="check a configuration file or print an example")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--check", metavar="FILE", help="validate FILE; exit 0 if it is good")
    g.add_argument("--example", action="store_true", help="print a commented default configuration")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.example:
        sys.stdout.write(EXAMPLE_TOML)
        return 0
    try:
        cfg = require_boards(load_config(args.check))
    except ConfigError as exc:
        print(f"capskin config: {exc}", file=sys.stderr)
        return 2
    n_sensors = len(cfg.sensor_names())
    print(
        f"{args.check}: ok ({len(cfg.boards)} board(s), {n_sensors} sensor(s), joints: {cfg.joints.source})"
    )
    return 0
