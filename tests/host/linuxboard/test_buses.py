"""Opening /dev/i2c-N on Linux: errors that name the file and the fix; a bus that goes and comes back."""

from __future__ import annotations

import errno
import os

import pytest
from capskin.linuxboard.board_file import linux_board_file
from capskin.linuxboard.buses import BusError, ReopeningSMBus, explain, open_buses
from capskin.linuxboard.firmware import firmware
from capskin.linuxboard.sim_smbus import SimI2CAdapter

FW = firmware()


def test_permission_denied_says_to_join_the_i2c_group_and_a_missing_bus_names_its_file():
    denied = explain("/dev/i2c-1", PermissionError(errno.EACCES, os.strerror(errno.EACCES)))
    assert "/dev/i2c-1" in denied and "i2c group" in denied and "usermod -aG i2c" in denied
    missing = explain("/dev/i2c-4", FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT)))
    assert missing.startswith("/dev/i2c-4 does not exist") and "raspi-config" in missing


def test_open_buses_refuses_a_machine_bus_and_reports_the_open_error():
    cfg, _ = FW.board_config.validate({})  # the default board file: a machine.I2C bus
    with pytest.raises(BusError, match=r'buses\[0\].kind is "machine".*smbus2'):
        open_buses(cfg, opener=lambda p: None)

    def denied(path):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), path)

    cfg, _ = FW.board_config.validate(linux_board_file(3))
    with pytest.raises(BusError, match=r"/dev/i2c-3: permission denied: add the user to the i2c group"):
        open_buses(cfg, opener=denied)


def test_a_bus_that_goes_away_is_reopened_when_it_is_back():
    clock = FW.fdc2214_sim.SimClock(0)
    adapter = SimI2CAdapter(FW.fdc2214_sim.FDC2214Sim(clock), "/dev/i2c-1")
    bus = ReopeningSMBus("/dev/i2c-1", opener=lambda p: adapter.open())
    i2c = FW.i2c_bus.SMBus2I2C(smbus=bus)
    buf = memoryview(bytearray(2))
    i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    adapter.remove()
    with pytest.raises(OSError) as e:
        i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    assert e.value.errno == errno.ENODEV and "/dev/i2c-1 went away" in str(e.value)
    with pytest.raises(OSError) as e:  # the device file is gone too: the error names it
        i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    assert e.value.errno == errno.ENOENT and "/dev/i2c-1 does not exist" in str(e.value)
    adapter.nack = 1  # a NACK is not a lost bus: passed through, the handle kept
    adapter.restore()
    with pytest.raises(OSError) as e:
        i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    assert e.value.errno == errno.EREMOTEIO
    i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    assert bytes(buf) == b"\x54\x49" and bus.reopens == 1 and bus.lost == 1
