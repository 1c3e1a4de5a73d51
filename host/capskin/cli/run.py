"""`capskin run`: the live daemon (boards -> decisions -> recording and streams)."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys

from capskin.config import ConfigError, default_config, load_config


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the daemon against one or more boards")
    p.add_argument("--config", metavar="FILE", help="TOML configuration (default: built-in, one board)")
    p.add_argument(
        "--port",
        action="append",
        default=[],
        metavar="URL",
        help="board port or pyserial URL (/dev/ttyACM0, socket://host:port); repeat for boards in order",
    )
    p.add_argument("--record", metavar="FILE.mcap", default="", help="record to an MCAP file")
    p.add_argument("--jsonl", action="store_true", help="one JSON object per frame on stdout")
    p.add_argument("--no-status", action="store_true", help="no live status line on stderr")
    p.add_argument("--log-level", choices=["debug", "info", "warning", "error"], help="overrides the config")
    p.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0 = until Ctrl-C)")
    p.set_defaults(func=run)


def resolve(args: argparse.Namespace):
    """Config with --port overrides applied (pure; raises ConfigError)."""
    cfg = load_config(args.config) if args.config else default_config()
    if len(args.port) > len(cfg.boards):
        raise ConfigError(
            cfg.source, "boards", f"{len(args.port)} --port given, config has {len(cfg.boards)} board(s)"
        )
    boards = list(cfg.boards)
    for i, url in enumerate(args.port):
        boards[i] = dataclasses.replace(boards[i], port=url)
    return dataclasses.replace(cfg, boards=tuple(boards))


def run(args: argparse.Namespace) -> int:
    try:
        cfg = resolve(args)
    except ConfigError as exc:
        print(f"capskin run: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(
        level=(args.log_level or cfg.log_level).upper(),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    simulated = [b.name for b in cfg.boards if b.port in ("", "sim")]
    if simulated:
        print(
            f"capskin run: board {simulated[0]} has no port and no simulated board is available yet; "
            "give --port URL (e.g. /dev/ttyACM0 or socket://127.0.0.1:PORT)",
            file=sys.stderr,
        )
        return 2
    from capskin.link.daemon import Daemon

    d = Daemon(
        cfg, record_path=args.record, jsonl=args.jsonl, status=not args.no_status, stop_after_s=args.seconds
    )
    try:
        d.build()
    except (OSError, ValueError) as exc:
        print(f"capskin run: {exc}", file=sys.stderr)
        return 2
    return d.run()
