"""TI FDC2212/FDC2214 driver: registers, configuration, allocation-free reads. Knows no thresholds.

    chip = FDC2214(bus, address=0x2A, channels=4, rcount=0x1700, settlecount=10, fin_sel=2,
                   fref_divider=1, idrive=15, deglitch=5, external_clock=True, f_clk_hz=40_000_000)
    status = chip.read_all(raw, err)   # raw/err: array('i') per channel; returns STATUS

Facts and section numbers from ../shared/reference/fdc2214.md. Per-channel settings take an int
(all channels) or a sequence. The FDC211x (12-bit) is rejected with `UnsupportedChip`.
The simulated chip (fdc2214_sim.py) keeps its own register table on purpose (see its docstring).
"""

import math

from keys import FIN_SEL_DEFAULT  # the tank table's (protocol/keys.toml [tank])

try:
    from micropython import const
except ImportError:  # CPython

    def const(x):
        return x


_DATA_CH0 = const(0x00)
_RCOUNT_CH0 = const(0x08)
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

MANUFACTURER_TI = const(0x5449)
DEVICE_ID_FDC221X = const(0x3055)
DEVICE_ID_FDC211X = const(0x3054)
ERR_WD = const(2)  # bits of err[ch]: DATA_CHx bit 13 >> 12
ERR_AW = const(1)  # DATA_CHx bit 12 >> 12
FULL_SCALE = const(0x0FFFFFFF)
STATUS_DRDY = const(0x0040)
_ERROR_CONFIG_ALL = const(0x3821)  # WD/AH/AL to DATA, WD to INT, DRDY to INT (section 2.2)
_DEGLITCH_CODES = (1, 4, 5, 7)  # 1, 3.3, 10, 33 MHz; 6 is reserved (pitfall 8)


class ChipError(Exception):
    """The chip at an address is not a supported FDC221x; the message says what was read."""


class UnsupportedChip(ChipError):
    """An FDC2112/FDC2114 (12-bit): not supported by this driver."""


def _per_channel(value, channels, name):
    if isinstance(value, int):
        return [value] * channels
    values = list(value)
    if len(values) != channels:
        raise ValueError("%s: %d values for %d channels" % (name, len(values), channels))
    return values


def count_to_f_hz(raw, fin_sel, f_ref_hz):
    """Sensor frequency from a 28-bit count (section 4.2): f = FIN_SEL * fREF * DATA / 2**28."""
    return fin_sel * f_ref_hz * raw / 268435456.0


def count_to_c_pf(raw, fin_sel, f_ref_hz, l_nh, c_tank_ff):
    """Electrode capacitance in pF (section 4.3): 1/(L (2 pi f)^2) - C_tank. Floats: not per sample."""
    f = count_to_f_hz(raw, fin_sel, f_ref_hz)
    if f <= 0:
        return float("inf")
    w = 2.0 * math.pi * f
    return 1e12 / (l_nh * 1e-9 * w * w) - c_tank_ff / 1000.0


def c_pf_to_count(c_pf, fin_sel, f_ref_hz, l_nh, c_tank_ff):
    """The count an electrode capacitance converts to (inverse of count_to_c_pf), as a float."""
    c_f = (c_pf + c_tank_ff / 1000.0) * 1e-12
    f = 1.0 / (2.0 * math.pi * math.sqrt(l_nh * 1e-9 * c_f))
    return f / (fin_sel * f_ref_hz) * 268435456.0


