"""The board's main loop: read every chip, update the standstill trackers, send a sample frame,
read host commands without blocking. I2C and chip faults become `fault` frames and retries.
Command handling is in commands.py, message bodies (hello, fault, ...) in messages.py.

    app = App(config=None, bus=None, serial=None, clock=None)   # defaults: board file, machine.I2C,
    app.step()          # one non-blocking iteration (the virtual board drives this)
    app.run_forever()   # until a host `stop` command; returns to the REPL

`bus` may be one adapter (used for every chip) or a list indexed by the config's bus number.
"""

import time
from array import array

import board_config
import commands
import keys as K
import messages
import standstill
import wire
from fdc2214 import FDC2214, ChipError

_MASK30 = 0x3FFFFFFF
_HALF30 = 0x20000000
_RETRY_US = 1_000_000  # an offline chip is re-initialised this often
_ERRORS_OFFLINE = 3  # consecutive failed reads before a chip is declared offline
_OVERRUN_FAULT_US = 10_000_000  # at most one overrun fault per this long (it carries the count)


def _diff(a, b):
    return ((a - b + _HALF30) & _MASK30) - _HALF30


class _TimeClock:
    """The board's microsecond clock; CPython on a Linux board has no ticks_us, so monotonic."""

    def __init__(self):
        self._ticks = getattr(time, "ticks_us", None)

    def ticks_us(self):
        if self._ticks is not None:
            return self._ticks() & _MASK30
        return (time.monotonic_ns() // 1000) & _MASK30


class _Chip:
    """One chip's driver with its place in the channel arrays and its fault state."""

    def __init__(self, cfg, bus, offset):
        self.cfg = cfg
        self.bus = bus
        self.offset = offset
        self.channels = cfg["channels"]
        self.drv = None
        self.errors = 0
        self.next_try = 0

    def init(self):
        c = self.cfg
        self.drv = FDC2214(
            self.bus,
            address=c["address"],
            channels=c["channels"],
            rcount=c["rcount"],
            settlecount=c["settlecount"],
            fin_sel=c["fin_sel"],
            fref_divider=c["fref_divider"],
            idrive=c["idrive"],
            deglitch=c["deglitch"],
            external_clock=c["external_clock"],
            f_clk_hz=c["f_clk_hz"],
        )
        self.errors = 0


class App:
    def __init__(self, config=None, bus=None, serial=None, clock=None):
        self.clock = clock if clock is not None else _TimeClock()
        if serial is None:
            import usb_serial

            serial = usb_serial.USBSerial()
        self.serial = serial
        if config is None:
            config, errors = board_config.load()
        else:
            config, errors = board_config.validate(config)
        self.config = config
        self.period_us = config["period_us"]
        self.running = False
        self.seq = 0
        self.motion = K.MOTION_UNKNOWN
        self.faults_sent = 0
        self.i2c_errors = 0
        self.overruns = 0
        self._overruns_told = 0
        self._overrun_next = 0
        self.ref_updates = 0
        self.config_faults = []  # standing: sent again after every hello (a host connecting later sees them)
        self.commands = commands.Commands(self)
        self._deframer = self.commands.deframer  # its bad_crc/bad_cobs counters
        self._bus_list = self._buses(bus)
        self.chips = []
        offset = 0
        for c in config["chips"]:
            self.chips.append(_Chip(c, self._bus_list[c["bus"]], offset))
            offset += c["channels"]
        n = offset
        self.n = n
        self.raw = array("i", [0] * n)
        self.err = array("i", [0] * n)
        self.base = array("i", [0] * n)
        self.prox = array("i", [0] * n)
        self.flags = array("i", [0] * n)
        self._prev = array("i", [0] * n)
        self.packer = wire.SamplePacker(n)
        self.contact_out = self._pin(config["contact_pin"])
        self.wdt = self._watchdog(config["watchdog_ms"])
        self._next_us = self.clock.ticks_us()
        for msg in errors:
            self.config_faults.append(msg)
        for chip in self.chips:
            self._try_init(chip)
        self.trackers = []
        for i, ch in enumerate(config["channels"]):
            chip = self._chip_of(i)
            f_ref = chip.cfg["f_clk_hz"] // chip.cfg["fref_divider"]
            self.trackers.append(
                standstill.Channel(
                    l_nh=ch["l_nh"],
                    c_tank_ff=ch["c_tank_ff"],
                    f_ref_hz=f_ref,
                    fin_sel=chip.cfg["fin_sel"],
                    period_us=self.period_us,
                )
            )
        try:
            self.set_params(config["params"])
        except ValueError as e:
            self.config_faults.append("params: " + str(e))
        self.send_hello()

    # ---- construction helpers ----------------------------------------------------------------
    def _buses(self, bus):
        if bus is not None:
            if isinstance(bus, (list, tuple)):
                return list(bus)
            return [bus] * len(self.config["buses"])
        import i2c_bus

        out = []
        for b in self.config["buses"]:
            if b["kind"] == "smbus2":
                out.append(i2c_bus.SMBus2I2C(b["id"]))
            else:
                bus_id = None if b["kind"] == "soft" else b["id"]
                out.append(i2c_bus.MachineI2C(bus_id, b["scl"], b["sda"], b["freq"]))
        return out

    def _chip_of(self, i):
        for chip in self.chips:
            if chip.offset <= i < chip.offset + chip.channels:
                return chip
        raise IndexError(i)

    def _pin(self, num):
        if num is None:
            return None
        try:
            import machine

            return machine.Pin(num, machine.Pin.OUT, value=0 if self.config["contact_active_high"] else 1)
        except (ImportError, AttributeError, ValueError, OSError) as e:
            self.config_faults.append("contact_pin: %r (%s)" % (num, e))
            return None

    def _watchdog(self, ms):
        if not ms:
            return None
        try:
            import machine

            return machine.WDT(timeout=ms)
        except (ImportError, AttributeError, ValueError, OSError):
            return None  # the board has none

    def _try_init(self, chip):
        try:
            chip.init()
        except ChipError as e:
            chip.drv = None
            self.fault(K.SRC_CHIP, K.FAULT_CHIP_ID, str(e))
        except OSError as e:
            chip.drv = None
            self.fault(K.SRC_CHIP, K.FAULT_I2C, "chip 0x%02x init: OSError %s" % (chip.cfg["address"], e))
        chip.next_try = (self.clock.ticks_us() + _RETRY_US) & _MASK30

    # ---- messages (allocate; not on the sample path): bodies in messages.py, commands.py ---------
    def send(self, msg_type, body):
        self.serial.write(wire.encode_frame(msg_type, body))

    def fault(self, source, code, detail, ch=None):
        self.faults_sent += 1
        self.send(K.MSG_FAULT, messages.fault(source, code, detail, ch))

    def params(self):
        return messages.params(self.trackers, self.period_us)

    def send_hello(self):
        ids = []  # every chip, in config order (0 = not answering)
        for chip in self.chips:
            drv = chip.drv
            ids.append((drv.manufacturer_id, drv.device_id) if drv else (0, 0))
        self.send(K.MSG_HELLO, messages.hello(self.config, self.trackers, ids, self.period_us))
        for msg in self.config_faults:  # the board file's problems: defaults are in use until fixed
            self.fault(K.SRC_CONFIG, K.FAULT_CONFIG, msg)

    def set_params(self, by_name):
        """Apply parameters by name to every tracker (period_us too: it sets their window step k) and
        keep period_us here; ValueError names the bad one, nothing is applied then."""
        p = dict(by_name)
        period = p.get("period_us")
        _, lo, hi = standstill.PERIOD_US
        if period is not None and (not isinstance(period, int) or not lo <= period <= hi):
            raise ValueError("period_us: %r, valid integer %d..%d" % (period, lo, hi))
        if p and self.trackers:
            self.trackers[0].set_params(**p)  # validates all before applying any
            for t in self.trackers[1:]:
                t.set_params(**p)
        if period is not None:
            self.period_us = period

    def poll_commands(self):
        self.commands.poll()

    # ---- the sample path (no allocation in the steady state) ---------------------------------
    def _read_chip(self, chip, now):
        drv = chip.drv
        if drv is None:
            if _diff(now, chip.next_try) >= 0:
                self._try_init(chip)
            return None
        try:
            status = drv.read_all(self.raw, self.err, chip.offset)
        except OSError as e:
            self.i2c_errors += 1
            chip.errors += 1
            if chip.errors == 1 or chip.errors == _ERRORS_OFFLINE:
                self.fault(K.SRC_CHIP, K.FAULT_I2C, "chip 0x%02x read: OSError %s" % (chip.cfg["address"], e))
            if chip.errors >= _ERRORS_OFFLINE:
                chip.drv = None
                chip.next_try = now
            return None
        chip.errors = 0
        return status

    def sample(self, now):
        """Read, update and send one sample of every channel."""
        raw, err, flags = self.raw, self.err, self.flags
        trackers = self.trackers
        contact = False
        for chip in self.chips:
            status = self._read_chip(chip, now)
            off = chip.offset
            for c in range(chip.channels):
                i = off + c
                if status is None:
                    in_flags = K.STALE
                else:
                    in_flags = 0 if status & (8 >> c) else K.STALE
                    e = err[i]
                    if e & 2:
                        in_flags |= K.ERR_WD
                    if e & 1:
                        in_flags |= K.ERR_AW
                t = trackers[i]
                f = t.step(raw[i], in_flags)
                flags[i] = f
                self.base[i] = t.base
                self.prox[i] = t.prox
                if f & K.CONTACT:
                    contact = True
        if self.contact_out is not None:
            self.contact_out.value(1 if contact == self.config["contact_active_high"] else 0)
        self.serial.write(self.packer.pack(self.seq, now, raw, self.base, self.prox, flags))
        self.seq = (self.seq + 1) & 0xFFFF
        for i in range(self.n):
            if trackers[i].event:
                self._reference_update(i, now)
        self._report_changes()

    def _reference_update(self, i, now):
        """A `reference_update` frame for a tracker's pending event (allocates; rare, see DESIGN.md)."""
        t = self.trackers[i]
        body = messages.reference_update(i, t, now)
        t.event = 0
        self.ref_updates += 1
        self.send(K.MSG_REFERENCE_UPDATE, body)

    def _report_changes(self):
        """A fault frame when a channel turns DEGRADED, ERR_WD or ERR_AW (edges only)."""
        flags, prev = self.flags, self._prev
        watch = K.DEGRADED | K.ERR_WD | K.ERR_AW
        for i in range(self.n):
            rising = flags[i] & ~prev[i] & watch
            prev[i] = flags[i]
            if rising:
                if rising & K.DEGRADED:
                    self.fault(K.SRC_CHANNEL, K.FAULT_STUCK, "reference held past stuck_timeout", i)
                if rising & K.ERR_WD:
                    self.fault(K.SRC_CHANNEL, K.FAULT_WATCHDOG, "chip watchdog (ERR_WD)", i)
                if rising & K.ERR_AW:
                    self.fault(K.SRC_CHANNEL, K.FAULT_AMPLITUDE, "amplitude warning (ERR_AW)", i)

    def step(self):
        """One iteration: a sample if one is due, then the host's commands. Never blocks."""
        now = self.clock.ticks_us()
        due = _diff(now, self._next_us) >= 0
        if due:
            late = _diff(now, self._next_us)
            if late >= self.period_us:
                skipped = late // self.period_us  # the periods that got no sample of their own
                self.overruns += skipped
                # stay on the period's grid: the next deadline is the first one after now
                self._next_us = (self._next_us + (skipped + 1) * self.period_us) & _MASK30
                if _diff(now, self._overrun_next) >= 0:
                    self._overrun_fault(now)
            else:
                self._next_us = (self._next_us + self.period_us) & _MASK30
            self.sample(now)
        if self.wdt is not None:
            self.wdt.feed()
        self.poll_commands()
        return due

    def step_or_fault(self):
        """step(), an exception becoming a fault frame: the loop must survive, the host is told."""
        try:
            return self.step()
        except Exception as e:  # noqa: BLE001
            self.fault(K.SRC_FIRMWARE, K.FAULT_EXCEPTION, "%s: %s" % (type(e).__name__, e))
            return False

    def us_until_due(self):
        """Microseconds until the next sample is due (<= 0: due now); what a loop sleeps for."""
        return _diff(self._next_us, self.clock.ticks_us())

    def _overrun_fault(self, now):
        """Rate-limited: one fault per _OVERRUN_FAULT_US with the overruns since the last one."""
        new = self.overruns - self._overruns_told
        self._overruns_told = self.overruns
        self._overrun_next = (now + _OVERRUN_FAULT_US) & _MASK30
        text = "%d sample periods skipped: the loop was late (%d total)" % (new, self.overruns)
        self.fault(K.SRC_FIRMWARE, K.FAULT_OVERRUN, text)

    def run_forever(self):
        """Loop step() at the sample period until a host `stop`; exceptions become faults."""
        self.running = True
        sleep_us = getattr(time, "sleep_us", None)
        if sleep_us is None:  # CPython on a Linux board

            def sleep_us(us):
                time.sleep(us / 1e6)

        try:
            while self.running:
                self.step_or_fault()
                wait = self.us_until_due()
                if sleep_us is not None and wait > 200:
                    sleep_us(min(wait, 1000))
        finally:
            close = getattr(self.serial, "close", None)
            if close is not None:
                close()


if __name__ == "__main__":
    App().run_forever()
