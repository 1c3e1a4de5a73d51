"""`capskin recover FILE`: a recording cut by kill -9 or power loss rewritten into a complete MCAP."""

from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "recover", help="rewrite a recording cut short (kill -9, power loss) into a complete MCAP file"
    )
    p.add_argument("file", help="FILE.mcap as the daemon left it")
    p.add_argument("-o", "--output", metavar="OUT.mcap", help="where to write (default FILE.recovered.mcap)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from capskin.record.mcap_reader import RecordingError
    from capskin.record.recover import recover

    try:
        r = recover(args.file, args.output)
    except (RecordingError, OSError) as exc:
        print(f"capskin recover: {exc}", file=sys.stderr)
        return 1
    how = f"cut short ({r.problem})" if r.truncated else "complete already"
    print(
        f"capskin recover: {args.file} was {how}; {r.n_messages} messages written to {r.path}",
        file=sys.stderr,
    )
    return 0