class FDC2214:
    """One chip on one bus. `configure()` runs the section 5.1 init sequence (called by __init__)."""

    def __init__(
        self,
        bus,
        address=0x2A,
        channels=4,
        rcount=0x1700,
        settlecount=10,
        fin_sel=FIN_SEL_DEFAULT,
        fref_divider=1,
        idrive=15,
        deglitch=5,
        external_clock=True,
        f_clk_hz=40_000_000,
        autoscan=True,
        low_power_activation=False,
        reset=True,
        configure=True,
    ):
        if channels not in (1, 2, 3, 4):
            raise ValueError("channels: %r, expected 1..4" % (channels,))
        self.bus = bus
        self.address = address
        self.channels = channels
        self.rcount = _per_channel(rcount, channels, "rcount")
        self.settlecount = _per_channel(settlecount, channels, "settlecount")
        self.fin_sel = _per_channel(fin_sel, channels, "fin_sel")
        self.fref_divider = _per_channel(fref_divider, channels, "fref_divider")
        self.idrive = _per_channel(idrive, channels, "idrive")
        for ch in range(channels):
            if not 0x100 <= self.rcount[ch] <= 0xFFFF:
                raise ValueError("rcount[%d]: 0x%x, valid 0x0100..0xFFFF" % (ch, self.rcount[ch]))
            if not 0 <= self.settlecount[ch] <= 0xFFFF:
                raise ValueError("settlecount[%d]: %r, valid 0..65535" % (ch, self.settlecount[ch]))
            if self.fin_sel[ch] not in (1, 2):
                raise ValueError("fin_sel[%d]: %r, valid 1 or 2" % (ch, self.fin_sel[ch]))
            if not 1 <= self.fref_divider[ch] <= 0x3FF:
                raise ValueError("fref_divider[%d]: %r, valid 1..1023" % (ch, self.fref_divider[ch]))
            if not 0 <= self.idrive[ch] <= 31:
                raise ValueError("idrive[%d]: %r, valid 0..31" % (ch, self.idrive[ch]))
        if deglitch not in _DEGLITCH_CODES:
            raise ValueError("deglitch: %r, valid 1, 4, 5, 7" % (deglitch,))
        self.deglitch = deglitch
        self.external_clock = external_clock
        self.low_power_activation = low_power_activation
        self.f_clk_hz = f_clk_hz
        self.autoscan = autoscan and channels > 1
        self.f_ref_hz = [f_clk_hz // d for d in self.fref_divider]
        self.manufacturer_id = 0
        self.device_id = 0
        self._buf = bytearray(2)
        self._mv = memoryview(self._buf)
        self.status = 0
        if configure:
            self.configure(reset)

    # ---- register access ---------------------------------------------------------------------
    def read_reg(self, reg):
        """One 2-byte register read (no bursts, section 3), big-endian; allocates nothing."""
        self.bus.readfrom_mem_into(self.address, reg, self._mv)
        b = self._buf
        return (b[0] << 8) | b[1]

    def write_reg(self, reg, value):
        b = self._buf
        b[0] = (value >> 8) & 0xFF
        b[1] = value & 0xFF
        self.bus.writeto_mem(self.address, reg, self._mv)

    # ---- configuration (floats and allocation allowed) ---------------------------------------
    def check_id(self):
        """Read MANUFACTURER_ID and DEVICE_ID; raise naming what was read if not an FDC221x."""
        self.manufacturer_id = self.read_reg(_MANUFACTURER_ID)
        self.device_id = self.read_reg(_DEVICE_ID)
        where = "chip at 0x%02x" % self.address
        if self.manufacturer_id != MANUFACTURER_TI:
            raise ChipError(
                "%s: MANUFACTURER_ID 0x%04x, expected 0x5449 (TI)" % (where, self.manufacturer_id)
            )
        if self.device_id == DEVICE_ID_FDC211X:
            raise UnsupportedChip(
                "%s: DEVICE_ID 0x3054 is an FDC2112/FDC2114 (12-bit), only FDC2212/FDC2214 supported" % where
            )
        if self.device_id != DEVICE_ID_FDC221X:
            msg = "%s: DEVICE_ID 0x%04x, expected 0x3055 (FDC2212/FDC2214)"
            raise ChipError(msg % (where, self.device_id))

    def config_value(self, active):
        """CONFIG (0x1A): reserved bits 12, 10 = 1 and bit 0 = 1; written last (section 5.1)."""
        v = 0x1401
        if not active:
            v |= 0x2000
        if self.external_clock:
            v |= 0x0200
        if self.low_power_activation:
            v |= 0x0800  # SENSOR_ACTIVATE_SEL = 1: may not start with a low IDRIVE (pitfall 1)
        return v

    def mux_value(self):
        """MUX_CONFIG (0x1B): autoscan over channels 0..n-1, reserved 0x0208, deglitch."""
        v = 0x0208 | self.deglitch
        if self.autoscan:
            rr = {2: 0, 3: 1, 4: 2}[self.channels]
            v |= 0x8000 | (rr << 13)
        return v

    def configure(self, reset=True):
        """Section 5.1: check ids, reset, stay asleep, per-channel registers, CONFIG last."""
        self.check_id()
        if reset:
            self.write_reg(_RESET_DEV, 0x8000)
        self.write_reg(_CONFIG, self.config_value(active=False))
        for ch in range(self.channels):
            self.write_reg(_RCOUNT_CH0 + ch, self.rcount[ch])
            self.write_reg(_SETTLECOUNT_CH0 + ch, self.settlecount[ch])
            self.write_reg(_CLOCK_DIVIDERS_CH0 + ch, (self.fin_sel[ch] << 12) | self.fref_divider[ch])
            self.write_reg(_DRIVE_CURRENT_CH0 + ch, self.idrive[ch] << 11)
        self.write_reg(_ERROR_CONFIG, _ERROR_CONFIG_ALL)
        self.write_reg(_MUX_CONFIG, self.mux_value())
        self.write_reg(_CONFIG, self.config_value(active=True))

    def sleep(self):
        self.write_reg(_CONFIG, self.config_value(active=False))

    def channel_period_us(self, ch):
        """tS + tC + tSD for one channel in us (section 4.4), for the sample-rate budget."""
        f_ref = self.f_ref_hz[ch]
        settle = self.settlecount[ch]
        t_s = 32 if settle < 2 else settle * 16
        return ((t_s + self.rcount[ch] * 16 + 5) / f_ref + 692e-9) * 1e6

    def scan_period_us(self):
        """One result on every channel: the fastest sample period the chip allows."""
        return sum(self.channel_period_us(ch) for ch in range(self.channels))

    def c_pf(self, ch, raw, l_nh, c_tank_ff):
        return count_to_c_pf(raw, self.fin_sel[ch], self.f_ref_hz[ch], l_nh, c_tank_ff)

    # ---- per-sample reads (no allocation) ----------------------------------------------------
    def read_status(self):
        self.status = self.read_reg(_STATUS)
        return self.status

    def read_channel(self, ch, err, i):
        """Read DATA_CHx then DATA_LSB_CHx (MSB latches LSB); err[i] = flag bits; return the count."""
        msb = self.read_reg(_DATA_CH0 + 2 * ch)
        lsb = self.read_reg(_DATA_CH0 + 2 * ch + 1)
        err[i] = (msb >> 12) & 3
        return ((msb & 0x0FFF) << 16) | lsb

    def read_all(self, raw, err, offset=0):
        """STATUS, then every channel into raw[offset+ch]/err[offset+ch]; returns STATUS."""
        status = self.read_status()
        for ch in range(self.channels):
            raw[offset + ch] = self.read_channel(ch, err, offset + ch)
        return status

    @staticmethod
    def unread(status, ch):
        """True if STATUS says channel `ch` has a conversion not yet read (CHx_UNREADCONV)."""
        return bool(status & (8 >> ch))
