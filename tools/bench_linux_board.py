"""Linux board benchmark: the firmware's App under CPython through the smbus2 path, on the real
monotonic clock (capskin.linuxboard.runner.LinuxBoard, as `capskin board serve` runs it).

    .venv/bin/python tools/bench_linux_board.py [--seconds 10] [--period-us 10000]

At 4 channels (one FDC2214) and 16 (four, two per bus on two buses): samples/s at the configured
period, CPU per sample (thread CPU of the step that sampled), and the sample period's jitter (the
interval between samples against the configured period) and lateness (sample time after its
deadline) as p50/p99. The chips are the simulated FDC2214 behind the smbus2-compatible fake (no
/dev/i2c here): its own cost (fake bus and chip, the same transactions without the App) is
measured alone in the same run and is in the CPU figure; on a Pi the kernel's I2C transfers
replace it (a 2-byte register read is ~0.1 ms of bus time at 400 kHz; STATUS + 2 reads per
channel). Baselines in the same run: a bare loop that only sleeps to each deadline (the OS's own
jitter), and "App direct": the same App with the simulated chips as its bus (no smbus2 path).
A host thread reads the socket and decodes every frame; seq gaps would be frames lost.
"""

from __future__ import annotations

import argparse
import logging
import socket
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "host")]

from capskin.linuxboard.firmware import firmware  # noqa: E402
from capskin.linuxboard.runner import LinuxBoard, percentile  # noqa: E402
from capskin.linuxboard.serial_side import SocketSerial  # noqa: E402
from capskin.linuxboard.simulated import simulated_buses  # noqa: E402
from capskin.protocol import Deframer, Sample, decode  # noqa: E402

FW = firmware()


