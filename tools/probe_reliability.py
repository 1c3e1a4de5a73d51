#!/usr/bin/env python3
"""Reliability probes (issue 17): hostile inputs per class against the decoders, the session, the
firmware's command handler, the joint source and the daemon; unknown link states; kill -9 while
recording. Prints the README "Reliability" table; asserts nothing.

Each class counts inputs tried and what must stay 0: exceptions out of the isolation boundary
(daemon exits), records or status words reading "clear" while the board is unknown, recoverable
frames lost through damage. kill -9 runs real `capskin run` processes against a fake board and
kills them from this process; seconds lost = newest frame printed minus newest frame in the file.

    .venv/bin/python tools/probe_reliability.py            # full (a few minutes)
    .venv/bin/python tools/probe_reliability.py --quick    # fewer inputs per class
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import cbor2

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "capskin"]
sys.path.insert(0, str(ROOT / "tests"))

from capskin.app.status import sensor_state  # noqa: E402
from capskin.config import EXAMPLE_TOML  # noqa: E402
from capskin.joints.sources import JointInput, UdpJointSource  # noqa: E402
from capskin.paths import import_firmware_module  # noqa: E402
from capskin.protocol import (  # noqa: E402
    ProtocolError,
    decode,
    encode,
    frame,
)
from capskin.record.mcap_reader import read_recording  # noqa: E402
from support.fake_board import FakeBoard  # noqa: E402
from support.session_rig import CH, PERIOD_US, SessionRig, hello, sample  # noqa: E402

HUGE = 10**4400
POOL = [
    HUGE,
    -HUGE,
    2**64,
    2**64 - 1,
    -(2**64),
    1.0,
    float("nan"),
    True,
    None,
    "x",
    b"",
    [],
    {},
    [HUGE],
    [1] * 9,
]
CMD_POOL = [
    2**64,
    2**64 - 1,
    -(2**64),
    1.0,
    float("nan"),
    True,
    None,
    "x",
    b"",
    [],
    {},
    [19],
    [1, [2]],
    {-1: 2**63},
]


def hostile_payload(rng: random.Random) -> bytes:
    m = cbor2.loads(encode(sample(rng.randrange(65536))))
    how = rng.randrange(4)
    if how == 0:
        m[rng.choice(sorted(m))] = rng.choice(POOL + [rng.randrange(-(2**70), 2**70)])
    elif how == 1:
        del m[rng.choice(sorted(m))]
    elif how == 2:
        m = {k: rng.choice(POOL) for k in rng.sample(range(12), rng.randrange(1, 8))}
        m[0], m[1] = 1, rng.choice([1, 2, 3, 4, 5, 6, 7, 16, 99])
    else:
        body = cbor2.dumps(m)
        key = rng.choice(sorted(m))
        return bytes([0xA0 | (len(m) + 1)]) + body[1:] + cbor2.dumps(key) + cbor2.dumps(rng.choice(POOL))
    data = cbor2.dumps(m)
    return data if len(data) <= 2048 else cbor2.dumps({0: 1, 1: 2, 2: HUGE})


class Rig(SessionRig):
    """The tests' session rig, counting what escapes a poll instead of raising it."""

    def __init__(self) -> None:
        super().__init__()
        self.crashes = 0

    def step(self) -> None:
        try:
            super().step()
        except Exception:  # noqa: BLE001 - what the probe counts
            self.crashes += 1


def clear_without_c(decisions: list[dict]) -> int:
    return sum(1 for d in decisions for s in d["sensors"].values() if not s["degraded"] and s["c"] is None)


def probe_decoders(n: int, rng: random.Random) -> dict:
    wire = import_firmware_module("wire")
    host_bad = fw_bad = 0
    for i in range(n):
        data = (
            hostile_payload(rng) if i % 2 else bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200)))
        )
        try:
            decode(data)
        except ProtocolError:
            pass
        except Exception:  # noqa: BLE001
            host_bad += 1
        try:
            wire.decode_message(data)
        except (ValueError, UnicodeError):
            pass
        except Exception:  # noqa: BLE001
            fw_bad += 1
    return {
        "class": "payloads into both decoders (hostile CBOR, random bytes)",
        "tried": n,
        "exits": host_bad + fw_bad,
    }


