"""The simulated chip against the datasheet facts, and the driver against the simulated chip."""

from __future__ import annotations

import math
from array import array

import pytest
from capskin.paths import import_firmware_module
from hypothesis import given, settings
from hypothesis import strategies as st

sim = import_firmware_module("fdc2214_sim")
fdc = import_firmware_module("fdc2214")
i2c_bus = import_firmware_module("i2c_bus")


def rd(chip, reg):
    buf = bytearray(2)
    chip.readfrom_mem_into(chip.address, reg, buf)
    return (buf[0] << 8) | buf[1]


def wr(chip, reg, v):
    chip.writeto_mem(chip.address, reg, bytes([v >> 8, v & 0xFF]))


# Register addresses transcribed from the datasheet's register map (section 2.1,
# ../shared/reference/fdc2214.md), independently of both firmware tables.
DATASHEET_REGS = {
    "DATA_CH0": 0x00,
    "RCOUNT_CH0": 0x08,
    "SETTLECOUNT_CH0": 0x10,
    "CLOCK_DIVIDERS_CH0": 0x14,
    "STATUS": 0x18,
    "ERROR_CONFIG": 0x19,
    "CONFIG": 0x1A,
    "MUX_CONFIG": 0x1B,
    "RESET_DEV": 0x1C,
    "DRIVE_CURRENT_CH0": 0x1E,
    "MANUFACTURER_ID": 0x7E,
    "DEVICE_ID": 0x7F,
}


def test_driver_and_model_register_tables_each_match_the_datasheet():
    """The two tables are kept apart on purpose (fdc2214_sim docstring); each is checked here."""
    for name, addr in DATASHEET_REGS.items():
        assert getattr(fdc, "_" + name) == addr, ("driver", name)
        assert getattr(sim, "_" + name) == addr, ("model", name)
    assert sim._OFFSET_CH0 == 0x0C  # FDC211x only: the model knows it, the driver does not use it
    for name in ("MANUFACTURER_TI", "DEVICE_ID_FDC221X", "DEVICE_ID_FDC211X"):
        assert getattr(fdc, name) == getattr(sim, name)
    assert (fdc.MANUFACTURER_TI, fdc.DEVICE_ID_FDC221X, fdc.DEVICE_ID_FDC211X) == (0x5449, 0x3055, 0x3054)


def test_sim_reset_values_ids_and_read_only_registers():
    chip = sim.FDC2214Sim(sim.SimClock())
    assert rd(chip, 0x7E) == 0x5449 and rd(chip, 0x7F) == 0x3055
    assert rd(chip, 0x1A) == 0x2801 and rd(chip, 0x1B) == 0x020F
    assert [rd(chip, 0x08 + i) for i in range(4)] == [0x0080] * 4
    wr(chip, 0x7F, 0x1111)
    assert rd(chip, 0x7F) == 0x3055  # ids are read-only
    wr(chip, 0x1E, 0x8C40)
    assert rd(chip, 0x1E) == 0x8800  # DRIVE_CURRENT bits 10:0 read 0
    wr(chip, 0x08, 0x1234)
    wr(chip, 0x1C, 0x8000)
    assert rd(chip, 0x1C) == 0 and rd(chip, 0x08) == 0x0080  # RESET_DEV resets, reads back 0


def test_sim_bursts_and_wrong_address_nack():
    chip = sim.FDC2214Sim(sim.SimClock())
    with pytest.raises(OSError):
        chip.readfrom_mem_into(0x2A, 0x00, bytearray(4))
    with pytest.raises(OSError):
        chip.readfrom_mem_into(0x2B, 0x7F, bytearray(2))


def configured(channels=4, **kw):
    clk = sim.SimClock()
    chip = sim.FDC2214Sim(clk, channels=channels)
    for ch in range(channels):
        chip.set_capacitance_pf(ch, 50.0 + 5 * ch)
    drv = fdc.FDC2214(chip, channels=channels, **kw)
    return clk, chip, drv


