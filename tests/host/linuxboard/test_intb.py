"""INTB through gpiod: the line spec, the edge source's use of libgpiod 2's request API (a fake
module with its shape), and the fallback to polling when gpiod is not installed."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import pytest
from capskin.linuxboard import intb


def test_line_specs():
    assert intb.parse_line("/dev/gpiochip0:17") == ("/dev/gpiochip0", 17)
    assert intb.parse_line("gpiochip4:5") == ("/dev/gpiochip4", 5)
    for bad in ("17", "gpiochip0:", "gpiochip0:x"):
        with pytest.raises(ValueError, match="expected CHIP:LINE"):
            intb.parse_line(bad)


def test_without_gpiod_there_is_no_edge_source_and_the_loop_polls(monkeypatch):
    monkeypatch.setitem(sys.modules, "gpiod", None)  # import gpiod raises ImportError
    assert intb.open_intb("/dev/gpiochip0:17") is None


class FakeRequest:
    def __init__(self, events: list[int]) -> None:
        self.fd = 42
        self.events = events  # edges per read_edge_events() batch
        self.released = False

    def wait_edge_events(self, timeout):
        assert timeout == 0  # drain never blocks
        return bool(self.events)

    def read_edge_events(self):
        return [object()] * self.events.pop(0)

    def release(self):
        self.released = True


def test_edges_are_requested_falling_with_pull_up_and_drained_without_blocking():
    calls = []
    req = FakeRequest([2, 1])
    enums = SimpleNamespace(
        Direction=SimpleNamespace(INPUT="in"),
        Edge=SimpleNamespace(FALLING="falling"),
        Bias=SimpleNamespace(PULL_UP="pull-up"),
    )
    fake = SimpleNamespace(
        line=enums,
        LineSettings=lambda **kw: kw,
        request_lines=lambda chip, consumer, config: calls.append((chip, consumer, config)) or req,
    )
    edges = intb.GpiodEdges(fake, "/dev/gpiochip0", 17)
    settings = {"direction": "in", "edge_detection": "falling", "bias": "pull-up"}
    assert calls == [("/dev/gpiochip0", "capskin-intb", {17: settings})]
    assert edges.fileno() == 42 and edges.drain() == 3 and edges.drain() == 0
    edges.close()
    assert req.released

    def refuse(chip, consumer, config):
        raise PermissionError(13, "Permission denied")

    with pytest.raises(intb.EdgeSourceError, match="INTB /dev/gpiochip0:17: Permission denied"):
        intb.GpiodEdges(
            SimpleNamespace(line=enums, LineSettings=lambda **kw: kw, request_lines=refuse),
            "/dev/gpiochip0",
            17,
        )