def probe_session_frames(n: int, rng: random.Random) -> dict:
    rig = Rig()
    rig.feed(b"", 1)
    rig.feed(frame(encode(hello())))
    seq, sent_good = 0, 0
    for _ in range(n):
        rig.feed(frame(hostile_payload(rng)) + frame(encode(sample(seq))))
        seq += 1
        sent_good += 1
    got = {d["seq"] for d in rig.frames()}
    lost = sum(1 for s in range(seq) if s % 65536 not in got)
    return {
        "class": "valid-CRC frames with hostile CBOR (session + pipeline)",
        "tried": n,
        "exits": rig.crashes,
        "clear_unknown": clear_without_c(rig.decisions()),
        "good_lost": lost,
    }


def probe_damage(n: int, rng: random.Random) -> dict:
    """Good frames with random byte damage between them: undamaged frames must all come through."""
    rig = Rig()
    rig.feed(b"", 1)
    rig.feed(frame(encode(hello())))
    intact: list[int] = []
    for i in range(n):
        f = bytearray(frame(encode(sample(i))))
        if rng.random() < 0.3:  # damage the body (never its delimiter): flip, drop or insert bytes
            pos = rng.randrange(len(f) - 1)
            op = rng.randrange(3)
            if op == 0:
                f[pos] ^= 1 << rng.randrange(8)
            elif op == 1:
                del f[pos]
            else:
                f.insert(pos, rng.randrange(256))
        else:
            intact.append(i)
        rig.feed(bytes(f))
    got = {d["seq"] for d in rig.frames()}
    return {
        "class": "frames with byte damage (flip, drop, insert)",
        "tried": n,
        "exits": rig.crashes,
        "good_lost": sum(1 for i in intact if i not in got),
        "note": f"{len(intact)} intact frames",
    }


def probe_hello(rng: random.Random) -> dict:
    tried = refused = bad = crashes = 0
    values = [0, 1, 3, 2**64 - 1, 2**32, 999_999_999]
    for field in ("l_nh", "c_tank_ff", "f_ref_hz", "fin_sel", "period_us", "param"):
        for value in values:
            for param in range(16) if field == "param" else [None]:
                if field == "period_us":
                    h = hello(period_us=value)
                elif field == "param":
                    h = hello(params={param: value})
                else:
                    h = hello(
                        channels=(
                            dataclasses.replace(
                                CH, **{field: min(value, 3) if field == "fin_sel" else value}
                            ),
                        )
                        * 4
                    )
                rig = Rig()
                rig.feed(b"", 1)
                rig.feed(frame(encode(h)) + b"".join(frame(encode(sample(i))) for i in range(10)), 3)
                tried += 1
                refused += rig.session.state == "failed"
                bad += clear_without_c(rig.decisions())
                crashes += rig.crashes
    return {
        "class": "hello with hostile constants (l_nh, c_tank, f_ref, fin_sel, period_us, params)",
        "tried": tried,
        "exits": crashes,
        "clear_unknown": bad,
        "note": f"{refused} refused by name",
    }


def probe_unknown() -> dict:
    """A board killed for 12 s and restarted: every record unknown in the gap, none clear."""
    rig = Rig()
    rig.feed(b"", 1)
    rig.feed(frame(encode(hello())) + b"".join(frame(encode(sample(i))) for i in range(100)), 100)
    start = len(rig.decisions())
    last_frame_ns = rig.now_ns - 100 * PERIOD_US * 1000
    for _ in range(1200):
        rig.feed(b"")
    gap = rig.decisions()[start:]
    clear = sum(
        1 for d in gap for s in d["sensors"].values() if sensor_state(s) == "clear" or not s["degraded"]
    )
    words = {sensor_state(s) for s in rig.pipe.latest.values()}
    times = [d["timestamp"] for d in gap]
    max_gap = max(b - a for a, b in zip(times, times[1:], strict=False))
    gap_frames = (rig.now_ns - last_frame_ns) / (PERIOD_US * 1000) - 1
    rig.feed(frame(encode(hello())) + b"".join(frame(encode(sample(i))) for i in range(5)), 5)
    return {
        "class": "board silent 12 s then restarted (seq from 0)",
        "tried": len(gap),
        "exits": rig.crashes,
        "clear_unknown": clear + ("clear" in words),
        "note": f"records every <= {max_gap * 1e3:.0f} ms; drop counter {rig.session.status.dropped} "
        f"for a {gap_frames:.0f}-frame gap",
    }


