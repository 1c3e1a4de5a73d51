"""Register-level FDC2212/FDC2214 model behind the I2C adapter interface, for tests and the simulator.

Portable Python (MicroPython and CPython). Facts from docs ../shared/reference/fdc2214.md (section
numbers below); behaviour the datasheet leaves open is marked "assumed" here and in DESIGN.md.

    clock = SimClock()
    chip = FDC2214Sim(clock, address=0x2A, channels=4, f_clk_hz=40_000_000, l_nh=18000, c_tank_ff=33000)
    chip.set_capacitance_pf(0, 68.0)      # floats here, once; reads later allocate nothing
    bus = chip                            # or SimBus([chip_a, chip_b]) for several chips on one bus
    bus.readfrom_mem_into(0x2A, 0x7F, buf2); bus.writeto_mem(0x2A, 0x1A, b"\\x1e\\x01")

Conversions run only while CONFIG.SLEEP_MODE_EN = 0, channel by channel (auto-scan RR_SEQUENCE or
ACTIVE_CHAN), each taking tS + tC + tSD (section 4.4) of the clock, rounded to whole microseconds.
Fault switches: `nack`, `timeout` (count of transactions to fail), `flip_mask`/`flip_count` (XOR
into read data), `device_id`/`manufacturer_id` (wrong ids), `force_wd`/`force_aw` (per channel).

The register map below is this model's own copy, written from the datasheet, on purpose: the model
is the oracle the driver is tested against, so a table shared with fdc2214.py would carry a wrong
address into both and every driver test would still pass. tests/firmware/test_fdc2214.py checks
both tables against the datasheet's addresses (section 2.1) instead.
"""

import math

from keys import C_TANK_FF_DEFAULT, F_REF_HZ_DEFAULT, L_NH_DEFAULT

try:
    from micropython import const
except ImportError:  # CPython

    def const(x):
        return x


_DATA_CH0 = const(0x00)
_RCOUNT_CH0 = const(0x08)
_OFFSET_CH0 = const(0x0C)
_SETTLECOUNT_CH0 = const(0x10)
_CLOCK_DIVIDERS_CH0 = const(0x14)
_STATUS = const(0x18)
_ERROR_CONFIG = const(0x19)
_CONFIG = const(0x1A)
_MUX_CONFIG = const(0x1B)
_RESET_DEV = const(0x1C)
_DRIVE_CURRENT_CH0 = const(0x1E)
_MANUFACTURER_ID = const(0x7E)
_DEVICE_ID = const(0x7F)
_N_REGS = const(0x80)

_ENODEV = const(19)  # what machine.I2C raises on a NACK
_ETIMEDOUT = const(110)
_FULL_SCALE = const(0x0FFFFFFF)
_TICKS_MASK = const(0x3FFFFFFF)  # MicroPython ticks wrap at 2**30
_TICKS_HALF = const(0x20000000)

RESET_VALUES = {_RCOUNT_CH0: 0x0080, _CONFIG: 0x2801, _MUX_CONFIG: 0x020F}  # section 2.1
DEVICE_ID_FDC221X = const(0x3055)
DEVICE_ID_FDC211X = const(0x3054)
MANUFACTURER_TI = const(0x5449)


def ticks_diff(new, old):
    """Signed difference of two 30-bit tick values (as time.ticks_diff), small ints only."""
    return ((new - old + _TICKS_HALF) & _TICKS_MASK) - _TICKS_HALF


class SimClock:
    """Simulated microsecond clock with `ticks_us()` (wrapping like MicroPython's) and `advance_us`."""

    def __init__(self, t_us=0):
        self.t_us = t_us & _TICKS_MASK

    def ticks_us(self):
        return self.t_us

    def advance_us(self, dt_us):
        self.t_us = (self.t_us + dt_us) & _TICKS_MASK


class SimBus:
    """Several simulated chips on one bus, dispatched by I2C address (absent address -> NACK)."""

    def __init__(self, chips):
        self.chips = {}
        for chip in chips:
            self.chips[chip.address] = chip

    def _chip(self, addr):
        chip = self.chips.get(addr)
        if chip is None:
            raise OSError(_ENODEV)
        return chip

    def readfrom_mem_into(self, addr, reg, buf):
        self._chip(addr).readfrom_mem_into(addr, reg, buf)

    def writeto_mem(self, addr, reg, buf):
        self._chip(addr).writeto_mem(addr, reg, buf)


