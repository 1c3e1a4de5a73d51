"""An `smbus2.SMBus`-compatible bus over the simulated FDC2214, with a Linux adapter's failures.

`SimI2CAdapter` is one simulated /dev/i2c-N: the simulated chips behind it (an `fdc2214_sim`
chip or SimBus), and what a Linux I2C adapter does wrong: a NACK is `EREMOTEIO` (as i2c-bcm2835
reports it), a stuck bus `ETIMEDOUT`, a removed adapter makes every open handle fail with
`ENODEV` and the device file vanish (`ENOENT` on open), a file the user may not open `EACCES`.
`SimSMBus` is an open handle: `i2c_rdwr(*msgs)` takes smbus2's `i2c_msg` list as the kernel's
I2C_RDWR ioctl does (a write then a read is a repeated start, no stop between), and the SMBus
block calls are there too.

    adapter = SimI2CAdapter(sim_chip_or_bus, "/dev/i2c-1")
    bus = adapter.open()          # or SimSMBus(adapter)
    adapter.nack = 3; adapter.timeout = 1; adapter.remove(); adapter.restore()
"""

from __future__ import annotations

import ctypes
import errno
import os
from collections import Counter
from typing import Any

I2C_M_RD = 0x0001  # <linux/i2c.h>


class SimI2CAdapter:
    """A simulated /dev/i2c-N; fault switches count transactions to fail (as fdc2214_sim's)."""

    def __init__(self, target: Any, path: str = "/dev/i2c-1") -> None:
        self.target = target  # readfrom_mem_into(addr, reg, buf) / writeto_mem(addr, reg, buf)
        self.path = path
        self.present = True
        self.denied = False
        self.nack = 0
        self.timeout = 0
        self.generation = 0  # bumped by remove(): handles opened before it are stale
        self.transactions = 0
        self.shapes: Counter[tuple[tuple[str, int], ...]] = Counter()  # ((R|W, length), ...) per rdwr
        self._pointer: dict[int, int] = {}

    def open(self) -> SimSMBus:
        return SimSMBus(self)

    def remove(self) -> None:
        """The adapter goes away (a USB-I2C bridge unplugged, the driver unbound)."""
        self.present = False
        self.generation += 1

    def restore(self) -> None:
        self.present = True

    def _fail(self) -> None:
        if self.nack:
            self.nack -= 1
            raise OSError(errno.EREMOTEIO, os.strerror(errno.EREMOTEIO))
        if self.timeout:
            self.timeout -= 1
            raise OSError(errno.ETIMEDOUT, os.strerror(errno.ETIMEDOUT))

    def transfer(self, msgs: tuple[Any, ...]) -> None:
        """One combined transaction: each write sets the register pointer (and writes what follows
        it), each read reads from the pointer. The chip's own NACK (fdc2214_sim raises errno 19, as
        machine.I2C does) is EREMOTEIO here, as the kernel reports it."""
        self.transactions += 1
        self.shapes[tuple(("R" if m.flags & I2C_M_RD else "W", int(m.len)) for m in msgs)] += 1
        self._fail()
        try:
            for m in msgs:
                addr = int(m.addr)
                if m.flags & I2C_M_RD:
                    buf = bytearray(int(m.len))
                    self.target.readfrom_mem_into(addr, self._pointer.get(addr, 0), buf)
                    ctypes.memmove(m.buf, bytes(buf), len(buf))
                else:
                    data = ctypes.string_at(m.buf, int(m.len))
                    if not data:
                        raise OSError(errno.EREMOTEIO, "empty write")
                    self._pointer[addr] = data[0]
                    if len(data) > 1:
                        self.target.writeto_mem(addr, data[0], data[1:])
        except OSError as exc:
            if exc.errno in (errno.ETIMEDOUT, errno.EREMOTEIO):
                raise
            raise OSError(errno.EREMOTEIO, os.strerror(errno.EREMOTEIO)) from exc


class SimSMBus:
    """An open handle on a SimI2CAdapter, with smbus2.SMBus's calls; OSError as the kernel's."""

    def __init__(self, adapter: SimI2CAdapter) -> None:
        if not adapter.present:
            raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), adapter.path)
        if adapter.denied:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), adapter.path)
        self.adapter = adapter
        self._generation = adapter.generation
        self.fd: int | None = 3  # smbus2.SMBus has an fd; nothing reads it here

    def _check(self) -> SimI2CAdapter:
        if self.fd is None:
            raise OSError(errno.EBADF, os.strerror(errno.EBADF))
        if self._generation != self.adapter.generation:
            raise OSError(errno.ENODEV, os.strerror(errno.ENODEV))
        return self.adapter

    def i2c_rdwr(self, *msgs: Any) -> None:
        self._check().transfer(msgs)

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int, force: Any = None) -> list[int]:
        from smbus2 import i2c_msg

        rd = i2c_msg.read(i2c_addr, length)
        self.i2c_rdwr(i2c_msg.write(i2c_addr, [register]), rd)
        return list(rd)

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: list[int], force: Any = None) -> None:
        from smbus2 import i2c_msg

        self.i2c_rdwr(i2c_msg.write(i2c_addr, [register, *data]))

    def close(self) -> None:
        self.fd = None

    def __enter__(self) -> SimSMBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
