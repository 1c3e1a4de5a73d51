#!/usr/bin/env python3
"""Daemon benchmark: host cost per sample frame, stage by stage, and % of one core live.

Prints tables, asserts nothing. Stages add up: batch decode (protocol.batch, as the board session
decodes; the same-run baseline), then the
live Pipeline on the device's answer (no joints), then with the pose model (Fusion, joints in the
frames), then the same writing the MCAP recording (zstd). Times are the best of `--repeats` runs
over `--frames` pre-encoded frames; "x base" is per-frame cost over the decode-only cost.

Live (`--live-s`): the real Daemon loop against a fake board in another process (socket://, 100 Hz,
4 channels, one joint in the frames, Fusion on, MCAP recording), CPU time of this process over wall
time: once waiting in select() (today's loop) and once polling every IDLE_SLEEP_S as the loop did
before (the same-run baseline); goal <= 3 % of one core. The first row is the honest floor: a bare
loop (select() and recv() on the same socket:// link, the bytes discarded, no capskin code) receiving
the same board's frames for as long. Each is shown for the whole run and after
its first WARM_S (the one-off loading of the compiled kernels and modules at the first frames).
Between the two, the same frames one at a time, back to back and 10 ms apart (as live), next to a
plain Python loop timed the same way: what waking up every 10 ms costs on this machine; and one
compiled call, three numpy reductions and three new numpy arrays timed alike: each kind of call a
frame makes costs 20-45x more on a frame that arrives cold than back to back (2026-12-25).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import random
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np
from capskin.config import JointsConfig, SensorConfig, default_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage
from capskin.outputs.base import Fanout, RecorderSink
from capskin.pipeline.live import Pipeline
from capskin.protocol import ChannelConfig, Flag, Hello, Sample, encode_frame, pf_to_counts
from capskin.protocol.batch import BatchDecoder
from capskin.protocol.keys import TANK_DEFAULTS
from capskin.record.mcap_writer import Recorder

PERIOD_S = 0.01
CH = ChannelConfig("e", **TANK_DEFAULTS)
_SMALL = np.arange(4.0)


@numba.njit(cache=True)
def _noop_kernel(a, b):  # noqa: ANN001, ANN202 - compiled
    return a[0] + b[0]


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
    decoder = BatchDecoder()  # as the board session decodes
    t_ns = 1_000_000_000_000
    step_ns = int(PERIOD_S * 1e9)
    chunk = 4096
    t0 = time.perf_counter()
    for i in range(0, len(data), chunk):
        for block in decoder.feed(data[i : i + chunk]):
            if pipe is None:
                continue
            for j in range(len(block)):
                t_ns += step_ns
                pipe.on_device(DeviceMessage("board0", block.payload(j), block.sample(j), t_ns))
    if rec is not None:
        rec.close()
    elapsed = time.perf_counter() - t0
    size = path.stat().st_size if rec is not None else 0
    return elapsed, size


def apart_us(k: int, hello: Hello, hello_bytes: bytes, data: bytes, tmp: Path, gap_s: float) -> float:
    """CPU µs per frame (this thread) of the full stage (pipeline, Fusion, MCAP) with frames handed
    over one at a time, `gap_s` of sleep before each, as live frames arrive; the first 100 not counted."""
    sensors = tuple(SensorConfig(f"s{i}", i) for i in range(k))
    cfg = default_config()
    board = dataclasses.replace(cfg.boards[0], port="bench", sensors=sensors)
    joints = JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    cfg = dataclasses.replace(cfg, boards=(board,), joints=joints)
    rec = Recorder(tmp / f"apart_{k}_{gap_s}.mcap", flush_s=1.0)
    pipe = Pipeline(cfg, Fanout([RecorderSink(rec)]), JointInput(("j1",), 0.1))
    pipe.on_device(DeviceMessage("board0", hello_bytes, hello, 0))
    frames = [(b.payload(j), b.sample(j)) for b in BatchDecoder().feed(data) for j in range(len(b))]
    t_ns, cpu_ns = 1_000_000_000_000, 0
    for i, (payload, sample) in enumerate(frames):
        t_ns += int(PERIOD_S * 1e9)
        if gap_s:
            time.sleep(gap_s)
        c0 = time.thread_time_ns()
        pipe.on_device(DeviceMessage("board0", payload, sample, t_ns))
        if i >= 100:
            cpu_ns += time.thread_time_ns() - c0
    rec.close()
    return cpu_ns / (len(frames) - 100) / 1e3


def _python_loop() -> None:
    """A plain 300-iteration Python loop: the machine's own cost of waking up, no capskin code."""
    acc = 0
    for i in range(300):
        acc += i