class FDC2214Sim:
    """One simulated chip. `channels` = 4 (FDC2214) or 2 (FDC2212); `device_id` may be changed."""

    def __init__(
        self,
        clock,
        address=0x2A,
        channels=4,
        f_clk_hz=F_REF_HZ_DEFAULT,  # the tank table's defaults (keys.toml [tank])
        l_nh=L_NH_DEFAULT,
        c_tank_ff=C_TANK_FF_DEFAULT,
    ):
        self.clock = clock
        self.address = address
        self.channels = channels
        self.f_clk_hz = f_clk_hz
        self.l_nh = l_nh
        self.c_tank_ff = c_tank_ff
        self.device_id = DEVICE_ID_FDC221X
        self.manufacturer_id = MANUFACTURER_TI
        self.nack = 0
        self.timeout = 0
        self.flip_mask = 0
        self.flip_count = 0
        self.force_wd = [False] * 4
        self.force_aw = [False] * 4
        self.c_pf = [0.0] * 4
        self.conversions = 0
        self._count = [0] * 4  # the count each channel converts to, computed when inputs change
        self._wd = [False] * 4  # watchdog condition from the configuration (section 8)
        self._regs = [0] * _N_REGS
        self._lsb_latch = [0] * 4
        self._dwell_us = [0] * 4
        self._seq = [0, 1, 2, 3]
        self._seq_len = 1
        self._seq_pos = 0
        self._acc_us = 0
        self._last_us = clock.ticks_us()
        self.reset()

    # ---- inputs -------------------------------------------------------------------------------
    def set_capacitance_pf(self, ch, c_pf):
        """Electrode capacitance on channel `ch` in pF; the count is precomputed here (floats)."""
        self.c_pf[ch] = c_pf
        self._recount(ch)

    def set_count(self, ch, raw):
        """Drive the converted count directly (exact, for cross-interpreter tests)."""
        self.c_pf[ch] = None
        self._count[ch] = raw & _FULL_SCALE

    def _recount(self, ch):
        c_pf = self.c_pf[ch]
        if c_pf is None:
            return
        clk = self._regs[_CLOCK_DIVIDERS_CH0 + ch]
        fin_sel = (clk >> 12) & 3
        divider = clk & 0x3FF
        c_f = (self.c_tank_ff / 1000.0 + c_pf) * 1e-12
        if divider == 0 or fin_sel not in (1, 2) or c_f <= 0:
            self._wd[ch] = True  # FREF_DIVIDER = 0 reserved, FIN_SEL 0/3 reserved (assumed)
            self._count[ch] = 0
            return
        f_sensor = 1.0 / (2.0 * math.pi * math.sqrt(self.l_nh * 1e-9 * c_f))  # section 4.3
        f_ref = self.f_clk_hz / divider
        f_in = f_sensor / fin_sel
        self._wd[ch] = f_in >= f_ref / 4  # section 4.1: fIN < fREF/4
        count = int(f_in / f_ref * 268435456.0 + 0.5)  # section 4.2: DATA = fIN/fREF * 2**28
        self._count[ch] = _FULL_SCALE if count > _FULL_SCALE else count

    # ---- I2C adapter interface ---------------------------------------------------------------
    def _transaction(self, addr, n):
        if addr != self.address:
            raise OSError(_ENODEV)
        if self.nack:
            self.nack -= 1
            raise OSError(_ENODEV)
        if self.timeout:
            self.timeout -= 1
            raise OSError(_ETIMEDOUT)
        if n != 2:
            raise OSError(_ENODEV)  # no auto-increment bursts (section 3): NACK, assumed

    def readfrom_mem_into(self, addr, reg, buf):
        self._transaction(addr, len(buf))
        self._advance()
        v = self._read(reg)
        if self.flip_count:
            self.flip_count -= 1
            v ^= self.flip_mask
        buf[0] = (v >> 8) & 0xFF
        buf[1] = v & 0xFF

    def writeto_mem(self, addr, reg, buf):
        self._transaction(addr, len(buf))
        self._advance()
        self._write(reg, (buf[0] << 8) | buf[1])

    # ---- register semantics ------------------------------------------------------------------
    def reset(self):
        """Power-on / RESET_DEV values (section 2.1): asleep, no data."""
        regs = self._regs
        for i in range(_N_REGS):
            regs[i] = 0
        for i in range(4):
            regs[_RCOUNT_CH0 + i] = RESET_VALUES[_RCOUNT_CH0]
            self._lsb_latch[i] = 0
        regs[_CONFIG] = RESET_VALUES[_CONFIG]
        regs[_MUX_CONFIG] = RESET_VALUES[_MUX_CONFIG]
        self._reschedule()

    def _present(self, ch):
        return ch < self.channels

    def _read(self, reg):
        regs = self._regs
        if reg == _MANUFACTURER_ID:
            return self.manufacturer_id
        if reg == _DEVICE_ID:
            return self.device_id
        if reg < 0x08:
            ch = reg >> 1
            if not self._present(ch):
                return 0
            if reg & 1:
                return self._lsb_latch[ch]  # LSB alone returns the value latched at the MSB read
            v = regs[reg]
            self._lsb_latch[ch] = regs[reg + 1]
            regs[reg] = v & 0x0FFF  # flag bits clear when read (section 2.2)
            regs[_STATUS] &= ~(8 >> ch)  # CHx_UNREADCONV clears
            return v
        if reg == _STATUS:
            v = regs[_STATUS]
            regs[_STATUS] = v & 0x000F  # ERR_*, ERR_CHAN clear on read; DRDY clears too (assumed)
            return v
        if reg == _RESET_DEV:
            return regs[reg] & 0x7FFF  # bit 15 always reads 0
        if _DRIVE_CURRENT_CH0 <= reg <= _DRIVE_CURRENT_CH0 + 3:
            return regs[reg] & 0xF800  # bits 10:0 read 0
        if reg >= _N_REGS:
            return 0
        return regs[reg]

    def _write(self, reg, v):
        regs = self._regs
        if reg < 0x08 or reg == _STATUS or reg >= 0x7E or reg == 0x1D:
            return  # read-only or absent: ignored
        if reg == _RESET_DEV:
            if v & 0x8000:
                self.reset()
                return
            regs[reg] = v & 0x0600
            return
        was_asleep = regs[_CONFIG] & 0x2000
        regs[reg] = v
        if _CLOCK_DIVIDERS_CH0 <= reg <= _CLOCK_DIVIDERS_CH0 + 3:
            self._recount(reg - _CLOCK_DIVIDERS_CH0)
        if reg == _CONFIG and (v & 0x2000) and not was_asleep:
            for i in range(8):
                regs[i] = 0  # data are not retained in sleep (section 8)
        self._reschedule()

    def _reschedule(self):
        """Recompute the scan sequence and per-channel dwell (section 4.4); config-time only."""
        regs = self._regs
        mux = regs[_MUX_CONFIG]
        if mux & 0x8000:
            rr = (mux >> 13) & 3
            self._seq_len = 3 if rr == 1 else (4 if rr == 2 else 2)
        else:
            self._seq_len = 1
            self._seq[0] = (regs[_CONFIG] >> 14) & 3
        if self._seq_len > 1:
            for i in range(4):
                self._seq[i] = i
        for ch in range(4):
            divider = regs[_CLOCK_DIVIDERS_CH0 + ch] & 0x3FF
            f_ref = self.f_clk_hz / (divider if divider else 1)
            settle = regs[_SETTLECOUNT_CH0 + ch]
            t_s = 32 if settle < 2 else settle * 16
            t_c = regs[_RCOUNT_CH0 + ch] * 16
            dwell_s = (t_s + t_c + 5) / f_ref + 692e-9
            self._dwell_us[ch] = int(dwell_s * 1e6 + 0.5) or 1
        self._seq_pos = 0
        self._acc_us = 0
        self._last_us = self.clock.ticks_us()

    def conversion_period_us(self):
        """Time for one result on every channel of the sequence (what the rate is limited by)."""
        total = 0
        for i in range(self._seq_len):
            total += self._dwell_us[self._seq[i]]
        return total

    def _advance(self):
        """Run the conversions the clock has made due since the last access (integers only)."""
        now = self.clock.ticks_us()
        dt = ticks_diff(now, self._last_us)
        self._last_us = now
        regs = self._regs
        if regs[_CONFIG] & 0x2000 or dt <= 0:
            return
        acc = self._acc_us + dt
        period = self.conversion_period_us()
        if acc > 2 * period:
            acc = period + acc % period  # long idle: only the latest results matter
        while True:
            ch = self._seq[self._seq_pos]
            dwell = self._dwell_us[ch]
            if acc < dwell:
                break
            acc -= dwell
            self._convert(ch)
            self._seq_pos += 1
            if self._seq_pos >= self._seq_len:
                self._seq_pos = 0
                if regs[_ERROR_CONFIG] & 0x0001:
                    regs[_STATUS] |= 0x0040  # DRDY when the sequence completes
        self._acc_us = acc

    def _convert(self, ch):
        regs = self._regs
        self.conversions = (self.conversions + 1) & _TICKS_MASK
        if not self._present(ch):
            return
        count = self._count[ch]
        err_cfg = regs[_ERROR_CONFIG]
        wd = self._wd[ch] or self.force_wd[ch]
        aw = self.force_aw[ch] or (regs[_DRIVE_CURRENT_CH0 + ch] & 0xF800) == 0
        msb = (count >> 16) & 0x0FFF
        if wd and err_cfg & 0x2000:
            msb |= 0x2000
        if aw and err_cfg & 0x1800:
            msb |= 0x1000
        regs[_DATA_CH0 + 2 * ch] = msb
        regs[_DATA_CH0 + 2 * ch + 1] = count & 0xFFFF
        status = regs[_STATUS] | (8 >> ch)
        if wd and err_cfg & 0x0020:
            status = (status & 0x3FFF) | 0x0800 | (ch << 14)
        if aw:
            status = (status & 0x3FFF) | 0x0200 | (ch << 14)
        regs[_STATUS] = status