def test_sim_converts_only_when_awake_with_the_datasheet_timing():
    clk, chip, drv = configured()
    period = chip.conversion_period_us()
    assert period == pytest.approx(drv.scan_period_us(), abs=4)  # 4 channels, each rounded to 1 us
    st0 = drv.read_status()
    clk.advance_us(period - 5)
    assert not drv.read_status() & 0x0040  # no DRDY before the scan completes
    clk.advance_us(10)
    st1 = drv.read_status()
    assert st1 & 0x0040 and st1 & 0x000F == 0x000F and not st0 & 0x0040
    drv.sleep()
    n = chip.conversions
    clk.advance_us(10 * period)
    drv.read_status()
    assert chip.conversions == n  # asleep: no conversions
    assert rd(chip, 0x00) == 0  # data not retained in sleep


def test_sim_msb_read_latches_lsb_and_clears_unread():
    clk, chip, drv = configured()
    clk.advance_us(chip.conversion_period_us() + 1)
    msb, lsb = rd(chip, 0x00), rd(chip, 0x01)
    assert ((msb & 0x0FFF) << 16 | lsb) == chip._count[0]
    assert not rd(chip, 0x18) & 0x0008  # CH0_UNREADCONV cleared by the data read
    chip.set_count(0, 0x0ABCDEF)
    clk.advance_us(chip.conversion_period_us() + 1)
    assert rd(chip, 0x01) == lsb  # LSB alone: still the value latched at the last MSB read
    assert (rd(chip, 0x00) & 0x0FFF, rd(chip, 0x01)) == (0x00AB, 0xCDEF)


def test_sim_count_matches_the_datasheet_example_and_formula():
    clk = sim.SimClock()
    chip = sim.FDC2214Sim(clk, l_nh=18000, c_tank_ff=0)
    wr(chip, 0x14, (1 << 12) | 1)  # FIN_SEL 1, divider 1: fREF = 40 MHz
    c_pf = 1e12 / (18e-6 * (2 * math.pi * 5e6) ** 2)  # the C that oscillates at 5 MHz
    chip.set_capacitance_pf(0, c_pf)
    assert abs(chip._count[0] - 0x02000000) <= 1  # section 4.2 example: 5 MHz / 40 MHz -> 0x0200_0000


def test_sim_error_flags_in_data_and_status_clear_on_read():
    clk, chip, drv = configured()
    chip.force_wd[2] = True
    clk.advance_us(chip.conversion_period_us() + 1)
    st = drv.read_status()
    assert st & 0x0800 and (st >> 14) == 2
    assert not drv.read_status() & 0x0800  # ERR_* clear when STATUS is read
    raw, err = array("i", [0] * 4), array("i", [0] * 4)
    drv.read_all(raw, err)
    assert err[2] == fdc.ERR_WD and err[0] == 0


def test_driver_rejects_wrong_ids_naming_what_was_read():
    chip = sim.FDC2214Sim(sim.SimClock())
    chip.device_id = 0x3054
    with pytest.raises(fdc.UnsupportedChip, match="0x3054.*12-bit"):
        fdc.FDC2214(chip)
    chip.device_id = 0xFFFF
    with pytest.raises(fdc.ChipError, match="DEVICE_ID 0xffff"):
        fdc.FDC2214(chip)
    chip.device_id, chip.manufacturer_id = 0x3055, 0x0000
    with pytest.raises(fdc.ChipError, match="MANUFACTURER_ID 0x0000"):
        fdc.FDC2214(chip)


def test_driver_writes_the_configuration_and_config_last():
    clk, chip, drv = configured(rcount=0x1000, settlecount=(10, 20, 30, 40), fin_sel=2, idrive=18)
    assert [rd(chip, 0x10 + i) for i in range(4)] == [10, 20, 30, 40]
    assert rd(chip, 0x08) == 0x1000 and rd(chip, 0x14) == 0x2001 and rd(chip, 0x1E) == 18 << 11
    assert rd(chip, 0x1B) == 0xC20D  # auto-scan CH0-3, reserved 0x0208, 10 MHz deglitch
    assert rd(chip, 0x1A) == 0x1601  # active, external clock, full-current activation
    assert rd(chip, 0x19) == 0x3821
    with pytest.raises(ValueError, match="rcount"):
        fdc.FDC2214(chip, rcount=0x80)
    with pytest.raises(ValueError, match="deglitch"):
        fdc.FDC2214(chip, deglitch=6)


