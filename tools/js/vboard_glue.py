# Runs inside MicroPython on the virtual board (loaded by bridge.mjs into __main__ as `_vboard`).
#
# It builds the firmware's App with a serial object wired to the bridge, a simulated clock the
# bridge advances, and simulated FDC2214 chips whose capacitances the bridge sets every tick.
# Not part of the firmware: a real board runs main.py's own `App().run_forever()` instead.
import sys


def _sized_ilistdir():
    """os.ilistdir with each file's size, as a board's FAT/littlefs VFS gives it (name, type, inode,
    size): the wasm port's POSIX VFS gives 3-tuples, so `mpremote fs ls` showed every size as 0."""
    import os

    plain = os.ilistdir  # after a soft reset this may be the wrapper itself: harmless, sizes are kept

    def ilistdir(path="."):
        prefix = "" if path in ("", ".") else path.rstrip("/") + "/"
        for entry in plain(path):
            if len(entry) >= 4 or entry[1] & 0x4000:
                yield entry if len(entry) >= 4 else (entry[0], entry[1], entry[2], 0)
                continue
            try:
                size = os.stat(prefix + entry[0])[6]
            except OSError:
                size = 0
            yield (entry[0], entry[1], entry[2], size)

    os.ilistdir = ilistdir


_sized_ilistdir()


class _VSerial:
    """The board's USB serial: writes go to stdout (the pty), reads come from the bridge's queue."""

    def __init__(self, host):
        # Bound once: every `host.x` lookup makes a new JS proxy (a table entry on the JS side).
        self._avail = host.rx_avail
        self._take = host.rx_take
        self._out = sys.stdout.buffer

    def write(self, buf):
        self._out.write(buf)
        return len(buf)

    def readinto(self, buf):
        if not self._avail():
            return None
        data = bytes(self._take(len(buf)))
        n = len(data)
        buf[:n] = data
        return n

    def any(self):
        return self._avail()


class _VBoard:
    def __init__(self, host):
        self.host = host
        self.app = None
        self.clock = None
        self.sim = None  # fdc2214_sim.SimBoardChips: the chips the board file describes
        self.n = 0

    def boot(self, t_us):
        """Import main.py as a module; if it defines App, build it stepwise. Returns 1 if an app runs."""
        import main

        if not hasattr(main, "App"):
            return 0  # a plain script: it ran at import, like main.py on a board
        import board_config
        import fdc2214_sim

        self.clock = fdc2214_sim.SimClock(int(t_us))
        cfg, _errors = board_config.load()  # the App reports the errors itself as faults
        self.sim = fdc2214_sim.SimBoardChips(cfg, self.clock)
        self.n = self.sim.n
        bus_list = self.sim.buses
        self.app = main.App(bus=bus_list, serial=_VSerial(self.host), clock=self.clock)
        self.app.running = True  # as run_forever() does; a host `stop` clears it
        return 1

    def tick(self, t_us, *caps):
        """Advance simulated time to t_us, set capacitances, one App.step() (as run_forever's body).

        Returns the channel count while the App runs, 0 once a host `stop` ended it."""
        clock = self.clock
        clock.advance_us((int(t_us) - clock.t_us) & 0x3FFFFFFF)
        self.sim.set_capacitances(caps)
        app = self.app
        app.step_or_fault()  # as run_forever: an exception becomes a fault, the board carries on
        if not app.running:
            close = getattr(app.serial, "close", None)
            if close is not None:
                close()
            self.app = None
            return 0
        return self.n
