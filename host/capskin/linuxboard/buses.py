"""The board file's smbus2 buses on Linux: /dev/i2c-N opened with errors that say what to do.

`EACCES` names the `i2c` group, a missing device file names the file and how I2C is enabled on a
Raspberry Pi. `ReopeningSMBus` outlives its bus: when the adapter goes away (ENODEV, EBADF) the
handle is dropped and the next transaction opens the device file again, so the firmware's own
fault handling (three failed reads: chip offline, re-initialised every second) ends in recovery
once the bus is back, as on a microcontroller. NACKs (EREMOTEIO) and timeouts pass unchanged.
"""

from __future__ import annotations

import errno
import os
from collections.abc import Callable
from typing import Any

GONE_ERRNOS = (errno.ENODEV, errno.EBADF)  # the adapter behind an open handle is no more

Opener = Callable[[str], Any]  # device path -> an smbus2.SMBus-like handle (raises OSError)


class BusError(RuntimeError):
    """A bus that cannot be used; the message names the device file and the fix."""


def bus_path(bus_id: int) -> str:
    return f"/dev/i2c-{bus_id}"


def explain(path: str, exc: OSError) -> str:
    """One line for an OSError opening `path`: what it means and what to do."""
    if exc.errno == errno.EACCES:
        return (
            f"{path}: permission denied: add the user to the i2c group "
            "(sudo usermod -aG i2c $USER, then log in again) or run as a user in it"
        )
    if exc.errno == errno.ENOENT:
        return (
            f"{path} does not exist: enable I2C (sudo raspi-config nonint do_i2c 0, or "
            "dtparam=i2c_arm=on in /boot/firmware/config.txt and reboot) and check the bus number "
            "(ls /dev/i2c-*)"
        )
    return f"{path}: {exc.strerror or exc}"


def smbus2_opener(path: str) -> Any:
    import smbus2

    return smbus2.SMBus(path)


class ReopeningSMBus:
    """An smbus2.SMBus on `path` that reopens the device file after its adapter went away."""

    def __init__(self, path: str, opener: Opener = smbus2_opener) -> None:
        self.path = path
        self._opener = opener
        self.reopens = 0
        self.lost = 0
        try:
            self._bus: Any = opener(path)
        except OSError as exc:
            raise BusError(explain(path, exc)) from exc

    def _handle(self) -> Any:
        if self._bus is None:
            try:
                self._bus = self._opener(self.path)
            except OSError as exc:
                raise OSError(exc.errno, explain(self.path, exc)) from exc
            self.reopens += 1
        return self._bus

    def i2c_rdwr(self, *msgs: Any) -> None:
        bus = self._handle()
        try:
            bus.i2c_rdwr(*msgs)
        except OSError as exc:
            if exc.errno in GONE_ERRNOS:
                self.lost += 1
                self._drop()
                raise OSError(exc.errno, f"{self.path} went away ({os.strerror(exc.errno)})") from exc
            raise

    def _drop(self) -> None:
        bus, self._bus = self._bus, None
        try:
            bus.close()
        except OSError:
            pass

    def close(self) -> None:
        if self._bus is not None:
            self._drop()


def open_buses(config: dict[str, Any], opener: Opener = smbus2_opener) -> list[Any]:
    """The firmware's SMBus2I2C adapter for each of the (validated) board file's buses.

    Raises BusError naming the bus when one is not an smbus2 bus or cannot be opened."""
    from capskin.linuxboard.firmware import firmware

    i2c_bus = firmware().i2c_bus
    out: list[Any] = []
    try:
        for i, b in enumerate(config["buses"]):
            if b["kind"] != "smbus2":
                raise BusError(
                    f'buses[{i}].kind is "{b["kind"]}": a Linux board reaches its chips through '
                    f'smbus2 ("kind": "smbus2", "id": N for /dev/i2c-N)'
                )
            out.append(i2c_bus.SMBus2I2C(smbus=ReopeningSMBus(bus_path(b["id"]), opener)))
    except BusError:
        for a in out:
            a.close()
        raise
    return out