def probe_commands(n: int, rng: random.Random) -> dict:
    sim, main, keys, wire = (import_firmware_module(m) for m in ("fdc2214_sim", "main", "keys", "wire"))
    clk = sim.SimClock()

    class Ser:
        def __init__(self):
            self.inbox, self.out = bytearray(), []

        def write(self, b):
            self.out.append(bytes(b))

        def readinto(self, b):
            k = min(len(b), len(self.inbox))
            if not k:
                return None
            b[:k] = self.inbox[:k]
            del self.inbox[:k]
            return k

    ser = Ser()
    app = main.App(bus=sim.FDC2214Sim(clk), serial=ser, clock=clk)
    app.running = True
    wrong = crashes = 0
    ping = frame(cbor2.dumps({0: 1, 1: 19, 2: 4242}))
    for _ in range(n):
        cmd = {
            0: 1 if rng.random() < 0.7 else rng.choice(CMD_POOL),
            1: rng.choice([16, 17, 18, 19, 20] + POOL[3:8]),
        }
        cmd[2] = rng.randrange(10000) if rng.random() < 0.7 else rng.choice(CMD_POOL)
        for key in rng.sample([3, 4, 9, 22, 23, 99], rng.randrange(3)):
            cmd[key] = rng.choice(
                CMD_POOL + [{rng.randrange(16): rng.randrange(-(2**40), 2**40)}, rng.randrange(2**33)]
            )
        ser.inbox += frame(cbor2.dumps(cmd)) + ping
        try:
            for _ in range(6):
                clk.advance_us(10000)
                app.step()
        except Exception:  # noqa: BLE001
            crashes += 1
        d = wire.Deframer(4096)
        answers = [
            t
            for o in ser.out
            for p in d.feed(o, len(o))
            for t, _ in [wire.decode_message(bytes(p))]
            if t in (keys.MSG_ACK, keys.MSG_NACK)
        ]
        ser.out = []
        wrong += len(answers) != 2
        app.running = True  # a fuzzed stop is not a failure: the board returns to the REPL by design
    return {
        "class": "firmware commands (fuzzed CBOR), CPython",
        "tried": n,
        "exits": crashes,
        "note": f"{wrong} without exactly one answer",
    }


def probe_joints(n: int, rng: random.Random) -> dict:
    ji = JointInput(["j1"], 0.2)
    now = [time.time()]
    src = UdpJointSource(ji, "127.0.0.1", 0, clock=lambda: now[0])
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    big = int("1" + "0" * 400)
    hostile = [
        {"angles_rad": {"j1": big}},
        {"timestamp": int(now[0]), "angles_rad": {"j1": 0.1}},
        {"timestamp": 1e300, "angles_rad": {"j1": 0.1}},
        {"timestamp": now[0] + 86400, "angles_rad": {"j1": 0.1}},
        {"timestamp": -1e300, "angles_rad": {"j1": 0.1}},
        {"timestamp": big, "angles_rad": [0.1]},
        {"type": big, "angles_rad": [0.1]},
    ]
    crashes = stale_after = 0
    for i in range(n):
        h = rng.choice(hostile)
        data = (
            json.dumps(h).encode()
            if i % 3
            else bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
        )
        tx.sendto(data, src.address)
        now[0] += 0.01
        tx.sendto(json.dumps({"angles_rad": {"j1": 0.2}}).encode(), src.address)
        deadline = time.monotonic() + 5
        pushed = ji.buffer.n_pushed
        try:
            while ji.buffer.n_pushed == pushed and time.monotonic() < deadline:
                src.poll()
        except Exception:  # noqa: BLE001
            crashes += 1
        stale_after += ji.buffer.at(now[0]).stale
    src.close()
    tx.close()
    return {
        "class": "UDP joint datagrams (400-digit ints, int/1e300/day-ahead timestamps, bytes)",
        "tried": n,
        "exits": crashes,
        "note": f"{stale_after} frames stale after a good datagram",
    }


