"""`capskin board serve`: the firmware's App on a Linux board (Raspberry Pi class), as a service.

The chip is on /dev/i2c-N through smbus2; the host side is a pty (as a USB board's /dev/ttyACM0)
or a TCP listener on 127.0.0.1 (`socket://` URL), so `capskin run --port` works unchanged.
`--simulate` puts the simulated FDC2214 behind the same smbus2 path (no /dev/i2c needed).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from typing import Any


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "serve",
        help="run the firmware on this Linux board (FDC2214 on /dev/i2c-N) and serve it on a pty or TCP",
        description="Runs firmware/'s App under CPython with the board file's smbus2 buses and gives it a "
        "serial side a host opens like a USB board: the pty path (default) or the socket:// URL is printed "
        "on stdout. A host `stop` or SIGTERM ends it.",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--board-file", metavar="FILE.json", help="board file (buses of kind smbus2)")
    src.add_argument("--bus", type=int, default=1, help="I2C bus number without a board file (/dev/i2c-N)")
    side = p.add_mutually_exclusive_group()
    side.add_argument("--tcp", metavar="[HOST:]PORT", help="serve on TCP (127.0.0.1 unless HOST; PORT 0 any)")
    side.add_argument("--link", metavar="PATH", help="pty (default) with a symlink at PATH to its path")
    p.add_argument("--intb", metavar="CHIP:LINE", help="INTB through gpiod, e.g. /dev/gpiochip0:17")
    p.add_argument("--drdy-wait-us", type=int, default=2000, help="longest wait for INTB at a due sample")
    sim = p.add_argument_group("simulated chip (no hardware)")
    sim.add_argument(
        "--simulate",
        nargs="?",
        const="",
        metavar="SCENARIO",
        help="simulated FDC2214s behind the smbus2 path, driven by a skin scenario (none: nobody near)",
    )
    sim.add_argument("--seed", type=int, default=0, help="scenario random seed")
    sim.add_argument("--fast", action="store_true", help="simulated time as fast as the host reads")
    sim.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second (paced)")
    p.add_argument("--log-level", choices=["debug", "info", "warning", "error"], default="info")
    p.set_defaults(func=run)


def parse_tcp(spec: str) -> tuple[str, int]:
    """'8000' or 'host:8000' -> (host, port); host defaults to 127.0.0.1 (ValueError if bad)."""
    host, sep, port = spec.rpartition(":")
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"--tcp {spec!r}: expected [HOST:]PORT with PORT 0..65535")
    return (host if sep and host else "127.0.0.1"), int(port)


def board_file(args: argparse.Namespace) -> dict[str, Any]:
    """The board file: --board-file, or the defaults on /dev/i2c-<--bus> (ValueError if bad)."""
    from capskin.linuxboard.board_file import board_file_for

    if args.board_file:
        return board_file_for(args.board_file)
    if not 0 <= args.bus <= 255:
        raise ValueError(f"--bus {args.bus}: valid 0..255")
    return board_file_for(f"/dev/i2c-{args.bus}")


def _serial_side(args: argparse.Namespace) -> tuple[Any, str]:
    from capskin.linuxboard.serial_side import PtySerial, TcpSerial

    if args.tcp is not None:
        host, port = parse_tcp(args.tcp)
        tcp = TcpSerial(host, port)
        return tcp, tcp.url
    pty = PtySerial(link=args.link)
    return pty, pty.path + (f" (link {args.link})" if args.link else "")


def _board(args: argparse.Namespace, config: dict[str, Any], serial: Any) -> Any:
    if args.simulate is not None:
        from capskin.cli.sim import source_for
        from capskin.linuxboard.simulated import SimulatedBoard

        source = source_for(args.simulate or None, args.seed)
        duration = getattr(source, "duration_s", None)
        return SimulatedBoard(
            source, config, serial, fast=args.fast, speed=args.speed, duration_s=duration and float(duration)
        )
    from capskin.linuxboard.buses import open_buses
    from capskin.linuxboard.firmware import firmware
    from capskin.linuxboard.intb import open_intb
    from capskin.linuxboard.runner import LinuxBoard

    validated, _ = firmware().board_config.validate(config)
    intb = None
    if args.intb:
        intb = open_intb(args.intb)
        if intb is None:
            logging.getLogger("capskin.board").warning("gpiod not installed: INTB unused, the loop polls")
    return LinuxBoard(config, open_buses(validated), serial, intb=intb, drdy_wait_us=args.drdy_wait_us)


def run(args: argparse.Namespace) -> int:
    from capskin.linuxboard.buses import BusError
    from capskin.linuxboard.intb import EdgeSourceError

    fmt = "%(asctime)s %(levelname)s %(name)s: %(message)s"
    logging.basicConfig(level=args.log_level.upper(), format=fmt, stream=sys.stderr)
    if args.speed <= 0:
        print(f"capskin board serve: --speed {args.speed} is not positive", file=sys.stderr)
        return 2
    serial = None
    try:
        config = board_file(args)
        serial, where = _serial_side(args)
        board = _board(args, config, serial)
    except KeyError as exc:
        print(f"capskin board serve: {exc.args[0]}", file=sys.stderr)
        return _close(serial, 2)
    except (ValueError, BusError, EdgeSourceError, OSError) as exc:
        print(f"capskin board serve: {exc}", file=sys.stderr)
        return _close(serial, 2)
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    what = "simulated chip" if args.simulate is not None else "smbus2"
    print(where.split(" ")[0], flush=True)
    print(f"capskin board serve: firmware on {what}, host side {where}; SIGTERM stops it", file=sys.stderr)
    try:
        board.run(stop)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        board.close()
        serial.close()
    summary = getattr(board, "summary", None)
    if summary is not None:
        print(f"capskin board serve: {summary()}", file=sys.stderr)
    return 0


def _close(serial: Any, rc: int) -> int:
    if serial is not None:
        serial.close()
    return rc
