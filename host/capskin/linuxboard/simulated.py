"""A Linux board without a chip: the App through smbus2's interface to the simulated FDC2214s.

Everything between the App and the bus is the Linux board's own path (`open_buses`:
ReopeningSMBus and the firmware's SMBus2I2C, over `SimI2CAdapter`s), and the chips are built from
the board file as the virtual board builds them (`fdc2214_sim.SimBoardChips`). Time is simulated,
ticked `tick_us` at a time as the virtual board ticks, and a skin source sets the capacitances
every tick; so for the same scenario the frames are the virtual board's, and the decisions the
host makes from them too. `fast` runs as fast as the host reads (simulated time starts when a
host first connects, and waits while it does not read); otherwise paced to wall time x `speed`.
"""

from __future__ import annotations

import select
import threading
import time
from typing import Any

from capskin.linuxboard.buses import bus_path, open_buses
from capskin.linuxboard.firmware import firmware
from capskin.linuxboard.sim_smbus import SimI2CAdapter

END_MARGIN_S = 0.3  # as capskin run's simulated board: the last frames get out
TICKS_MASK = 0x3FFFFFFF


def simulated_buses(config: dict[str, Any], clock: Any) -> tuple[Any, list[SimI2CAdapter], list[Any]]:
    """(chips, adapters, buses) for a board file: fdc2214_sim.SimBoardChips on `clock`, one
    SimI2CAdapter per bus (its /dev/i2c-N path), and the Linux board's own adapters over them."""
    fw = firmware()
    cfg, _errors = fw.board_config.validate(config)  # the App reports the errors itself
    chips = fw.fdc2214_sim.SimBoardChips(cfg, clock)
    pairs = zip(chips.buses, cfg["buses"], strict=True)
    adapters = [SimI2CAdapter(bus, bus_path(b["id"])) for bus, b in pairs]
    by_path = {a.path: a for a in adapters}
    return chips, adapters, open_buses(cfg, opener=lambda path: by_path[path].open())


class SimulatedBoard:
    """The App on simulated chips in simulated time; `adapters` are the buses' fault switches."""

    def __init__(
        self,
        source: Any,
        config: dict[str, Any],
        serial: Any,
        *,
        tick_us: int = 1000,
        fast: bool = False,
        speed: float = 1.0,
        duration_s: float | None = None,
    ) -> None:
        if tick_us <= 0 or speed <= 0:
            raise ValueError("tick_us and speed must be positive")
        fw = firmware()
        self.fw = fw
        self.source = source
        self.serial = serial
        self.tick_us = tick_us
        self.fast = fast
        self.speed = speed
        self.duration_s = duration_s
        self.clock = fw.fdc2214_sim.SimClock(0)
        self.chips, self.adapters, self.buses = simulated_buses(config, self.clock)
        self.app = fw.main.App(config=config, bus=self.buses, serial=serial, clock=self.clock)
        self.app.running = True
        self.t_us = 0
        self.ticks = 0

    def tick(self) -> None:
        """One tick: time, capacitances, one App.step() (as the virtual board's glue does)."""
        self.t_us += self.tick_us
        self.clock.advance_us((self.t_us - self.clock.t_us) & TICKS_MASK)
        self.chips.set_capacitances(self.source.sample(self.t_us / 1e6).c_pf)
        self.app.step_or_fault()
        self.ticks += 1

    def done(self) -> bool:
        d = self.duration_s
        return not self.app.running or (d is not None and self.t_us / 1e6 >= d + END_MARGIN_S)

    def _wait_io(self, timeout_s: float) -> None:
        r, w = self.serial.fds()
        select.select(r, w, [], timeout_s)

    def run(self, stop_event: threading.Event | None = None) -> None:
        """Tick until the scenario is over, a host `stop`, or `stop_event`."""
        stopped = stop_event.is_set if stop_event is not None else (lambda: False)
        wall0, sim0 = time.monotonic(), self.t_us
        high = getattr(self.serial, "max_pending", 1 << 18) // 4
        while not self.done() and not stopped():
            if self.fast:
                if not self.serial.connected or self.serial.backlog > high:
                    self.app.poll_commands()  # a host connecting speaks first (request_hello)
                    self._wait_io(0.05)
                    continue
            else:
                due_us = (time.monotonic() - wall0) * 1e6 * self.speed - (self.t_us - sim0)
                if due_us < self.tick_us:
                    self.app.poll_commands()
                    self._wait_io((self.tick_us - due_us) / 1e6 / self.speed)
                    continue
            self.tick()
        self.serial_flush()

    def serial_flush(self, timeout_s: float = 2.0) -> None:
        """Let the last frames reach a connected host before the side is closed."""
        end = time.monotonic() + timeout_s
        while self.serial.backlog and self.serial.connected and time.monotonic() < end:
            self.app.poll_commands()
            self._wait_io(0.02)

    def close(self) -> None:
        for b in self.buses:
            b.close()
