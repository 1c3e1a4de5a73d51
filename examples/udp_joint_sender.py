#!/usr/bin/env python3
"""Example robot-controller side: send joint angles to `capskin run` over UDP (JSON or CBOR).

One datagram per sample:
    {"type": "joints", "timestamp": <time.time() float s>, "angles_rad": {"j1": ..., "j2": ...}}
The daemon listens on [joints] udp_host:udp_port (127.0.0.1:9871 by default) when
[joints] source = "udp". Usage:
    python examples/udp_joint_sender.py --names j1 j2 --rate 100 --seconds 10 [--cbor]
"""

from __future__ import annotations

import argparse
import json
import math
import socket
import sys
import time


def message(names: list[str], t_s: float) -> dict:
    # a slow sine per joint stands in for the controller's measured positions
    angles = {n: 0.5 * math.sin(0.2 * math.pi * t_s + i) for i, n in enumerate(names)}
    return {"type": "joints", "timestamp": t_s, "angles_rad": angles}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=9871)
    p.add_argument("--names", nargs="+", default=["j1", "j2"])
    p.add_argument("--rate", type=float, default=100.0, help="messages per second")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--cbor", action="store_true", help="send CBOR instead of JSON")
    args = p.parse_args(argv)
    if args.cbor:
        import cbor2

        encode = cbor2.dumps
    else:

        def encode(m: dict) -> bytes:
            return json.dumps(m, separators=(",", ":")).encode()

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    end = time.time() + args.seconds
    while (now := time.time()) < end:
        sock.sendto(encode(message(args.names, now)), (args.host, args.port))
        time.sleep(1.0 / args.rate)
    return 0


if __name__ == "__main__":
    sys.exit(main())
