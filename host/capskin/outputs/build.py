"""The live outputs a configuration switches on (Foxglove, UDP, JSON lines), for the daemon and the player."""

from __future__ import annotations

import logging
import sys
from typing import IO, Any

from capskin.config import OutputsConfig
from capskin.outputs.streams import JsonlSink, UdpSink

log = logging.getLogger(__name__)


def live_sinks(outputs: OutputsConfig, jsonl: bool = False, stdout: IO[str] | None = None) -> list[Any]:
    """UDP, JSON lines (`jsonl` forces it on) and Foxglove sinks, as `outputs` enables them."""
    sinks: list[Any] = []
    if outputs.udp:
        sinks.append(UdpSink(outputs.udp_host, outputs.udp_port, outputs.udp_encoding))
        log.info("udp: %s:%d (%s)", outputs.udp_host, outputs.udp_port, outputs.udp_encoding)
    if jsonl or outputs.jsonl:
        sinks.append(JsonlSink(stdout if stdout is not None else sys.stdout))
    if outputs.foxglove:
        from capskin.outputs.foxglove_ws import FoxgloveSink

        fox = FoxgloveSink(outputs.foxglove_host, outputs.foxglove_port)
        log.info("foxglove: ws://%s:%d", fox.host, fox.port)
        sinks.append(fox)
    return sinks
