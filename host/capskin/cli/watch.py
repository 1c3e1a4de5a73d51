"""`capskin watch [KEY_PATTERN]`: the live view of every robot publishing under a Zenoh key pattern."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from capskin.config import ConfigError, load_config
from capskin.config.fields import ENDPOINT_RE
from capskin.config.schema import ZenohConfig


def register(subparsers) -> None:
    p = subparsers.add_parser("watch", help="live view of the skins publishing on Zenoh ([outputs.zenoh])")
    p.add_argument(
        "pattern", nargs="?", default="capskin/**", help="Zenoh key expression (default capskin/**)"
    )
    p.add_argument("--config", metavar="FILE", help="take the Zenoh session from this file's [zenoh]")
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to (default tcp/127.0.0.1:7447, a router on this PC); repeatable",
    )
    p.add_argument(
        "--every-s", type=float, default=0.5, help="at most one line per board this often (0: each)"
    )
    p.add_argument("--silent-s", type=float, default=2.0, help="a board quiet this long is shown SILENT")
    p.add_argument("--view", action="store_true", help="the live table of `capskin run --view` (rich)")
    p.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0 = until Ctrl-C)")
    p.set_defaults(func=run)


def session_config(args: argparse.Namespace) -> ZenohConfig:
    """[zenoh] of --config (or the defaults), with --connect instead of its endpoints. Pure."""
    z = load_config(args.config).zenoh if args.config else ZenohConfig()
    for e in args.connect:
        if not ENDPOINT_RE.match(e):
            raise ConfigError("--connect", "", f"{e!r} is not a Zenoh endpoint (e.g. tcp/127.0.0.1:7447)")
    if args.connect:
        if z.config_file:
            raise ConfigError(
                "--connect", "", "not with a [zenoh] config_file (the Zenoh file is used whole)"
            )
        z = dataclasses.replace(z, connect=tuple(args.connect), listen=())
    return z


def run(args: argparse.Namespace) -> int:
    import zenoh

    from capskin.app.watch import WatchView
    from capskin.ros2 import session

    try:
        z = session_config(args)
        zenoh.KeyExpr(args.pattern)
    except ConfigError as exc:
        print(f"capskin watch: {exc}", file=sys.stderr)
        return 2
    except (zenoh.ZError, ValueError) as exc:
        print(f"capskin watch: {args.pattern!r} is not a Zenoh key expression: {exc}", file=sys.stderr)
        return 2
    try:
        s = session.acquire(z)
    except OSError as exc:
        print(f"capskin watch: {exc}", file=sys.stderr)
        return 1
    view = WatchView(args.silent_s)
    live = None
    if args.view:
        from capskin.app.view import LiveView

        live = LiveView(every_s=max(args.every_s, 0.05))
    sub = s.declare_subscriber(args.pattern)
    start = last_print = time.monotonic()
    try:
        while not args.seconds or time.monotonic() - start < args.seconds:
            n = 0
            while (sample := sub.try_recv()) is not None:
                view.feed(str(sample.key_expr), sample.payload.to_bytes(), time.monotonic())
                n += 1
            now = time.monotonic()
            if live is not None:
                live.update(*view.table(now))
            elif now - last_print >= args.every_s:
                for line in view.lines(now):
                    print(line, flush=True)
                last_print = now
            if n == 0:
                time.sleep(0.01)
    except KeyboardInterrupt:
        pass
    finally:
        if live is not None:
            live.close()
        sub.undeclare()
        session.release(z)
    if view.n_bad:
        print(f"capskin watch: {view.n_bad} unreadable decision records skipped", file=sys.stderr)
    return 0
