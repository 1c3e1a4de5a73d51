#!/usr/bin/env python3
"""Replay benchmark: `capskin replay FILE.csv --jsonl` against its I/O floor, in CPU seconds.

    .venv/bin/python tools/bench_replay.py [--frames 100000] [--sensors 4] [--joints 2]

The floor reads the same CSV with the csv module and writes one JSON line of the same shape per
row (every sensor's c, base, proximity, contact, mode, degraded...), with no model: what any
replay must cost. Both run as subprocesses, as a user runs them; CPU is user + system time of the
child (resource.getrusage), so the load of other processes does not count. The floor and the
replay runs alternate (the shared VM's speed drifts by tens of % between runs) and the minimum of
each is compared; each pair's own ratio is printed too. Prints figures, asserts nothing; the goal
(issue: replay <= 3x its I/O floor) is printed as met or not.
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CAPSKIN = ROOT / ".venv" / "bin" / "capskin"

FLOOR = r"""
import csv, json, sys
path, sensors, joints = sys.argv[1], sys.argv[2].split(","), sys.argv[3].split(",")
out = sys.stdout
with open(path, newline="") as f:
    rows = csv.reader(f)
    head = next(rows)
    col = {n: i for i, n in enumerate(head)}
    ci = [col["cap_" + s] for s in sensors]
    for r in rows:
        t = float(r[0])
        c = [float(r[i]) for i in ci]
        msg = {"timestamp": t, "t": t, "board": "board0", "seq": 0, "sensors": {
            s: {"c": c[k], "base": c[k], "proximity": 0.0, "contact": False, "mode": "moving",
                "degraded": False, "learning": False, "disagree": False}
            for k, s in enumerate(sensors)}, "joints_stale": False}
        out.write(json.dumps(msg, separators=(",", ":"), allow_nan=False) + "\n")
"""


def write_csv(path: Path, frames: int, sensors: list[str], joints: list[str], period_s: float) -> None:
    """A moving arm (two joints swinging) past a pose-dependent environment, with touches."""
    with path.open("w") as f:
        f.write(",".join(["t"] + [f"cap_{s}" for s in sensors] + [f"joint_{j}" for j in joints]) + "\n")
        for i in range(frames):
            t = i * period_s
            q = [0.9 * math.sin(0.4 * t + k) for k in range(len(joints))]
            bump = 0.8 * math.exp(-((q[0] - 0.3) ** 2) / 0.05)
            c = [68.0 + k + bump + 0.3 * q[-1] for k in range(len(sensors))]
            if (i // 500) % 7 == 3:
                c[0] += 2.0
            f.write(",".join([f"{t:.3f}"] + [f"{x:.4f}" for x in c] + [f"{x:.5f}" for x in q]) + "\n")


def write_config(path: Path, sensors: list[str], joints: list[str]) -> None:
    lines = ["[[boards]]", 'name = "board0"']
    for ch, s in enumerate(sensors):
        lines += ["[[boards.sensors]]", f'name = "{s}"', f"channel = {ch}"]
    lines += ["[joints]", 'source = "none"', "names = [" + ", ".join(f'"{j}"' for j in joints) + "]"]
    path.write_text("\n".join(lines) + "\n")


def child_cpu_s(cmd: list[str]) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--sensors", type=int, default=4)
    ap.add_argument("--joints", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=1, help="runs of each; the minimum is shown")
    args = ap.parse_args()
    sensors = [f"s{k}" for k in range(args.sensors)]
    joints = [f"j{k + 1}" for k in range(args.joints)]
    with tempfile.TemporaryDirectory() as tmp:
        csv_path, cfg = Path(tmp) / "run.csv", Path(tmp) / "capskin.toml"
        write_csv(csv_path, args.frames, sensors, joints, 0.01)
        write_config(cfg, sensors, joints)
        replay = [str(CAPSKIN), "replay", str(csv_path), "--config", str(cfg), "--jsonl", "--no-progress"]
        floor = [sys.executable, "-c", FLOOR, str(csv_path), ",".join(sensors), ",".join(joints)]
        runs = [(child_cpu_s(floor), child_cpu_s(replay)) for _ in range(args.repeats)]  # interleaved:
        t_floor = min(f for f, _ in runs)  # the machine's speed drifts between runs (shared VM)
        t_replay = min(r for _, r in runs)
        pairs = " ".join(f"{r / f:.1f}x" for f, r in runs)
    n = args.frames
    ratio = t_replay / t_floor
    print(f"## CSV replay, {n} frames x {args.sensors} sensors, {args.joints} joints", end="")
    print(f" (CPU s, min of {args.repeats})\n")
    print("| path | CPU s | frames/s | vs I/O floor |")
    print("|---|---|---|---|")
    floor_name = "I/O floor: csv module + the same JSON lines, no model"
    print(f"| {floor_name} | {t_floor:.2f} | {n / t_floor:,.0f} | 1.00x |")
    print(f"| `capskin replay FILE.csv --jsonl` | {t_replay:.2f} | {n / t_replay:,.0f} | {ratio:.1f}x |")
    print(f"\neach run's replay over the floor run just before it: {pairs}")
    print(f"\ngoal replay <= 3x its I/O floor: {'met' if ratio <= 3 else 'NOT met'} ({ratio:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
