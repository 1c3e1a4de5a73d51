"""`capskin replay FILE`: decisions from a recording (.mcap) or a CSV file, as the live daemon gives them.

MCAP: the recorded device payloads and joint samples go, in file order and with their arrival
times, through the same Pipeline as live, so the decisions equal the live ones. CSV (`t` s,
`cap_<name>` pF, `joint_<name>` rad): capskin.pipeline.offline.OfflinePipeline runs the firmware's
standstill code in-process.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from capskin.cli.output_flags import add_output_flags, with_output_flags
from capskin.config import Config, ConfigError, load_config
from capskin.outputs.streams import JsonLines
from capskin.record.csv_reader import CsvError
from capskin.record.mcap_reader import RecordingError

log = logging.getLogger(__name__)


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
    play = "play back (.mcap): the recorded messages to live outputs, in time"
    p.add_argument("--play", action="store_true", help="publish the recording to the outputs in time")
    add_output_flags(p, None, play + " (--jsonl: JSON lines)")
    p.add_argument("--rate", type=float, default=1.0, help="--play: speed (2 = twice as fast)")
    p.add_argument("--loop", action="store_true", help="--play: start again at the end, until Ctrl-C")
    p.add_argument("--start", type=float, default=0.0, metavar="S", help="--play: from S s into the file")
    p.set_defaults(func=run)


def replay_mcap(path: str, cfg: Config | None, jsonl: bool, record: str, progress: bool) -> int:
    from capskin.app.replay import replay_recording

    n, problem = replay_recording(path, cfg, JsonLines().write if jsonl else None, record, progress)
    if problem:
        print(
            f"capskin replay: {path}: recording ends early ({problem}); {n} frames replayed; "
            f"`capskin recover {path}` rewrites it into a complete MCAP file other readers open",
            file=sys.stderr,
        )
    return 0


def replay_csv(path: str, cfg: Config | None, jsonl: bool, stop: bool, progress: bool) -> int:
    from capskin.app.replay import plan_csv, replay_csv_file

    plan = plan_csv(path, cfg)
    for note in plan.notes:
        print(f"capskin replay: {note}", file=sys.stderr)

    def skipped(err: Exception) -> None:
        print(f"capskin replay: {err} (row skipped)", file=sys.stderr)

    emit_line = JsonLines().write_line if jsonl else None
    n_errors = replay_csv_file(path, plan, None, stop, progress, on_bad_row=skipped, emit_line=emit_line)
    if n_errors:
        print(f"capskin replay: {path}: {n_errors} malformed row(s) skipped", file=sys.stderr)
    return 1 if n_errors and stop else 0


def replay_bag(path: str, cfg: Config | None, jsonl: bool) -> int:
    from capskin.app.replay import replay_bag_file
    from capskin.config import default_config

    emit_line = JsonLines().write_line if jsonl else None
    n, bad = replay_bag_file(path, cfg or default_config(), None, emit_line)
    if bad:
        text = ", ".join(f"{k} {v}" for k, v in sorted(bad.items()))
        print(f"capskin replay: {path}: {n} samples replayed; messages skipped: {text}", file=sys.stderr)
    return 0


def play(path: str, cfg: Config | None, args: argparse.Namespace) -> int:
    """`--play`: the recorded messages to the outputs the config and the flags switch on."""
    from capskin.app.player import Player
    from capskin.app.replay import config_of_recording
    from capskin.outputs.base import Fanout
    from capskin.outputs.build import live_sinks

    if args.record:
        print("capskin replay: --play publishes, it does not record: drop --record", file=sys.stderr)
        return 2
    cfg = with_output_flags(cfg or config_of_recording(path), args)
    o = cfg.outputs
    if not (o.foxglove or o.udp or o.jsonl or o.zenoh.enabled):
        print(
            "capskin replay: --play needs an output: --foxglove, --udp or --jsonl (or [outputs] in --config)",
            file=sys.stderr,
        )
        return 2
    out = Fanout(live_sinks(cfg))
    try:
        where = ", ".join(
            w
            for w, on in (
                (f"Foxglove ws://{o.foxglove_host}:{o.foxglove_port}", o.foxglove),
                (f"UDP {o.udp_host}:{o.udp_port}", o.udp),
                ("JSON lines on stdout", o.jsonl),
                (f"Zenoh capskin/{o.zenoh.robot}/...", o.zenoh.enabled),
            )
            if on
        )
        print(f"capskin replay: playing {path} at {args.rate:g}x to {where}", file=sys.stderr)
        n = Player(path, out, rate=args.rate, start_s=args.start, loop=args.loop).run()
    finally:
        out.close()
    log.debug("played %d messages", n)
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

    if is_bag(args.file) and not args.play:
        try:
            return replay_bag(args.file, cfg, args.jsonl)
        except BagError as exc:
            print(f"capskin replay: {exc}", file=sys.stderr)
            return 2
        except ValueError as exc:
            print(f"capskin replay: {exc}", file=sys.stderr)
            return 1
    if args.play and ext != ".mcap":
        print(f"capskin replay: {args.file}: --play needs a recording (.mcap)", file=sys.stderr)
        return 2
    try:
        if ext == ".mcap" and args.play:
            return play(args.file, cfg, args)
        if ext == ".mcap":
            return replay_mcap(args.file, cfg, args.jsonl, args.record, progress)
        if ext == ".csv":
            return replay_csv(args.file, cfg, args.jsonl, args.on_error == "stop", progress)
    except (RecordingError, CsvError, ValueError) as exc:
        print(f"capskin replay: {exc}", file=sys.stderr)
        return 1
    print(
        f"capskin replay: {args.file}: unknown file type {ext!r} (expected .mcap or .csv, "
        "or a ROS bag: .bag, .db3, a bag directory)",
        file=sys.stderr,
    )
    return 2
