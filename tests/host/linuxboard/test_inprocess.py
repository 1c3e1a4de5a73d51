"""`[[boards]] port = "linux:/dev/i2c-1"`: the daemon runs the board's App itself, on the real
clock, and its session reads the same frames as from a USB board. The bus is the smbus2-compatible
fake over the simulated chip (this machine has no /dev/i2c-1)."""

from __future__ import annotations

import dataclasses
import errno
import logging
import os
import time

import pytest
from capskin.app.daemon import Daemon
from capskin.config import default_config
from capskin.link.transport import LinkLost
from capskin.linuxboard import buses
from capskin.linuxboard.firmware import firmware
from capskin.linuxboard.sim_smbus import SimI2CAdapter
from capskin.linuxboard.transport import LinuxBoardTransport
from capskin.linuxboard.transport import open_port as open_transport
from capskin.protocol import Deframer, Hello, RequestHello, Sample, decode, encode_frame

FW = firmware()


@pytest.fixture
def sim_bus(monkeypatch):
    """/dev/i2c-1 is a simulated adapter with one FDC2214 on the real clock."""
    chip = FW.fdc2214_sim.FDC2214Sim(FW.main._TimeClock())
    for ch in range(4):
        chip.set_capacitance_pf(ch, 50.0 + ch)
    adapter = SimI2CAdapter(chip, "/dev/i2c-1")
    opened = []

    def opener(path):
        assert path == "/dev/i2c-1"
        opened.append(path)
        return adapter.open()

    monkeypatch.setattr(buses, "smbus2_opener", opener)
    return adapter


def _read_until(transport, pred, timeout_s=60.0):
    d, seen = Deframer(), []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for p in d.feed(transport.read_available()):
            seen.append(decode(p))
            if pred(seen):
                return seen
        time.sleep(0.005)
    return seen


def test_the_linux_port_runs_the_firmware_in_process(sim_bus):
    t = open_transport("linux:/dev/i2c-1")
    try:
        assert isinstance(t, LinuxBoardTransport)
        t.write(encode_frame(RequestHello(seq=1)))
        seen = _read_until(t, lambda s: sum(isinstance(m, Sample) for m in s) >= 20)
        assert any(isinstance(m, Hello) for m in seen)
        samples = [m for m in seen if isinstance(m, Sample)]
        assert len(samples) >= 20 and list(samples[-1].raw) == sorted(samples[-1].raw, reverse=True)
        assert sim_bus.shapes[(("W", 1), ("R", 2))] > 0  # reads went through I2C_RDWR
    finally:
        t.close()
    assert not t._thread.is_alive()


def test_a_daemon_with_a_linux_port_makes_decisions_from_it(sim_bus):
    cfg = default_config()
    cfg = dataclasses.replace(cfg, boards=(dataclasses.replace(cfg.boards[0], port="linux:/dev/i2c-1"),))
    d = Daemon(cfg, status=False)
    d.build()
    d.until = lambda: d.sessions[0].status.frames >= 30
    assert d.run() == 0
    assert d.sessions[0].hello is not None and d.pipeline.latest


def test_an_unusable_bus_is_a_lost_link_that_says_why(monkeypatch, caplog):
    def denied(path):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), path)

    monkeypatch.setattr(buses, "smbus2_opener", denied)
    with pytest.raises(LinkLost, match="permission denied: add the user to the i2c group"):
        open_transport("linux:/dev/i2c-1")
    with pytest.raises(LinkLost, match="nope.json"):
        open_transport("linux:/nope.json")
    cfg = default_config()
    cfg = dataclasses.replace(cfg, boards=(dataclasses.replace(cfg.boards[0], port="linux:/dev/i2c-1"),))
    d = Daemon(cfg, status=False, stop_after_s=0.3)
    d.build()
    with caplog.at_level(logging.WARNING):
        d.run()
    assert "i2c group" in caplog.text
