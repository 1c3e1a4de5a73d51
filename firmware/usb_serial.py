"""USB CDC serial for the main loop: write(buf), non-blocking readinto(buf) -> int | None.

On a board the REPL's stdin/stdout is the USB CDC port; on a Linux board (CPython) it is the
process's stdin/stdout (e.g. a pipe or socket to the host daemon). While the loop runs, Ctrl-C
(0x03) is turned off because command frames may contain that byte; `close()` turns it back on, so after a
host `stop` the REPL (and mpremote) work again.
"""

import sys


class USBSerial:
    def __init__(self, stream_in=None, stream_out=None):
        self._in = stream_in if stream_in is not None else getattr(sys.stdin, "buffer", sys.stdin)
        self._out = stream_out if stream_out is not None else getattr(sys.stdout, "buffer", sys.stdout)
        self._one = bytearray(1)
        # CPython buffers stdout; a frame must leave now. MicroPython's CDC stream has no flush.
        self._flush = getattr(self._out, "flush", None)
        self._poll = None
        try:
            import select

            self._poll = select.poll()
            self._poll.register(sys.stdin, select.POLLIN)
        except (ImportError, AttributeError, OSError):
            self._poll = None
        # looked up once: getattr/hasattr on the sample path would allocate a bound method each time
        self._ipoll = getattr(self._poll, "ipoll", None)
        self._fd = self._poll is not None and self._ipoll is None  # CPython: poll() and os.read
        self._kbd = None
        try:
            import micropython

            micropython.kbd_intr(-1)
            self._kbd = micropython
        except (ImportError, AttributeError):
            pass

    def write(self, buf):
        self._out.write(buf)
        if self._flush is not None:
            self._flush()

    def _ready(self):
        ipoll = self._ipoll
        if ipoll is None:  # no poll, or CPython on a Linux board: select.poll has poll() only
            return self._poll is not None and bool(self._poll.poll(0))
        for _ in ipoll(0):  # MicroPython's ipoll reuses its result tuple: no allocation
            return True
        return False

    def readinto(self, buf):
        """Bytes available now, up to len(buf); None if there were none. Never blocks."""
        if self._fd:
            return self._readinto_fd(buf)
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

    def _readinto_fd(self, buf):
        # CPython: read the file descriptor itself; a buffered reader would hide bytes from poll().
        import os

        if not self._ready():
            return None
        data = os.read(self._in.fileno(), len(buf))
        buf[: len(data)] = data
        return len(data) or None
