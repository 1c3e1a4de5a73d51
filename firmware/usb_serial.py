"""USB CDC serial for the main loop: write(buf), non-blocking readinto(buf) -> int | None.

On a board the REPL's stdin/stdout is the USB CDC port. While the loop runs, Ctrl-C (0x03) is
turned off because command frames may contain that byte; `close()` turns it back on, so after a
host `stop` the REPL (and mpremote) work again.
"""

import sys


class USBSerial:
    def __init__(self, stream_in=None, stream_out=None):
        self._in = stream_in if stream_in is not None else getattr(sys.stdin, "buffer", sys.stdin)
        self._out = stream_out if stream_out is not None else getattr(sys.stdout, "buffer", sys.stdout)
        self._one = bytearray(1)
        self._poll = None
        try:
            import select

            self._poll = select.poll()
            self._poll.register(sys.stdin, select.POLLIN)
        except (ImportError, AttributeError, OSError):
            self._poll = None
        self._kbd = None
        try:
            import micropython

            micropython.kbd_intr(-1)
            self._kbd = micropython
        except (ImportError, AttributeError):
            pass

    def write(self, buf):
        self._out.write(buf)

    def _ready(self):
        if self._poll is None:
            return False
        for _ in self._poll.ipoll(0):
            return True
        return False

    def readinto(self, buf):
        """Bytes available now, up to len(buf); None if there were none. Never blocks."""
        n = 0
        one = self._one
        while n < len(buf) and self._ready():
            if not self._in.readinto(one):
                break
            buf[n] = one[0]
            n += 1
        return n or None

    def close(self):
        if self._kbd is not None:
            self._kbd.kbd_intr(3)
            self._kbd = None