def _one_compiled_call() -> None:
    _noop_kernel(_SMALL, _SMALL)


def _three_reductions() -> None:
    _SMALL.sum()
    _SMALL.max()
    np.isfinite(_SMALL).all()


def _three_new_arrays() -> None:
    np.empty(4)
    np.zeros(4)
    np.array([1.0, 2.0])


def wake_us(work: Callable[[], None], gap_s: float, runs: int = 200) -> float:
    """Median CPU µs of one call of `work`, `gap_s` of sleep before each (the first 20 not counted):
    what one kind of call costs on a frame that arrives cold."""
    work()
    times = []
    for _ in range(runs):
        if gap_s:
            time.sleep(gap_s)
        c0 = time.thread_time_ns()
        work()
        times.append(time.thread_time_ns() - c0)
    return statistics.median(times[20:]) / 1e3


def apart_table(k: int = 4, frames: int = 400) -> None:
    print()
    print(f"one frame at a time, {k} sensors, pipeline + Fusion + MCAP (CPU µs/frame of this thread)")
    print("| what | back to back | 10 ms apart (as live) | ratio |")
    print("|---|---:|---:|---:|")
    hello, hb, data = make_frames(k, frames)
    with tempfile.TemporaryDirectory() as d:
        near = apart_us(k, hello, hb, data, Path(d), 0.0)
        apart = apart_us(k, hello, hb, data, Path(d), PERIOD_S)
    print(f"| one frame | {near:.0f} | {apart:.0f} | {apart / near:.1f}x |")
    for work, label in (
        (_python_loop, "a 300-iteration Python loop, no capskin code (median)"),
        (_one_compiled_call, "one call of a compiled (numba) function, 2 small arrays (median)"),
        (_three_reductions, "three numpy reductions of a 4-element array (median)"),
        (_three_new_arrays, "three small new numpy arrays (median)"),
    ):
        near, apart = wake_us(work, 0.0), wake_us(work, PERIOD_S)
        print(f"| {label} | {near:.1f} | {apart:.1f} | {apart / near:.1f}x |")


STAGES = (
    ("decode", "batch decode (baseline)"),
    ("device", "+ pipeline, device answer"),
    ("fusion", "+ pipeline with Fusion"),
    ("mcap", "+ Fusion + MCAP write"),
)


GOAL_CORE_PCT = 3.0
WARM_S = 5.0  # the live figure's steady state starts this long after the daemon starts
BOARD = f"""
import math, sys
sys.path.insert(0, {str(Path(__file__).resolve().parents[1] / "tests")!r})
from support.fake_board import FakeBoard
fb = FakeBoard(n_channels=4, period_s=0.01, joints=lambda t: (0.8 * math.sin(0.5 * t),))
print(fb.url, flush=True)
sys.stdin.read()
fb.close()
"""


class _Polled:
    """A joint source with no descriptor: makes the daemon poll every IDLE_SLEEP_S (the old loop)."""

    def poll(self) -> int:
        return 0


