# Runs inside MicroPython on the virtual board (loaded by bridge.mjs into __main__ as `_vboard`).
#
# It builds the firmware's App with a serial object wired to the bridge, a simulated clock the
# bridge advances, and simulated FDC2214 chips whose capacitances the bridge sets every tick.
# Not part of the firmware: a real board runs main.py's own `App().run_forever()` instead.
import sys


class _VSerial:
    """The board's USB serial: writes go to stdout (the pty), reads come from the bridge's queue."""

    def __init__(self, host):
        self._host = host
        self._out = sys.stdout.buffer

    def write(self, buf):
        self._out.write(buf)
        return len(buf)

    def readinto(self, buf):
        if not self._host.rx_avail():
            return None
        data = bytes(self._host.rx_take(len(buf)))
        n = len(data)
        buf[:n] = data
        return n

    def any(self):
        return self._host.rx_avail()


class _VBoard:
    def __init__(self, host):
        self.host = host
        self.app = None
        self.clock = None
        self.chips = []
        self.n = 0

    def boot(self, t_us):
        """Import main.py as a module; if it defines App, build it stepwise. Returns 1 if an app runs."""
        import main

        if not hasattr(main, "App"):
            return 0  # a plain script: it ran at import, like main.py on a board
        import fdc2214_sim

        self.clock = fdc2214_sim.SimClock(int(t_us))
        consts = self._channel_consts()
        n_chips = (len(consts) + 3) // 4
        for i in range(n_chips):
            l_nh, c_tank_ff = consts[i * 4]
            chip = fdc2214_sim.FDC2214Sim(
                self.clock, address=0x2A + i, channels=4, l_nh=l_nh, c_tank_ff=c_tank_ff
            )
            self.chips.append(chip)
        self.n = len(consts)
        bus = self.chips[0] if n_chips == 1 else fdc2214_sim.SimBus(self.chips)
        self.app = main.App(bus=bus, serial=_VSerial(self.host), clock=self.clock)
        return 1

    def _channel_consts(self):
        """(l_nh, c_tank_ff) per channel, from the board configuration if the firmware has one."""
        try:
            import board_config

            cfg = board_config.load()
            out = []
            for ch in cfg["channels"]:
                out.append((int(ch["l_nh"]), int(ch["c_tank_ff"])))
            if out:
                return out
        except Exception:  # no/old board_config: the simulated chip's defaults
            pass
        return [(18000, 33000)] * 4

    def tick(self, t_us, caps):
        """Advance simulated time to t_us, set capacitances, run one App.step(). 1 = still running."""
        clock = self.clock
        clock.advance_us((int(t_us) - clock.t_us) & 0x3FFFFFFF)
        chips = self.chips
        n = min(self.n, len(caps))
        for ch in range(n):
            chips[ch >> 2].set_capacitance_pf(ch & 3, float(caps[ch]))
        app = self.app
        result = app.step()
        if result is False or getattr(app, "stopped", False) or getattr(app, "running", True) is False:
            self.app = None
            return 0
        return 1