def test_fdc2212_two_channels_and_two_chips_on_one_bus():
    clk = sim.SimClock()
    a, b = sim.FDC2214Sim(clk, 0x2A, channels=2), sim.FDC2214Sim(clk, 0x2B, channels=4)
    for ch in range(4):
        b.set_capacitance_pf(ch, 70.0 + ch)
    a.set_capacitance_pf(0, 40.0)
    a.set_capacitance_pf(1, 41.0)
    bus = sim.SimBus([a, b])
    da, db = fdc.FDC2214(bus, 0x2A, channels=2), fdc.FDC2214(bus, 0x2B, channels=4)
    assert rd(a, 0x1B) & 0xE000 == 0x8000  # RR_SEQUENCE 00: CH0, CH1
    clk.advance_us(int(db.scan_period_us()) + 10)
    raw, err = array("i", [0] * 6), array("i", [0] * 6)
    da.read_all(raw, err, 0)
    db.read_all(raw, err, 2)
    pf = [da.c_pf(0, raw[0], 18000, 33000), da.c_pf(1, raw[1], 18000, 33000)]
    pf += [db.c_pf(i, raw[2 + i], 18000, 33000) for i in range(4)]
    assert pf == pytest.approx([40, 41, 70, 71, 72, 73], abs=1e-4)


@settings(max_examples=60, deadline=None)
@given(c_pf=st.floats(1.0, 2000.0), fin_sel=st.sampled_from([1, 2]), divider=st.sampled_from([1, 2, 4, 5]))
def test_count_conversions_round_trip_and_fall_as_capacitance_rises(c_pf, fin_sel, divider):
    f_ref = 40_000_000 // divider
    n = fdc.c_pf_to_count(c_pf, fin_sel, f_ref, 18000, 33000)
    assert fdc.count_to_c_pf(n, fin_sel, f_ref, 18000, 33000) == pytest.approx(c_pf, rel=1e-9)
    assert fdc.c_pf_to_count(c_pf + 0.01, fin_sel, f_ref, 18000, 33000) < n
    # the simulated chip rounds to the same count
    clk = sim.SimClock()
    chip = sim.FDC2214Sim(clk)
    wr(chip, 0x14, (fin_sel << 12) | divider)
    chip.set_capacitance_pf(0, c_pf)
    assert abs(chip._count[0] - n) <= 0.5 + 1e-6 or chip._count[0] == 0x0FFFFFFF


def test_smbus2_adapter_reads_with_a_repeated_start_and_writes_in_one_message():
    import ctypes

    class FakeSMBus:  # smbus2.SMBus.i2c_rdwr: one I2C_RDWR ioctl per call
        def __init__(self):
            self.calls = []

        def i2c_rdwr(self, *msgs):
            self.calls.append([(m.flags & 1, m.addr, m.len if m.flags & 1 else bytes(m)) for m in msgs])
            for m in msgs:
                if m.flags & 1:  # I2C_M_RD
                    ctypes.memmove(m.buf, b"\x30\x55", m.len)

    bus = i2c_bus.SMBus2I2C(smbus=FakeSMBus())
    buf = bytearray(2)
    bus.readfrom_mem_into(0x2A, 0x7F, buf)
    bus.writeto_mem(0x2A, 0x1A, b"\x16\x01")
    assert buf == b"\x30\x55"
    read, write = bus.smbus.calls
    assert read == [(0, 0x2A, b"\x7f"), (1, 0x2A, 2)]  # pointer, repeated start, read 2 bytes
    assert write == [(0, 0x2A, b"\x1a\x16\x01")]


def test_sim_and_driver_reads_allocate_nothing_on_micropython(micropython):
    code = """
import fdc2214_sim, fdc2214, micropython
from array import array
clk = fdc2214_sim.SimClock()
chip = fdc2214_sim.FDC2214Sim(clk)
for c in range(4):
    chip.set_capacitance_pf(c, 60.0 + c)
drv = fdc2214.FDC2214(chip)
raw = array('i', [0] * 4)
err = array('i', [0] * 4)
def loop():
    n = 0
    micropython.heap_lock()
    try:
        for i in range(500):
            clk.advance_us(10000)
            if drv.read_all(raw, err) & 0x0040:
                n += 1
    finally:
        micropython.heap_unlock()
    return n
print(loop(), raw[0], drv.c_pf(0, raw[0], 18000, 33000))
"""
    n, raw0, c0 = micropython.run(code).text.split()
    assert int(n) == 500 and abs(float(c0) - 60.0) < 1e-4