class SimBoardChips:
    """The simulated chips a (validated) board file describes, with one SimBus per configured bus.

    One 4-channel FDC2214Sim per chip, tuned to its first channel's tank; `set_capacitances(caps)`
    sets every channel from the skin's pF (a channel with another L or C_tank gets the pF that
    gives its own frequency on the chip's tank: L (Ct + C) = L0 (Ct0 + C')), and channels past the
    skin's electrodes have none: no oscillation, the chip's watchdog flag. The virtual board
    (tools/js/vboard_glue.py) and the simulated Linux board both build their chips here.
    """

    def __init__(self, cfg, clock):
        self.chips = []  # per channel: (chip, its channel on that chip)
        self.map = []  # per channel: (scale, offset): pF on its own tank -> pF on the chip's tank
        on_bus = {}
        offset = 0
        for c in cfg["chips"]:
            ch = cfg["channels"][offset]
            chip = FDC2214Sim(
                clock,
                address=c["address"],
                channels=4,
                f_clk_hz=c["f_clk_hz"],
                l_nh=ch["l_nh"],
                c_tank_ff=ch["c_tank_ff"],
            )
            for i in range(c["channels"]):
                self.chips.append((chip, i))
                own = cfg["channels"][offset + i]
                scale = own["l_nh"] / ch["l_nh"]
                self.map.append((scale, (scale * own["c_tank_ff"] - ch["c_tank_ff"]) / 1000.0))
            on_bus.setdefault(c["bus"], []).append(chip)
            offset += c["channels"]
        self.n = len(self.chips)
        self.n_caps = -1
        self.buses = [SimBus(on_bus.get(b, [])) for b in range(len(cfg["buses"]))]

    def set_capacitances(self, caps):
        """Every channel's electrode from `caps` (pF, one per electrode, channel order)."""
        chips, m = self.chips, self.map
        if len(caps) != self.n_caps:
            self.n_caps = len(caps)
            for i in range(self.n):
                chip, ch = chips[i]
                chip.force_wd[ch] = i >= self.n_caps
        for i in range(min(self.n, len(caps))):
            chip, ch = chips[i]
            scale, off = m[i]
            chip.set_capacitance_pf(ch, scale * float(caps[i]) + off)
