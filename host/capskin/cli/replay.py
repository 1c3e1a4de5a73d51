"""`capskin replay FILE`: decisions from a recording (.mcap) or a CSV file, as the live daemon gives them.

MCAP: the recorded device payloads and joint samples go, in file order and with their arrival
times, through the same Pipeline as live, so the decisions equal the live ones. CSV (`t` s,
`cap_<name>` pF, `joint_<name>` rad): capskin.model.offline.OfflinePipeline runs the firmware's
standstill code in-process.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from typing import Any

from capskin.config import Config, ConfigError, default_config, load_config
from capskin.record.csv_reader import CsvError
from capskin.record.mcap_reader import RecordingError


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="decisions from a recording (.mcap) or CSV file")
    p.add_argument(
        "file", help="FILE.mcap, FILE.csv, or a ROS bag (FILE.bag, a ROS 2 bag directory, .db3, ROS 2 .mcap)"
    )
    p.add_argument("--config", metavar="FILE", help="configuration (sensors, joints, model thresholds)")
    p.add_argument("--jsonl", action="store_true", help="one JSON object per input sample on stdout")
    p.add_argument("--record", metavar="OUT.mcap", default="", help="write the replayed decisions to MCAP")
    p.add_argument(
        "--on-error",
        choices=["stop", "continue"],
        default="stop",
        help="malformed CSV row: stop (exit 1) or report it and go on",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=run)


def _emit(msg: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(msg, separators=(",", ":"), allow_nan=False) + "\n")


def replay_mcap(path: str, cfg: Config | None, jsonl: bool, record: str, progress: bool) -> int:
    from capskin.link.replay import replay_recording

    n, problem = replay_recording(path, cfg, _emit if jsonl else None, record, progress)
    if problem:
        print(
            f"capskin replay: {path}: recording ends early ({problem}); {n} frames replayed", file=sys.stderr
        )
    return 0


def replay_csv(path: str, cfg: Config, jsonl: bool, stop: bool, progress: bool) -> int:
    from capskin.link.replay import replay_csv_file

    def skipped(err: Exception) -> None:
        print(f"capskin replay: {err} (row skipped)", file=sys.stderr)

    n_errors = replay_csv_file(path, cfg, _emit if jsonl else None, stop, progress, on_bad_row=skipped)
    if n_errors:
        print(f"capskin replay: {path}: {n_errors} malformed row(s) skipped", file=sys.stderr)
    return 1 if n_errors and stop else 0


def replay_bag(path: str, cfg: Config, jsonl: bool, progress: bool) -> int:
    from capskin.link.replay import replay_bag_file

    n, bad = replay_bag_file(path, cfg, _emit if jsonl else None, progress)
    if bad:
        text = ", ".join(f"{k} {v}" for k, v in sorted(bad.items()))
        print(f"capskin replay: {path}: {n} samples replayed; messages skipped: {text}", file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level="WARNING", format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        cfg = load_config(args.config) if args.config else None
    except ConfigError as exc:
        print(f"capskin replay: {exc}", file=sys.stderr)
        return 2
    ext = os.path.splitext(args.file)[1].lower()
    progress = not args.no_progress
    from capskin.record.bag_reader import BagError, is_bag

    try:
        if is_bag(args.file):
            return replay_bag(args.file, cfg or default_config(), args.jsonl, progress)
        if ext == ".mcap":
            return replay_mcap(args.file, cfg, args.jsonl, args.record, progress)
        if ext == ".csv":
            return replay_csv(
                args.file, cfg or default_config(), args.jsonl, args.on_error == "stop", progress
            )
    except BagError as exc:
        print(f"capskin replay: {exc}", file=sys.stderr)
        return 2
    except (RecordingError, CsvError, ValueError) as exc:
        print(f"capskin replay: {exc}", file=sys.stderr)
        return 1
    print(
        f"capskin replay: {args.file}: unknown file type {ext!r} (expected .mcap or .csv, "
        "or a ROS bag: .bag, .db3, a bag directory)",
        file=sys.stderr,
    )
    return 2
