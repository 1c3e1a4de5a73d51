"""The live outputs a configuration switches on (every registered one but the recorder), for the player."""

from __future__ import annotations

from typing import IO, Any

from capskin.config import Config
from capskin.outputs.registry import OutputOptions, build_outputs


def live_sinks(cfg: Config, jsonl: bool = False, stdout: IO[str] | None = None) -> list[Any]:
    """UDP, JSON lines (`jsonl` forces it on), Foxglove, Zenoh, ... as `cfg.outputs` enables them."""
    options = OutputOptions(jsonl=jsonl, stdout=stdout)
    return [sink for _, sink in build_outputs(cfg, options, skip=("record",))]
