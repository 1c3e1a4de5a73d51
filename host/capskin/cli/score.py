"""`capskin score`: run the scenarios through capskin and the two baselines; print the table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from capskin.score.methods import METHODS
from capskin.score.runner import DEFAULT_METHODS, Row, run_scenario, seed_summary, table
from capskin.sim import scenarios


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "score",
        help="score capskin and baselines on simulated scenarios",
        description="Scenarios:\n" + scenarios.describe(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", action="append", choices=scenarios.names(), help="repeatable; default: all")
    p.add_argument("--paper", action="store_true", help="only the paper's experiments (Figs. 12, 13)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--seeds",
        type=int,
        metavar="N",
        help="capskin on seeds 0..N-1: per scenario, how many meet the bounds",
    )
    p.add_argument("--method", action="append", choices=list(METHODS), help="repeatable; default: all")
    p.add_argument("--out", type=Path, help="also write the markdown table to this file")
    p.add_argument("--save", type=Path, metavar="DIR", help="write each run's decisions as JSONL (for plot)")
    p.add_argument("--check", action="store_true", help="exit 1 if capskin misses a bound")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    names = args.scenario or (scenarios.paper_names() if args.paper else scenarios.names())
    if args.seeds is not None:
        if args.seeds < 1:
            print(f"capskin score: --seeds {args.seeds}: need at least 1", file=sys.stderr)
            return 2
        text, missed = seed_summary(names, range(args.seeds))
        print(text + f"\n\n`capskin score --seeds {args.seeds}` (capskin)")
        if args.out:
            args.out.write_text(text + "\n", encoding="utf-8")
        return 1 if args.check and missed else 0
    methods = args.method or list(DEFAULT_METHODS)
    rows: list[Row] = []
    for name in names:
        r, streams = run_scenario(name, args.seed, methods)
        rows += r
        if args.save:
            from capskin.plot.stream import write_jsonl

            args.save.mkdir(parents=True, exist_ok=True)
            for m, stream in streams.items():
                write_jsonl(stream, args.save / f"{name}_{m}_seed{args.seed}.jsonl")
    text = table(rows) + f"\n\n`capskin score` seed {args.seed}\n"
    print(text, end="")
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    failed = [r for r in rows if r.method == "capskin" and (r.failures or r.score is None)]
    if args.check and failed:
        print(f"capskin score: capskin misses its bounds on {len(failed)} scenario(s)", file=sys.stderr)
        return 1
    return 0
