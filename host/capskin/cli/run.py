"""`capskin run`: the live daemon (boards -> decisions -> recording and streams).

With no port the board is simulated: the real firmware on a VirtualBoard (`--scenario` drives it).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys

from capskin.cli.output_flags import add_output_flags, with_output_flags
from capskin.config import Config, ConfigError, default_config, load_config
from capskin.config.schema import require_boards


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run the daemon against one or more boards (default: simulated)")
    p.add_argument("--config", metavar="FILE", help="TOML configuration (default: built-in, one board)")
    p.add_argument(
        "--port",
        action="append",
        default=[],
        metavar="URL",
        help="board port or pyserial URL (/dev/ttyACM0, socket://host:port); repeat for boards in order; "
        "without it the board is simulated",
    )
    p.add_argument("--record", metavar="FILE.mcap", default="", help="record to an MCAP file")
    p.add_argument(
        "--profile",
        choices=["capskin", "ros2"],
        default="capskin",
        help="recording layout: capskin (CBOR + JSON channels) or ros2 (ros2msg schemas, cdr: a ROS 2 bag)",
    )
    p.add_argument("--no-status", action="store_true", help="no live status line on stderr")
    p.add_argument(
        "--view",
        action="store_true",
        help="a live per-sensor table in the terminal instead of the status line",
    )
    p.add_argument("--log-level", choices=["debug", "info", "warning", "error"], help="overrides the config")
    p.add_argument(
        "--seconds",
        type=float,
        default=0.0,
        help="stop after this long (0 = until Ctrl-C); with a simulated board, simulated seconds",
    )
    add_output_flags(p, "one JSON object per frame on stdout")
    sim = p.add_argument_group("simulated board (no --port)")
    sim.add_argument(
        "--scenario", help="skin scenario driving it (see `capskin score --list`); ends the run when over"
    )
    sim.add_argument("--seed", type=int, default=0, help="scenario random seed")
    sim.add_argument("--fast", action="store_true", help="simulated time as fast as it goes, not wall time")
    sim.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second (paced)")
    p.set_defaults(func=run)


def resolve(args: argparse.Namespace) -> Config:
    """Config with --port and output flags applied (pure; raises ConfigError)."""
    cfg = require_boards(load_config(args.config)) if args.config else default_config()
    if len(args.port) > len(cfg.boards):
        raise ConfigError(
            cfg.source, "boards", f"{len(args.port)} --port given, config has {len(cfg.boards)} board(s)"
        )
    boards = list(cfg.boards)
    for i, url in enumerate(args.port):
        boards[i] = dataclasses.replace(boards[i], port=url)
    return with_output_flags(dataclasses.replace(cfg, boards=tuple(boards)), args)


def run(args: argparse.Namespace) -> int:
    from capskin.sim.simboard import plan_sim

    try:
        cfg, plan = plan_sim(resolve(args), args.scenario, args.seed, own_config=bool(args.config))
        if args.speed <= 0:
            raise ConfigError("--speed", "", f"{args.speed} is not positive")
        if args.profile != "capskin" and not (args.record or cfg.outputs.record.path):
            raise ConfigError(
                "--profile", "", "needs a recording (--record FILE.mcap or [outputs.record] path)"
            )
    except ConfigError as exc:
        print(f"capskin run: {exc}", file=sys.stderr)
        return 2
    except KeyError as exc:
        print(f"capskin run: {exc.args[0]}", file=sys.stderr)
        return 2
    level = (args.log_level or cfg.log_level).upper()
    console = None
    if args.view:  # the log prints above the live table, through the same console
        from rich.console import Console
        from rich.logging import RichHandler

        console = Console(stderr=True)
        handler = RichHandler(console=console, show_path=False, markup=False, rich_tracebacks=False)
        logging.basicConfig(level=level, format="%(name)s: %(message)s", handlers=[handler])
    else:
        logging.basicConfig(
            level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", stream=sys.stderr
        )
    if plan is None:
        return _daemon(cfg, args, console=console)
    from capskin.sim.simboard import SimBoard, with_port
    from capskin.sim.virtual_board import VirtualBoardError

    sim = SimBoard(plan, fast=args.fast, speed=args.speed)
    try:
        sim.__enter__()
    except (VirtualBoardError, OSError) as exc:
        sim.__exit__()
        print(f"capskin run: simulated board: {exc}", file=sys.stderr)
        return 1
    try:
        print(f"capskin run: simulated board {sim.describe()}", file=sys.stderr)
        cfg = with_port(cfg, plan.index, sim.port)
        arm = {cfg.boards[plan.index].name: sim.joint_angles_rad} if cfg.joints.source == "sim" else {}
        name = cfg.boards[plan.index].name
        rc = _daemon(
            cfg,
            args,
            console=console,
            device_joints=arm,
            until=sim.done,
            stop_clock="board",
            board_notes={name: sim.note},
        )
    finally:
        sim.__exit__()
    if sim.board.error is not None:
        print(f"capskin run: {sim.board.error}", file=sys.stderr)
        return 1
    return rc


def _daemon(cfg: Config, args: argparse.Namespace, console=None, **sim) -> int:
    from capskin.app.daemon import Daemon

    d = Daemon(
        cfg,
        record_path=args.record,
        record_profile=args.profile,
        status=not args.no_status,
        stop_after_s=args.seconds,
        view=args.view,
        console=console,
        **sim,
    )
    try:
        d.build()
    except (OSError, ValueError) as exc:
        print(f"capskin run: {exc}", file=sys.stderr)
        return 2
    return d.run()