def board_file(n_chips: int, period_us: int) -> dict:
    """n_chips FDC2214s (4 channels each), two per bus (addresses 0x2a/0x2b), on /dev/i2c-1, -3."""
    n_buses = (n_chips + 1) // 2
    return {
        "buses": [{"kind": "smbus2", "id": 1 + 2 * b} for b in range(n_buses)],
        "chips": [{"bus": i // 2, "address": 0x2A + i % 2} for i in range(n_chips)],
        "channels": [{"name": f"ch{i}"} for i in range(4 * n_chips)],
        "period_us": period_us,
    }


class Reader(threading.Thread):
    """The host: reads and decodes every frame, counts samples and sequence gaps."""

    def __init__(self, sock: socket.socket) -> None:
        super().__init__(daemon=True)
        self.sock, self.samples, self.gaps, self.last = sock, 0, 0, None
        self.deframer = Deframer()

    def run(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except OSError:
                return
            if not data:
                return
            for p in self.deframer.feed(data):
                m = decode(p)
                if isinstance(m, Sample):
                    if self.last is not None and (m.seq - self.last) % 65536 != 1:
                        self.gaps += 1
                    self.last, self.samples = m.seq, self.samples + 1


def sim_bus_cost_us(n_chips: int, reads: int = 2000) -> float:
    """CPU us of one sample's I2C transactions against the fake bus and simulated chips alone
    (prebuilt messages straight into SimSMBus.i2c_rdwr: what replaces the kernel's ioctl here)."""
    from capskin.linuxboard.sim_smbus import SimI2CAdapter
    from smbus2 import i2c_msg

    clock = FW.main._TimeClock()
    buses = [
        SimI2CAdapter(FW.fdc2214_sim.FDC2214Sim(clock, address=0x2A + i % 2)).open() for i in range(n_chips)
    ]
    regs = [0x18] + [r for ch in range(4) for r in (2 * ch, 2 * ch + 1)]  # STATUS, then MSB, LSB
    msgs = [
        [(i2c_msg.write(0x2A + i % 2, [r]), i2c_msg.read(0x2A + i % 2, 2)) for r in regs]
        for i in range(n_chips)
    ]
    t0 = time.thread_time_ns()
    for _ in range(reads):
        for bus, pairs in zip(buses, msgs, strict=True):
            for w, rd in pairs:
                bus.i2c_rdwr(w, rd)
    return (time.thread_time_ns() - t0) / 1000 / reads


def bare_sleep_loop(period_us: int, seconds: float) -> dict:
    """Baseline: a loop doing nothing but sleep to each deadline on the same clock (the OS's part)."""
    lateness, intervals = [], []
    t_next = last = time.monotonic_ns() // 1000
    end = last + int(seconds * 1e6)
    while last < end:
        t_next += period_us
        wait = t_next - time.monotonic_ns() // 1000
        if wait > 0:
            time.sleep(wait / 1e6)
        now = time.monotonic_ns() // 1000
        lateness.append(now - t_next)
        intervals.append(abs(now - last - period_us))
        last = now
    return {
        "jit50": percentile(intervals, 50),
        "jit99": percentile(intervals, 99),
        "late50": percentile(lateness, 50),
        "late99": percentile(lateness, 99),
        "late": sum(x > max(1000, period_us // 4) for x in lateness),
        "samples": len(lateness),
    }


def app_direct_cost_us(n_chips: int, period_us: int, samples: int = 1000) -> float:
    """CPU us per sample of the same App with the simulated chips as its bus directly (the
    virtual board's way, no smbus2 path), stepped in simulated time: the App's own CPython cost."""
    cfg = board_file(n_chips, period_us)
    clock = FW.fdc2214_sim.SimClock(0)
    validated, _ = FW.board_config.validate(cfg)
    chips = FW.fdc2214_sim.SimBoardChips(validated, clock)
    chips.set_capacitances([68.0] * chips.n)

    class Null:
        def write(self, buf):
            pass

        def readinto(self, buf):
            return None

    app = FW.main.App(config=cfg, bus=chips.buses, serial=Null(), clock=clock)
    t0 = time.thread_time_ns()
    for _ in range(samples):
        clock.advance_us(period_us)
        app.step()
    return (time.thread_time_ns() - t0) / 1000 / samples


def measure(n_chips: int, period_us: int, seconds: float) -> dict:
    cfg = board_file(n_chips, period_us)
    clock = FW.main._TimeClock()
    chips, _adapters, buses = simulated_buses(cfg, clock)
    chips.set_capacitances([68.0] * chips.n)
    host, board_end = socket.socketpair()
    reader = Reader(host)
    reader.start()
    board = LinuxBoard(cfg, buses, SocketSerial(board_end), clock=clock)
    stop = threading.Event()
    timer = threading.Timer(seconds, stop.set)
    timer.start()
    t0 = time.monotonic()
    board.run(stop)
    wall = time.monotonic() - t0
    board.serial.close()
    reader.join(timeout=5)
    s = board.stats
    jitter = [abs(i - period_us) for i in s.intervals_us]
    return {
        "channels": 4 * n_chips,
        "samples": s.samples,
        "per_s": s.samples / wall,
        "cpu_us": s.cpu_us_per_sample(),
        "chip_us": sim_bus_cost_us(n_chips),
        "direct_us": app_direct_cost_us(n_chips, period_us),
        "jit50": percentile(jitter, 50),
        "jit99": percentile(jitter, 99),
        "late50": percentile(s.lateness_us, 50),
        "late99": percentile(s.lateness_us, 99),
        "late": s.late,
        "skipped": s.skipped,
        "received": reader.samples,
        "gaps": reader.gaps,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="per configuration")
    ap.add_argument("--period-us", type=int, default=10_000)
    args = ap.parse_args()
    logging.getLogger("capskin.linuxboard.runner").setLevel(logging.ERROR)  # its late-sample reports
    p = args.period_us
    print(f"Linux loop, period {p} us ({1e6 / p:g} samples/s configured), {args.seconds:g} s each")
    head = (
        f"{'channels':>8} {'samples/s':>9} {'CPU us/sample':>13} {'of which fake bus':>17} "
        f"{'App direct':>10} "
        f"{'jitter p50/p99 us':>17} {'late p50/p99 us':>15} {'late':>5} {'skipped':>7} {'lost':>4}"
    )
    print(head)
    b = bare_sleep_loop(p, args.seconds)
    print(
        f"{'baseline':>8} {b['samples'] / args.seconds:>9.1f} {'-':>13} {'-':>17} {'-':>10} "
        f"{b['jit50']:>8.0f}/{b['jit99']:<8.0f} {b['late50']:>7.0f}/{b['late99']:<7.0f} {b['late']:>5} "
        f"{'-':>7} {'-':>4}   (sleep to each deadline, nothing else)"
    )
    for n_chips in (1, 4):
        r = measure(n_chips, p, args.seconds)
        print(
            f"{r['channels']:>8} {r['per_s']:>9.1f} {r['cpu_us']:>13.0f} {r['chip_us']:>17.0f} "
            f"{r['direct_us']:>10.0f} "
            f"{r['jit50']:>8.0f}/{r['jit99']:<8.0f} {r['late50']:>7.0f}/{r['late99']:<7.0f} "
            f"{r['late']:>5} {r['skipped']:>7} {r['samples'] - r['received'] + r['gaps']:>4}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
