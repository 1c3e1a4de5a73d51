"""Outputs by name (as python-can's back-ends): a new sink is one module and one `@output` line.

A factory gets the run's configuration and the daemon's command-line choices and returns a sink,
or None when that output is switched off. `build_outputs` calls them in registration order (the
recorder first, so a failing stream can never keep the file from being opened).
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import IO, Any

from capskin.config import Config

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OutputOptions:
    """What the command line adds to the configuration."""

    record_path: str = ""  # overrides [outputs.record] path
    jsonl: bool = False  # --jsonl
    record_profile: str = "capskin"  # --profile: "capskin" (CBOR + JSON channels) or "ros2" (a ROS 2 bag)
    stdout: IO[str] | None = None  # where JSON lines go (None: sys.stdout)


OutputFactory = Callable[[Config, OutputOptions], Any]
OUTPUTS: dict[str, OutputFactory] = {}


def output(name: str) -> Callable[[OutputFactory], OutputFactory]:
    """Register a factory under `name` (a duplicate name is a programming error)."""

    def add(factory: OutputFactory) -> OutputFactory:
        if name in OUTPUTS:
            raise ValueError(f"output {name!r} registered twice")
        OUTPUTS[name] = factory
        return factory

    return add


def build_outputs(cfg: Config, options: OutputOptions, skip: tuple[str, ...] = ()) -> list[tuple[str, Any]]:
    """(name, sink) for every output this run switches on, in registration order, but `skip`.

    When one cannot start (a port in use), the ones already started are closed (the recording
    gets its footer) before the error goes on."""
    out: list[tuple[str, Any]] = []
    try:
        for name, factory in OUTPUTS.items():
            if name not in skip and (sink := factory(cfg, options)) is not None:
                out.append((name, sink))
    except Exception:
        for name, sink in out:
            try:
                sink.close()
            except Exception as exc:  # the first error is the one to report
                log.warning("closing %s failed: %s", name, exc)
        raise
    return out


@output("record")
def _record(cfg: Config, options: OutputOptions) -> Any:
    from capskin.outputs.base import RecorderSink
    from capskin.record.mcap_writer import Recorder

    path = options.record_path or cfg.outputs.record.path
    if not path:
        return None
    r = cfg.outputs.record
    args = (path, r.flush_s, r.chunk_kb, r.rotate_mb, r.rotate_s)
    if options.record_profile == "ros2":
        from capskin.record.mcap_ros2 import Ros2Recorder, Ros2RecorderSink

        return Ros2RecorderSink(Ros2Recorder(*args), cfg.outputs.zenoh.robot, cfg.joints.names)
    return RecorderSink(Recorder(*args))


@output("udp")
def _udp(cfg: Config, options: OutputOptions) -> Any:
    from capskin.outputs.streams import UdpSink

    o = cfg.outputs
    if not o.udp:
        return None
    log.info("udp: %s:%d (%s)", o.udp_host, o.udp_port, o.udp_encoding)
    return UdpSink(o.udp_host, o.udp_port, o.udp_encoding)


@output("jsonl")
def _jsonl(cfg: Config, options: OutputOptions) -> Any:
    from capskin.outputs.streams import JsonlSink

    if not (options.jsonl or cfg.outputs.jsonl):
        return None
    return JsonlSink(options.stdout if options.stdout is not None else sys.stdout)


@output("foxglove")
def _foxglove(cfg: Config, options: OutputOptions) -> Any:
    if not cfg.outputs.foxglove:
        return None
    from capskin.outputs.foxglove_ws import FoxgloveSink

    fox = FoxgloveSink(cfg.outputs.foxglove_host, cfg.outputs.foxglove_port)
    log.info("foxglove: ws://%s:%d", fox.host, fox.port)
    return fox


@output("zenoh")
def _zenoh(cfg: Config, options: OutputOptions) -> Any:
    if not cfg.outputs.zenoh.enabled:
        return None
    from capskin.outputs.zenoh_out import ZenohSink

    return ZenohSink(cfg)
