#!/usr/bin/env python3
"""Zenoh vs UDP out of the daemon: latency device frame -> subscriber callback, and frames/s.

Prints a table, asserts nothing. The live Pipeline (device answer, no joints) runs here on
pre-encoded frames of 4 and 64 sensors (bench_daemon.make_frames); its decisions go to one output,
UDP (the PlotJuggler sink, JSON) or Zenoh (`[outputs.zenoh]`, with and without the ROS 2 types),
and a subscriber in its own process on 127.0.0.1 takes them. Latency: frames paced at the board's
100 Hz, time from handing the frame to the pipeline to the subscriber's callback, both on
CLOCK_MONOTONIC (one clock for every process on Linux); median and 99th percentile, and how many
arrived. Throughput: frames as fast as the pipeline goes; the cost is this process's CPU time per
frame (every thread, Zenoh's included; best of `--repeats`), so a loaded machine makes it noisier
but not slower, and "frames/s" is what one core would hand over. The same run's "no output" line
is the pipeline alone. UDP carries the decisions only; Zenoh also every raw device frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_daemon import PERIOD_S, make_frames  # noqa: E402
from capskin.config import JointsConfig, SensorConfig, default_config  # noqa: E402
from capskin.config.schema import OutputsConfig, OutputsZenohConfig, ZenohConfig  # noqa: E402
from capskin.link.session import DeviceMessage  # noqa: E402
from capskin.outputs.base import Fanout  # noqa: E402
from capskin.pipeline.live import Pipeline  # noqa: E402
from capskin.protocol import Deframer, decode  # noqa: E402


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def child(transport: str, port: int, out: str) -> int:
    """The subscriber: record (seq, monotonic ns) per decision until stdin closes."""
    got: list[tuple[int, int]] = []
    announced = [False]

    def on(data: bytes) -> None:
        t = time.monotonic_ns()
        seq = json.loads(data).get("seq", -1)
        got.append((seq, t))
        if not announced[0]:
            announced[0] = True
            print("first", flush=True)

    if transport == "udp":
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        sock.bind(("127.0.0.1", port))
        print("ready", flush=True)
        while True:
            r, _, _ = select.select([sock, sys.stdin], [], [])
            if sys.stdin in r:
                break
            on(sock.recv(65535))
    else:
        import zenoh

        c = zenoh.Config()
        c.insert_json5("mode", '"peer"')
        c.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
        c.insert_json5("connect/endpoints", "[]")
        c.insert_json5("scouting/multicast/enabled", "false")
        s = zenoh.open(c)
        sub = s.declare_subscriber("capskin/*/*/decisions", lambda sample: on(sample.payload.to_bytes()))
        print("ready", flush=True)
        sys.stdin.read()
        sub.undeclare()
        s.close()
    Path(out).write_text("\n".join(f"{a} {b}" for a, b in got))
    return 0


def make_cfg(k: int, transport: str):
    sensors = tuple(SensorConfig(f"s{i}", i) for i in range(k))
    cfg = default_config()
    board = dataclasses.replace(cfg.boards[0], port="bench", sensors=sensors, chips=max(1, (k + 3) // 4))
    return dataclasses.replace(
        cfg,
        boards=(board,),
        joints=JointsConfig(),
        outputs=OutputsConfig(
            zenoh=OutputsZenohConfig(
                enabled=True,
                robot="bench",
                ros2=transport.startswith("zenoh+ros2"),
                per_sensor=transport == "zenoh+ros2",
            )
        ),
    )


def sink_for(transport: str, cfg, port: int):
    if transport == "udp":
        from capskin.outputs.streams import UdpSink

        return UdpSink("127.0.0.1", port)
    from capskin.outputs.zenoh_out import ZenohSink

    zc = ZenohConfig(listen=(), connect=(f"tcp/127.0.0.1:{port}",))
    return ZenohSink(dataclasses.replace(cfg, zenoh=zc))


def run_case(k: int, transport: str, hello, hb: bytes, data: bytes, paced: bool, tmp: Path) -> dict:
    cfg = make_cfg(k, transport)
    out = Fanout()
    proc = None
    result_file = tmp / f"{transport}-{k}-{paced}.txt"
    if transport != "none":
        port = free_port(socket.SOCK_DGRAM if transport == "udp" else socket.SOCK_STREAM)
        kind = "udp" if transport == "udp" else "zenoh"
        proc = subprocess.Popen(
            [sys.executable, __file__, "--child", kind, str(port), str(result_file)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert proc.stdout.readline().strip() == "ready"
        sink = sink_for(transport, cfg, port)
        out.add(sink)
        warm = {"timestamp": 0.0, "t": 0.0, "board": "board0", "seq": -1, "sensors": {}}
        while True:  # until the subscriber hears us (the Zenoh link and declarations are up)
            sink.send("/capskin/decisions", warm, 0, 0)
            r, _, _ = select.select([proc.stdout], [], [], 0.05)
            if r:
                assert proc.stdout.readline().strip() == "first"
                break
    pipe = Pipeline(cfg, out, None)
    pipe.on_device(DeviceMessage("board0", hb, hello, 0))
    sent: dict[int, int] = {}
    frames = list(Deframer().feed(data))
    t_start = time.process_time()
    next_t = time.monotonic()
    for i, payload in enumerate(frames):
        if paced:
            next_t += PERIOD_S
            time.sleep(max(0.0, next_t - time.monotonic()))
        msg = decode(payload)
        t_ns = time.monotonic_ns()
        sent[msg.seq] = t_ns
        pipe.on_device(DeviceMessage("board0", payload, msg, 1_000_000_000_000 + i * 10_000_000))
    if proc is not None:
        time.sleep(1.0)  # let the last ones arrive (the output's own threads' work is counted too)
    cpu_s = time.process_time() - t_start
    res = {"cpu_us": cpu_s / len(frames) * 1e6, "n": len(frames), "got": None, "lat": None}
    if proc is not None:
        out.close()
        proc.stdin.close()
        proc.wait(timeout=60)
        got = [tuple(map(int, x.split())) for x in result_file.read_text().splitlines() if x]
        lat = sorted((t - sent[s]) / 1e3 for s, t in got if s in sent)
        res["got"] = len([1 for s, _ in got if s in sent])
        if lat:
            res["lat"] = (lat[len(lat) // 2], lat[min(len(lat) - 1, int(len(lat) * 0.99))])
    return res


TRANSPORTS = (("none", "no output (pipeline alone)"), ("udp", "UDP JSON"), ("zenoh", "Zenoh"),
              ("zenoh+ros2", "Zenoh + ROS 2 types (CDR)"),
              ("zenoh+ros2-frames", "Zenoh + ROS 2 types, per_sensor = false"))  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--child", nargs=3, metavar=("KIND", "PORT", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--frames", type=int, default=3000, help="frames per throughput run")
    ap.add_argument("--paced-frames", type=int, default=300, help="frames per latency run (100 Hz)")
    ap.add_argument("--sensors", type=int, nargs="+", default=[4, 64])
    ap.add_argument("--repeats", type=int, default=3, help="throughput runs per case (best CPU time)")
    args = ap.parse_args()
    if args.child:
        return child(args.child[0], int(args.child[1]), args.child[2])
    import tempfile

    print(
        f"Zenoh vs UDP out of the daemon on 127.0.0.1, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}"
    )
    print(
        "| sensors | output | CPU µs/frame | frames/s (one core) | received (flood) "
        "| received (100 Hz) | latency median µs | latency p99 µs |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for k in args.sensors:
            hello, hb, data = make_frames(k, args.frames)
            _, _, paced_data = make_frames(k, args.paced_frames)
            for transport, label in TRANSPORTS:
                runs = [run_case(k, transport, hello, hb, data, False, tmp) for _ in range(args.repeats)]
                thr = min(runs, key=lambda r: r["cpu_us"])
                got = "-" if thr["got"] is None else f"{min(r['got'] for r in runs)}/{thr['n']}"
                lat = (
                    run_case(k, transport, hello, hb, paced_data, True, tmp) if transport != "none" else None
                )
                if lat is None or lat["lat"] is None:
                    med = p99 = paced = "-"
                else:
                    med, p99 = f"{lat['lat'][0]:.0f}", f"{lat['lat'][1]:.0f}"
                    paced = f"{lat['got']}/{lat['n']}"
                us = thr["cpu_us"]
                print(
                    f"| {k} | {label} | {us:.0f} | {1e6 / us:,.0f} | {got} | {paced} | {med} | {p99} |",
                    flush=True,
                )
    print(f"(a board sends {1 / PERIOD_S:.0f} frames/s; latency runs paced at that rate)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
