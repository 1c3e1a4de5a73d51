"""The FDC2214's INTB (data ready, active low) as a GPIO edge through gpiod, where it is installed.

The firmware polls STATUS and needs no INTB; on a Linux board the line saves a stale read: when
a sample is due and the chip has signalled no conversion since the last one, the loop waits up to
`wait_us` for the falling edge (see runner.py). Without gpiod (an optional import, `pip install
gpiod==2.5.0`) or without a line configured, the loop polls as on a microcontroller.

    edges = open_intb("/dev/gpiochip0:17")   # None without gpiod; EdgeSourceError if unusable
"""

from __future__ import annotations

from typing import Any, Protocol


class EdgeSourceError(RuntimeError):
    """The INTB line cannot be used; the message names the chip and line."""


class EdgeSource(Protocol):
    def fileno(self) -> int: ...
    def drain(self) -> int: ...  # falling edges since the last drain (never blocks)
    def close(self) -> None: ...


def parse_line(spec: str) -> tuple[str, int]:
    """'/dev/gpiochip0:17' or 'gpiochip0:17' -> (chip path, line offset); ValueError if not."""
    chip, sep, line = spec.rpartition(":")
    if not sep or not chip or not line.isdigit():
        raise ValueError(f"INTB line {spec!r}: expected CHIP:LINE, e.g. /dev/gpiochip0:17")
    return (chip if chip.startswith("/") else f"/dev/{chip}"), int(line)


class GpiodEdges:
    """Falling edges of one line through libgpiod 2 (`gpiod.request_lines`), pull-up enabled."""

    def __init__(self, gpiod: Any, chip: str, line: int) -> None:
        line_enums = gpiod.line  # Bias, Direction, Edge (libgpiod 2's Python names, checked on 2.5.0)
        settings = gpiod.LineSettings(
            direction=line_enums.Direction.INPUT,
            edge_detection=line_enums.Edge.FALLING,
            bias=line_enums.Bias.PULL_UP,
        )
        try:
            self.request = gpiod.request_lines(chip, consumer="capskin-intb", config={line: settings})
        except OSError as exc:
            raise EdgeSourceError(f"INTB {chip}:{line}: {exc.strerror or exc}") from exc
        self.name = f"{chip}:{line}"

    def fileno(self) -> int:
        return int(self.request.fd)

    def drain(self) -> int:
        n = 0
        while self.request.wait_edge_events(0):
            n += len(self.request.read_edge_events())
        return n

    def close(self) -> None:
        self.request.release()


def open_intb(spec: str) -> GpiodEdges | None:
    """The INTB edge source for `spec`, or None when gpiod is not installed (the loop polls)."""
    chip, line = parse_line(spec)
    try:
        import gpiod
        import gpiod.line  # noqa: F401 - the enums GpiodEdges uses
    except ImportError:
        return None
    return GpiodEdges(gpiod, chip, line)
