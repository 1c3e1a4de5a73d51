"""Virtual board benchmark: boot time, sustained frames/s (fast and real time), drift, losses, memory,
and the cost per App.step inside the bridge against the same App.step measured alone on the runtime.

    .venv/bin/python tools/bench_vboard.py [--seconds 20]

A host thread reads the pty as `capskin run` does (promptly, in chunks) and decodes every frame;
seq gaps are frames lost between firmware and host.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import serial

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "host")]

from capskin.protocol import Deframer, Sample, decode  # noqa: E402
from capskin.sim.virtual_board import VirtualBoard  # noqa: E402
from support.micropython import MicroPython  # noqa: E402

BASELINE = """
import time, fdc2214_sim, main
class Ser:
    def write(self, b): pass
    def readinto(self, b): return None
clk = fdc2214_sim.SimClock()
chip = fdc2214_sim.FDC2214Sim(clk)
for ch in range(4):
    chip.set_capacitance_pf(ch, 68.0)
app = main.App(bus=chip, serial=Ser(), clock=clk)
def run(k, dt):
    t0 = time.ticks_ms()
    for i in range(k):
        clk.advance_us(dt)
        app.step()
    return time.ticks_diff(time.ticks_ms(), t0)
run(200, 10000)
print("sample", run(3000, 10000))
print("idle", run(30000, 1))
"""


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


class Reader(threading.Thread):
    """Reads and decodes frames as fast as they come; counts samples and seq gaps."""

    def __init__(self, port: str) -> None:
        super().__init__(daemon=True)
        self.ser = serial.serial_for_url(port, timeout=0.05)
        self.stop = threading.Event()
        self.samples = 0
        self.gaps = 0
        self.first: Sample | None = None
        self.last: Sample | None = None

    def run(self) -> None:
        deframer = Deframer()
        while not self.stop.is_set():
            for payload in deframer.feed(self.ser.read(self.ser.in_waiting or 1)):
                msg = decode(payload)
                if not isinstance(msg, Sample):
                    continue
                if self.last is not None and (msg.seq - self.last.seq) % 65536 != 1:
                    self.gaps += 1
                self.first = self.first or msg
                self.last = msg
                self.samples += 1
        self.ser.close()


def run_mode(fast: bool, seconds: float) -> dict[str, float]:
    t0 = time.monotonic()
    board = VirtualBoard(fast=fast)
    board.start()
    try:
        board.wait_for_mode("app", timeout_s=60)
        boot_s = time.monotonic() - t0
        reader = Reader(board.port)
        reader.start()
        time.sleep(1.0)  # settle
        assert board._proc is not None
        pid = board._proc.pid
        rss0, s0, w0, sim0 = rss_kb(pid), reader.samples, time.monotonic(), board.t_us
        steps0, cost0 = board.steps, board.step_us_total
        time.sleep(seconds)
        wall = time.monotonic() - w0
        frames = reader.samples - s0
        sim_s = (board.t_us - sim0) / 1e6
        out = {
            "boot_s": boot_s,
            "frames_per_s": frames / wall,
            "sim_per_wall": sim_s / wall,
            "gaps": reader.gaps,
            "dropped_bytes": board.dropped_bytes,
            "lag_events": board.lag_events,
            "rss_growth_kb": rss_kb(pid) - rss0,
            "us_per_step": (board.step_us_total - cost0) / max(1, board.steps - steps0),
            "wall_us_per_frame": wall * 1e6 / max(1, frames),
        }
        reader.stop.set()
        reader.join(timeout=2)
        return out
    finally:
        board.stop()


def baseline() -> dict[str, float]:
    mp = MicroPython()
    try:
        text = mp.run(BASELINE, timeout=600).text
    finally:
        mp.close()
    ms = {line.split()[0]: int(line.split()[1]) for line in text.splitlines() if line.strip()}
    return {"sample": ms["sample"] * 1000 / 3000, "idle": ms["idle"] * 1000 / 30000}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="measured seconds per mode")
    args = p.parse_args(argv)
    base = baseline()
    fast = run_mode(True, args.seconds)
    real = run_mode(False, args.seconds)
    print(f"## Virtual board, {args.seconds:g} s per mode (tick 1 ms, batches of 10 ms, 4 channels)\n")
    print("| | fast | real time |")
    print("|---|---|---|")
    rows = [
        ("boot to firmware running (s)", "boot_s", "{:.2f}"),
        ("frames/s at the host", "frames_per_s", "{:.0f}"),
        ("simulated s per wall s", "sim_per_wall", "{:.3f}"),
        ("frames lost (seq gaps)", "gaps", "{:.0f}"),
        ("bytes dropped at the pty", "dropped_bytes", "{:.0f}"),
        ("real-time schedule restarts (lag > 0.5 s)", "lag_events", "{:.0f}"),
        ("node RSS growth over the run (KiB)", "rss_growth_kb", "{:.0f}"),
        ("µs per App.step in the bridge (incl. JS->Py call)", "us_per_step", "{:.1f}"),
        ("wall µs per frame (10 steps + round trip + host)", "wall_us_per_frame", "{:.0f}"),
    ]
    for label, key, fmt in rows:
        print(f"| {label} | {fmt.format(fast[key])} | {fmt.format(real[key])} |")
    print("\nBaseline, the same firmware App.step alone on the same runtime (no bridge, no pty):\n")
    print("| App.step | µs |")
    print("|---|---|")
    print(f"| with a sample due (reads, update, pack, write) | {base['sample']:.1f} |")
    print(f"| no sample due (poll commands only) | {base['idle']:.1f} |")
    per_frame = base["sample"] + 9 * base["idle"]
    print(f"| one 10 ms frame = 1 sampling + 9 idle steps | {per_frame:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