def _usage() -> tuple[float, float]:
    """(CPU seconds of this process, user + system, all threads; monotonic wall seconds)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime, time.monotonic()


def live_core_pct(url: str, seconds: float, tmp: Path, polled: bool) -> tuple[float, float, int]:
    """% of one core this process spent running the daemon for `seconds` (the whole run, and after
    its first WARM_S: the compiled kernels are loaded from the disk cache and the modules imported
    at the first frames, a one-off), and the frames it handled."""
    from capskin.app.daemon import Daemon

    cfg = default_config()
    sensors = tuple(SensorConfig(f"s{i}", i) for i in range(4))
    board = dataclasses.replace(cfg.boards[0], port=url, sensors=sensors)
    joints = JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    cfg = dataclasses.replace(cfg, boards=(board,), joints=joints)
    d = Daemon(cfg, record_path=str(tmp / f"live_{polled}.mcap"), status=False, stop_after_s=seconds)
    d.build()
    if polled:
        d.sources.append(_Polled())
    warm: list[tuple[float, float]] = []
    timer = threading.Timer(min(WARM_S, seconds / 2), lambda: warm.append(_usage()))
    c0, w0 = _usage()
    timer.start()
    try:
        d.run()
    finally:
        timer.cancel()
    c1, w1 = _usage()
    cw, ww = warm[0] if warm else (c0, w0)
    return 100.0 * (c1 - c0) / (w1 - w0), 100.0 * (c1 - cw) / (w1 - ww), d.sessions[0].status.frames


def floor_core_pct(url: str, seconds: float) -> tuple[float, float, int]:
    """Like live_core_pct for the I/O floor: wait in select() (at most WAIT_MAX_S, as the daemon),
    recv() what came and drop it; no capskin code. Returns the frames (delimiters) seen."""
    import select
    import socket

    from capskin.app.daemon import WAIT_MAX_S

    host, port = url.removeprefix("socket://").rsplit(":", 1)
    sock = socket.create_connection((host, int(port)))
    sock.setblocking(False)
    warm: list[tuple[float, float]] = []
    frames = 0
    c0, w0 = _usage()
    end = w0 + seconds
    warm_at = w0 + min(WARM_S, seconds / 2)
    try:
        while True:
            ready, _, _ = select.select([sock], [], [], WAIT_MAX_S)
            if ready:
                data = sock.recv(65536)
                if not data:
                    break
                frames += data.count(0)
            now = time.monotonic()
            if not warm and now >= warm_at:
                warm.append(_usage())
            if now >= end:
                break
    finally:
        sock.close()
    c1, w1 = _usage()
    cw, ww = warm[0] if warm else (c0, w0)
    return 100.0 * (c1 - c0) / (w1 - w0), 100.0 * (c1 - cw) / (w1 - ww), frames


def live_table(seconds: float) -> None:
    print()
    print(f"live daemon, 100 Hz x 4 sensors, Fusion + MCAP recording, {seconds:g} s each (CPU / wall)")
    print(f"| loop | % of one core, whole run | % of one core after the first {WARM_S:g} s | frames |")
    print("|---|---:|---:|---:|")
    board = subprocess.Popen(
        [sys.executable, "-c", BOARD], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        url = board.stdout.readline().strip()
        pct = {}
        whole, floor, frames = floor_core_pct(url, seconds)
        label = "I/O floor: select() + recv(), frames dropped (no capskin code)"
        print(f"| {label} | {whole:.1f} | {floor:.1f} | {frames} |")
        with tempfile.TemporaryDirectory() as d:
            for polled, label in ((True, "poll every 2 ms (before, baseline)"), (False, "select() wait")):
                whole, pct[polled], frames = live_core_pct(url, seconds, Path(d), polled)
                print(f"| {label} | {whole:.1f} | {pct[polled]:.1f} | {frames} |")
    finally:
        board.stdin.close()
        board.wait(timeout=30)
    verdict = "met" if pct[False] <= GOAL_CORE_PCT else "NOT met"
    steady = f"after the first {WARM_S:g} s: {pct[False]:.1f} %"
    floor_text = f"I/O floor {floor:.1f} %, x{pct[False] / floor:.1f}"
    print(f"goal: <= {GOAL_CORE_PCT:g} % of one core {steady}, {verdict} ({floor_text})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sensors", type=int, nargs="+", default=[4, 64])
    ap.add_argument("--live-s", type=float, default=20.0, help="seconds of each live run (0: skip)")
    ap.add_argument("--live-only", action="store_true", help="only the live runs")
    args = ap.parse_args()
    if args.live_only:
        live_table(args.live_s)
        return
    print(f"daemon per-frame cost, {args.frames} frames, best of {args.repeats}")
    print("| sensors | stage | µs/frame | frames/s | x base | MCAP bytes/frame |")
    print("|---:|---|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for k in args.sensors:
            hello, hb, data = make_frames(k, args.frames)
            BatchDecoder().feed(data[:4096])  # load the compiled kernel outside the timing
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
    apart_table()
    if args.live_s > 0:
        live_table(args.live_s)


if __name__ == "__main__":
    main()
