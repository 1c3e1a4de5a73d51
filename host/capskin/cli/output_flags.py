"""`--foxglove`, `--udp`, `--jsonl`: switch live outputs on without editing the TOML (run, replay --play)."""

from __future__ import annotations

import argparse
import dataclasses

from capskin.config import Config


def add_output_flags(p: argparse.ArgumentParser, jsonl_help: str | None, title: str | None = None) -> None:
    """`jsonl_help` None: the command defines its own --jsonl."""
    g = p.add_argument_group(title or "live outputs (on top of the configuration's [outputs])")
    g.add_argument("--foxglove", action="store_true", help="Foxglove WebSocket server (ws://127.0.0.1:8765)")
    g.add_argument("--udp", action="store_true", help="UDP datagrams for PlotJuggler (127.0.0.1:9870, json)")
    if jsonl_help is not None:
        g.add_argument("--jsonl", action="store_true", help=jsonl_help)


def with_output_flags(cfg: Config, args: argparse.Namespace) -> Config:
    """The configuration with the outputs the flags switch on (host and port stay the config's). Pure."""
    o = cfg.outputs
    o = dataclasses.replace(
        o,
        foxglove=o.foxglove or args.foxglove,
        udp=o.udp or args.udp,
        jsonl=o.jsonl or args.jsonl,
    )
    return dataclasses.replace(cfg, outputs=o)
