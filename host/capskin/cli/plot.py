"""`capskin plot FILE --out DIR`: Fig. 12/13-style PNGs from a recording or decisions file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("plot", help="figures from a recording (.mcap), decisions (.jsonl) or .csv")
    p.add_argument("file", type=Path, nargs="+", help=".mcap, .jsonl (capskin score --save) or .csv")
    p.add_argument("--out", type=Path, default=Path("out/figures"), help="directory for the PNGs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from capskin.plot.figures import plot_stream
    from capskin.record.decision_stream import read_stream

    for f in args.file:
        try:
            stream = read_stream(f)
        except (OSError, ValueError, KeyError) as exc:
            text = str(exc)  # most errors name the file already: name it once
            print(f"capskin plot: {text if str(f) in text else f'{f}: {text}'}", file=sys.stderr)
            return 2
        for p in plot_stream(stream, args.out):
            print(p)
    return 0