def probe_daemon(n_frames: int, rng: random.Random, tmp: Path) -> dict:
    """A real `capskin run`: hostile valid-CRC frames injected by the fake board; alive after?"""
    with FakeBoard() as fb:
        p = subprocess.Popen(
            CLI + ["run", "--port", fb.url, "--jsonl", "--no-status"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        lines: list[str] = []
        t = threading.Thread(target=lambda: lines.extend(p.stdout), daemon=True)
        t.start()
        end = time.monotonic() + 60
        while not lines and time.monotonic() < end:
            time.sleep(0.05)
        for _ in range(n_frames):
            fb.inject(frame(hostile_payload(rng)))
            time.sleep(0.002)
        before = len(lines)
        time.sleep(1.0)
        alive = p.poll() is None
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=30)
        t.join(timeout=10)
        err = p.stderr.read()
    after = len(lines) - before
    return {
        "class": "`capskin run` process, hostile frames from the board",
        "tried": n_frames,
        "exits": int(not alive) + err.count("Traceback"),
        "note": f"{after} records in the second after; rc {p.returncode}",
    }


def probe_kill9(delays: list[tuple[bool, float]], tmp: Path) -> dict:
    lost_s: list[float] = []
    official_ok = no_file = failed = 0
    for i, (after_frame, delay) in enumerate(delays):
        rec = tmp / f"k{i}.mcap"
        cfg = tmp / "c.toml"
        cfg.write_text(EXAMPLE_TOML)
        with FakeBoard() as fb:
            p = subprocess.Popen(
                CLI
                + [
                    "run",
                    "--config",
                    str(cfg),
                    "--port",
                    fb.url,
                    "--jsonl",
                    "--no-status",
                    "--record",
                    str(rec),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
            )
            lines: list[str] = []
            t = threading.Thread(target=lambda p=p, lines=lines: lines.extend(p.stdout), daemon=True)
            t.start()
            end = time.monotonic() + 60
            while after_frame and not any('"seq"' in x for x in lines) and time.monotonic() < end:
                time.sleep(0.01)
            time.sleep(delay)
            p.send_signal(signal.SIGKILL)
            p.wait(timeout=30)
            t.join(timeout=10)
        printed = [r for r in (json.loads(x) for x in lines) if "link" not in r]
        if not rec.exists() or rec.stat().st_size < 8:  # killed before the recorder wrote its header
            no_file += 1
            lost_s.append(0.0 if not printed else printed[-1]["timestamp"] - printed[0]["timestamp"])
            continue
        r = subprocess.run(CLI + ["recover", str(rec)], capture_output=True, text=True, timeout=120)
        fixed = tmp / f"k{i}.recovered.mcap"
        failed += r.returncode != 0
        if r.returncode == 0:
            from mcap.reader import make_reader

            with open(fixed, "rb") as f:
                n_official = sum(1 for _ in make_reader(f).iter_messages())
            info, msgs = read_recording(fixed)
            official_ok += n_official == len(msgs)
            recorded = [m.json() for m in msgs if m.topic == "/capskin/decisions"]
            if printed:
                ref = recorded[-1]["timestamp"] if recorded else printed[0]["timestamp"]
                lost_s.append(printed[-1]["timestamp"] - ref)
            else:
                lost_s.append(0.0)
    return {
        "class": "kill -9 while recording (flush_s 1.0), then `capskin recover`",
        "tried": len(delays),
        "exits": 0,
        "lost_s": max(lost_s) if lost_s else None,
        "note": f"official reader reads every message of {official_ok} recovered files; {failed} recover "
        f"failures; {no_file} killed before the file existed; seconds lost "
        + ", ".join(f"{x:.2f}" for x in lost_s),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer inputs per class")
    ap.add_argument("--seed", type=int, default=17)
    args = ap.parse_args(argv)
    logging.disable(logging.CRITICAL)  # the boundaries log each kind; the table is the output
    scale = 0.1 if args.quick else 1.0
    rng = random.Random(args.seed)
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rows = [
            probe_decoders(int(20000 * scale), rng),
            probe_session_frames(int(5000 * scale), rng),
            probe_damage(int(20000 * scale), rng),
            probe_hello(rng),
            probe_unknown(),
            probe_commands(int(5000 * scale), rng),
            probe_joints(int(2000 * scale), rng),
            probe_daemon(int(2000 * scale), rng, tmp),
            probe_kill9(
                [(False, 0.3), (False, 1.0), (True, 0.0), (True, 0.5), (True, 1.5), (True, 4.0)], tmp
            ),
        ]
    print('| input class | inputs tried | daemon exits | "clear" while unknown | good frames lost | notes |')
    print("|---|---:|---:|---:|---:|---|")
    for r in rows:
        lost = r.get("good_lost", "")
        if r.get("lost_s") is not None:
            lost = f"<= {r['lost_s']:.2f} s"
        print(
            f"| {r['class']} | {r['tried']} | {r['exits']} | {r.get('clear_unknown', '')} | {lost} "
            f"| {r.get('note', '')} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
