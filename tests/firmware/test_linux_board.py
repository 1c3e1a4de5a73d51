"""The firmware runs unchanged on a Linux board: CPython, smbus2 adapter, stdin/stdout as the link.

The chip behind the SMBus is the simulated FDC2214 (a Linux board has /dev/i2c-N; CI has none);
everything else is the board's own code path: `i2c_bus.SMBus2I2C`, `usb_serial.USBSerial` on the
process's stdin/stdout, the real clock and `App.run_forever()`.
"""

from __future__ import annotations

import os
import selectors
import subprocess
import sys
import textwrap
import time

from capskin.protocol import Ack, Deframer, Hello, Ping, Sample, Stop, decode, encode_frame
from support.micropython import FIRMWARE

BOARD = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {!r})
    import fdc2214_sim, i2c_bus, main, usb_serial
    from capskin.linuxboard.sim_smbus import SimI2CAdapter  # smbus2.SMBus's calls over the simulated chip

    clock = main._TimeClock()
    chip = fdc2214_sim.FDC2214Sim(clock)
    for ch in range(4):
        chip.set_capacitance_pf(ch, 35.0 + ch)
    bus = i2c_bus.SMBus2I2C(smbus=SimI2CAdapter(chip).open())
    app = main.App(bus=bus, serial=usb_serial.USBSerial(), clock=clock)
    app.run_forever()
    """
).format(str(FIRMWARE))


def _read_messages(proc, deframer, until, timeout_s=30.0):
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    seen = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for _ in sel.select(0.2):
            data = os.read(proc.stdout.fileno(), 65536)
            if not data:
                return seen
            for payload in deframer.feed(data):
                msg = decode(payload)
                seen.append(msg)
                if until(msg):
                    return seen
    return seen


def test_app_runs_on_cpython_through_smbus2_and_stdio():
    proc = subprocess.Popen(
        [sys.executable, "-c", BOARD], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        deframer = Deframer()
        first = _read_messages(proc, deframer, lambda m: isinstance(m, Sample) and m.seq >= 20)
        hellos = [m for m in first if isinstance(m, Hello)]
        samples = [m for m in first if isinstance(m, Sample)]
        assert hellos, f"no hello; stderr: {proc.stderr.read1(4000) if proc.poll() is not None else ''}"
        assert len(samples) >= 20
        # the chip's counts came through the smbus2 adapter: capacitance rises channel by channel
        raw = samples[-1].raw
        assert all(r > 0 for r in raw) and list(raw) == sorted(raw, reverse=True)
        assert [s.seq for s in samples] == list(range(samples[0].seq, samples[0].seq + len(samples)))

        proc.stdin.write(encode_frame(Ping(seq=7)))
        proc.stdin.flush()
        acks = _read_messages(proc, deframer, lambda m: isinstance(m, Ack) and m.seq == 7)
        assert any(isinstance(m, Ack) and m.seq == 7 for m in acks)

        proc.stdin.write(encode_frame(Stop(seq=8)))
        proc.stdin.flush()
        _read_messages(proc, deframer, lambda m: isinstance(m, Ack) and m.seq == 8)
        assert proc.wait(timeout=30) == 0, proc.stderr.read().decode(errors="replace")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
