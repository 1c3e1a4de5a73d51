"""The smbus2-compatible fake: I2C_RDWR messages as the kernel takes them, Linux errnos, and the
firmware's SMBus2I2C adapter reading the simulated chip through it exactly as directly."""

from __future__ import annotations

import errno

import pytest
from capskin.linuxboard.firmware import firmware
from capskin.linuxboard.sim_smbus import SimI2CAdapter
from hypothesis import given, settings
from hypothesis import strategies as st

FW = firmware()
WRITABLE = [0x08, 0x09, 0x0A, 0x0B, 0x10, 0x11, 0x12, 0x13, 0x14, 0x15, 0x16, 0x17, 0x19, 0x1B, 0x1E, 0x1F]


def _chip():
    clock = FW.fdc2214_sim.SimClock(0)
    return clock, FW.fdc2214_sim.FDC2214Sim(clock)


def test_a_register_read_is_one_transaction_write_pointer_then_repeated_start_read():
    _, chip = _chip()
    adapter = SimI2CAdapter(chip)
    i2c = FW.i2c_bus.SMBus2I2C(smbus=adapter.open())
    buf = bytearray(2)
    i2c.readfrom_mem_into(0x2A, 0x7F, memoryview(buf))
    assert (buf[0] << 8) | buf[1] == 0x3055  # DEVICE_ID
    i2c.writeto_mem(0x2A, 0x08, memoryview(bytearray(b"\x12\x34")))
    assert adapter.shapes == {(("W", 1), ("R", 2)): 1, (("W", 3),): 1}
    i2c.readfrom_mem_into(0x2A, 0x08, memoryview(buf))
    assert bytes(buf) == b"\x12\x34"


def test_faults_are_the_kernels_errnos():
    _, chip = _chip()
    adapter = SimI2CAdapter(chip, "/dev/i2c-7")
    bus = adapter.open()
    i2c = FW.i2c_bus.SMBus2I2C(smbus=bus)
    buf = memoryview(bytearray(2))
    adapter.nack = 1
    with pytest.raises(OSError) as e:
        i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    assert e.value.errno == errno.EREMOTEIO
    with pytest.raises(OSError) as e:  # nobody at 0x2b: the chip does not acknowledge
        i2c.readfrom_mem_into(0x2B, 0x7E, buf)
    assert e.value.errno == errno.EREMOTEIO
    adapter.timeout = 1
    with pytest.raises(OSError) as e:
        i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    assert e.value.errno == errno.ETIMEDOUT
    i2c.readfrom_mem_into(0x2A, 0x7E, buf)  # the bus works again
    assert bytes(buf) == b"\x54\x49"
    adapter.remove()
    with pytest.raises(OSError) as e:  # a handle opened before the adapter went away
        i2c.readfrom_mem_into(0x2A, 0x7E, buf)
    assert e.value.errno == errno.ENODEV
    with pytest.raises(FileNotFoundError) as e2:
        adapter.open()
    assert e2.value.filename == "/dev/i2c-7"
    adapter.restore()
    adapter.denied = True
    with pytest.raises(PermissionError):
        adapter.open()


def test_smbus_block_calls_work_too():
    _, chip = _chip()
    bus = SimI2CAdapter(chip).open()
    bus.write_i2c_block_data(0x2A, 0x09, [0xAB, 0xCD])
    assert bus.read_i2c_block_data(0x2A, 0x09, 2) == [0xAB, 0xCD]
    bus.close()
    with pytest.raises(OSError) as e:
        bus.read_i2c_block_data(0x2A, 0x09, 2)
    assert e.value.errno == errno.EBADF


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(WRITABLE), st.integers(0, 0xFFFF)), min_size=1, max_size=30))
def test_through_smbus2_the_chip_reads_as_through_machine_i2c(writes):
    """Same writes to twin chips, one directly (as machine.I2C), one through SMBus2I2C + the fake:
    every register reads the same afterwards."""
    _, direct = _chip()
    _, twin = _chip()
    i2c = FW.i2c_bus.SMBus2I2C(smbus=SimI2CAdapter(twin).open())
    for reg, v in writes:
        data = bytes(((v >> 8) & 0xFF, v & 0xFF))
        direct.writeto_mem(0x2A, reg, data)
        i2c.writeto_mem(0x2A, reg, memoryview(bytearray(data)))
    a, b = bytearray(2), bytearray(2)
    for reg in [*WRITABLE, 0x1A, 0x1C, 0x7E, 0x7F]:
        direct.readfrom_mem_into(0x2A, reg, a)
        i2c.readfrom_mem_into(0x2A, reg, memoryview(b))
        assert a == b, hex(reg)
