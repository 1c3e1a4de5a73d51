#!/usr/bin/env python3
"""Daemon benchmark: host cost per sample frame, stage by stage, at 4 and 64 sensors.

Prints a table, asserts nothing. Stages add up: deframe + decode (the same-run baseline), then the
live Pipeline on the device's answer (no joints), then with the pose model (Fusion, joints in the
frames), then the same writing the MCAP recording (zstd). Times are the best of `--repeats` runs
over `--frames` pre-encoded frames; "x base" is per-frame cost over the decode-only cost.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import tempfile
import time
from pathlib import Path

from capskin.config import JointsConfig, SensorConfig, default_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage
from capskin.outputs.base import Fanout, RecorderSink
from capskin.pipeline.live import Pipeline
from capskin.protocol import ChannelConfig, Deframer, Flag, Hello, Sample, decode, encode_frame, pf_to_counts
from capskin.protocol.keys import TANK_DEFAULTS
from capskin.record.mcap_writer import Recorder

PERIOD_S = 0.01
CH = ChannelConfig("e", **TANK_DEFAULTS)


def make_frames(k: int, n: int) -> tuple[Hello, bytes, bytes]:
    """A hello and n sample frames (framed bytes) of k channels: an arm sweeping, one hand nearby."""
    rng = random.Random(k)
    channels = tuple(dataclasses.replace(CH, name=f"e{i}") for i in range(k))
    hello = Hello(
        fw_version="0.1.0",
        board="bench",
        chip_mfr=0x5449,
        chip_dev=0x3055,
        channels=channels,
        period_us=int(PERIOD_S * 1e6),
        params={},
        max_frame=8192,
        n_joints=1,
    )
    base = [pf_to_counts(20.0 + 0.01 * i, CH) for i in range(k)]
    out = bytearray()
    for s in range(n):
        t = s * PERIOD_S
        angle = 0.8 * math.sin(0.5 * t)
        raw = tuple(
            pf_to_counts(20.0 + 0.01 * i + 0.3 * math.cos(angle + i) + rng.gauss(0, 0.01), CH)
            for i in range(k)
        )
        flags = tuple([int(Flag.BASE_VALID)] * k)
        sample = Sample(
            s & 0xFFFF, int(t * 1e6), raw, tuple(base), tuple([0] * k), flags, (int(angle * 1e6),)
        )
        out += encode_frame(sample)
    return hello, encode_frame(hello), bytes(out)


def run_stage(
    stage: str, k: int, hello: Hello, hello_bytes: bytes, data: bytes, tmp: Path
) -> tuple[float, int]:
    """Seconds for the whole stream through this stage, and MCAP bytes written (0 if none)."""
    sensors = tuple(SensorConfig(f"s{i}", i) for i in range(k))
    cfg = default_config()
    board = dataclasses.replace(cfg.boards[0], port="bench", sensors=sensors)
    joints_cfg = JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    cfg = dataclasses.replace(
        cfg, boards=(board,), joints=joints_cfg if stage != "device" else JointsConfig()
    )
    out = Fanout()
    rec = None
    path = tmp / f"bench_{k}_{stage}.mcap"
    if stage == "mcap":
        rec = Recorder(path, flush_s=1.0)
        out.add(RecorderSink(rec))
    joints = JointInput(("j1",), 0.1) if stage != "device" else None
    pipe = Pipeline(cfg, out, joints) if stage != "decode" else None
    if pipe is not None:
        pipe.on_device(DeviceMessage("board0", hello_bytes, hello, 0))
    deframer = Deframer()
    t_ns = 1_000_000_000_000
    step_ns = int(PERIOD_S * 1e9)
    chunk = 4096
    t0 = time.perf_counter()
    for i in range(0, len(data), chunk):
        for payload in deframer.feed(data[i : i + chunk]):
            msg = decode(payload)
            if pipe is not None:
                t_ns += step_ns
                pipe.on_device(DeviceMessage("board0", payload, msg, t_ns))
    if rec is not None:
        rec.close()
    elapsed = time.perf_counter() - t0
    size = path.stat().st_size if rec is not None else 0
    return elapsed, size


STAGES = (
    ("decode", "deframe + decode (baseline)"),
    ("device", "+ pipeline, device answer"),
    ("fusion", "+ pipeline with Fusion"),
    ("mcap", "+ Fusion + MCAP write"),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sensors", type=int, nargs="+", default=[4, 64])
    args = ap.parse_args()
    print(f"daemon per-frame cost, {args.frames} frames, best of {args.repeats}")
    print("| sensors | stage | µs/frame | frames/s | x base | MCAP bytes/frame |")
    print("|---:|---|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for k in args.sensors:
            hello, hb, data = make_frames(k, args.frames)
            base_us = None
            for stage, label in STAGES:
                best, size = math.inf, 0
                for _ in range(args.repeats):
                    el, size = run_stage(stage, k, hello, hb, data, tmp)
                    best = min(best, el)
                us = best / args.frames * 1e6
                base_us = base_us or us
                per = f"{size / args.frames:.0f}" if size else "-"
                print(f"| {k} | {label} | {us:.1f} | {1e6 / us:,.0f} | {us / base_us:.1f} | {per} |")
    print(f"(a board sends {1 / PERIOD_S:.0f} frames/s at the default 10 ms period)")


if __name__ == "__main__":
    main()
