"""`capskin score`: run the scenarios (or a family's seeds) through capskin and baselines; print tables."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from capskin.outputs.progress import ProgressBar
from capskin.score.methods import METHODS
from capskin.score.runner import DEFAULT_METHODS, Row, run_scenario, seed_summary, table
from capskin.sim import families, scenarios


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "score",
        help="score capskin and baselines on simulated scenarios or scenario families",
        description="Scenarios:\n"
        + scenarios.describe()
        + "\n\nFamilies (--family NAME --seeds N):\n"
        + families.describe(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--list", action="store_true", help="list the scenarios and families, then exit")
    p.add_argument("--scenario", action="append", choices=scenarios.names(), help="repeatable; default: all")
    p.add_argument("--paper", action="store_true", help="only the paper's experiments (Figs. 12, 13)")
    p.add_argument("--family", choices=families.names(), help="randomised scenarios: one per seed 0..N-1")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--seeds",
        type=int,
        metavar="N",
        help="seeds 0..N-1: with --family the distributions; else per scenario how many meet the bounds",
    )
    p.add_argument(
        "--from-seeds", type=Path, metavar="FILE", help="with --family: the tables from a --seeds-out file"
    )
    p.add_argument("--first-seed", type=int, default=0, metavar="S", help="with --family: seeds S..S+N-1")
    p.add_argument(
        "--jobs", type=int, default=1, metavar="J", help="with --family: worker processes (0: one per CPU)"
    )
    p.add_argument("--method", action="append", choices=list(METHODS), help="repeatable; default: all")
    p.add_argument("--out", type=Path, help="also write the markdown table to this file")
    p.add_argument(
        "--seeds-out", type=Path, metavar="FILE", help="with --family: one JSON line per seed as it finishes"
    )
    p.add_argument("--save", type=Path, metavar="DIR", help="write each run's decisions as JSONL (for plot)")
    p.add_argument("--check", action="store_true", help="exit 1 if capskin misses a bound (family: a goal)")
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=run)


def list_text() -> str:
    return (
        "scenarios:\n"
        + scenarios.describe()
        + "\n\nfamilies (--family NAME --seeds N):\n"
        + families.describe()
    )


def run_family(args: argparse.Namespace) -> int:
    """`--family NAME --seeds N`: every method on seeds S..S+N-1, distributions and failing seeds."""
    from capskin.score import families as fam_score

    if args.jobs < 0:
        print(f"capskin score: --jobs {args.jobs}: need 0 (one per CPU) or more", file=sys.stderr)
        return 2
    methods = args.method or list(fam_score.FAMILY_METHODS)
    if args.from_seeds:
        return tables_from_seeds(args, methods)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    bar = None if args.no_progress else ProgressBar(len(seeds), f"score {args.family}", "seeds")
    start = time.monotonic()
    results = []
    lines = args.seeds_out.open("w", encoding="utf-8") if args.seeds_out else None
    for r in fam_score.run_family(args.family, seeds, methods, args.jobs):
        results.append(r)
        if lines:  # kept as they come: an interrupted run keeps what it measured
            lines.write(fam_score.seed_json(r) + "\n")
            lines.flush()
        if bar:
            bar.update(len(results))
    if lines:
        lines.close()
    if bar:
        bar.close()
    elapsed = time.monotonic() - start
    command = f"--seeds {args.seeds}" + (f" --first-seed {args.first_seed}" if args.first_seed else "")
    _print_family(
        args, results, methods, command, f"{len(results)} seeds, {elapsed:.0f} s with --jobs {args.jobs}"
    )
    missed, _ = fam_score.goal_failures(results)
    return 1 if args.check and missed else 0


def _print_family(
    args: argparse.Namespace, results: list, methods: list[str], command: str, note: str
) -> None:
    """The distributions, the README row per method, the failing seeds and how they were made."""
    from capskin.score import families as fam_score

    text = (
        fam_score.family_table(args.family, results, methods)
        + "\n\n"
        + fam_score.short_table(args.family, results, methods)
        + "\n\n"
        + fam_score.failing_seeds_text(results)
        + f"\n\n`capskin score --family {args.family} {command}` ({note})\n"
    )
    print(text, end="")
    if args.out:
        args.out.write_text(text, encoding="utf-8")


def tables_from_seeds(args: argparse.Namespace, methods: list[str]) -> int:
    """`--family F --from-seeds FILE`: the tables of the seeds a (possibly interrupted) run kept."""
    from capskin.score import families as fam_score

    try:
        with args.from_seeds.open(encoding="utf-8") as f:
            results = [r for r in fam_score.load_seeds(f) if r.family == args.family]
    except (OSError, ValueError) as exc:
        print(f"capskin score: {args.from_seeds}: {exc}", file=sys.stderr)
        return 2
    seeds = sorted(r.seed for r in results)
    span = f"seeds {seeds[0]}-{seeds[-1]}" if seeds else "no seeds"
    _print_family(args, results, methods, f"--from-seeds {args.from_seeds.name}", f"{len(results)} {span}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.list:
        print(list_text())
        return 0
    if args.seeds is not None and args.seeds < 1:
        print(f"capskin score: --seeds {args.seeds}: need at least 1", file=sys.stderr)
        return 2
    if args.family:
        if args.from_seeds:
            return run_family(args)
        if args.seeds is None:
            print("capskin score: --family needs --seeds N", file=sys.stderr)
            return 2
        return run_family(args)
    names = args.scenario or (scenarios.paper_names() if args.paper else scenarios.names())
    runs = len(names) * (args.seeds or 1)
    bar = None if args.no_progress else ProgressBar(runs, "score", "runs" if args.seeds else "scenarios")
    if args.seeds is not None:
        text, missed = seed_summary(names, range(args.seeds), progress=bar.update if bar else None)
        if bar:
            bar.close()
        print(text + f"\n\n`capskin score --seeds {args.seeds}` (capskin)")
        if args.out:
            args.out.write_text(text + "\n", encoding="utf-8")
        return 1 if args.check and missed else 0
    methods = args.method or list(DEFAULT_METHODS)
    rows: list[Row] = []
    for i, name in enumerate(names):
        r, streams = run_scenario(name, args.seed, methods)
        rows += r
        if bar:
            bar.update(i + 1)
        if args.save:
            from capskin.record.decision_stream import write_jsonl

            args.save.mkdir(parents=True, exist_ok=True)
            for m, stream in streams.items():
                write_jsonl(stream, args.save / f"{name}_{m}_seed{args.seed}.jsonl")
    if bar:
        bar.close()
    text = table(rows) + f"\n\n`capskin score` seed {args.seed}\n"
    print(text, end="")
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    failed = [r for r in rows if r.method == "capskin" and (r.failures or r.score is None)]
    if args.check and failed:
        print(f"capskin score: capskin misses its bounds on {len(failed)} scenario(s)", file=sys.stderr)
        return 1
    return 0
