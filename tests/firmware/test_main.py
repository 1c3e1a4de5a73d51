"""main.App on real MicroPython: allocation-free sample path, same output as CPython, faults not crashes."""

from __future__ import annotations

import json

import cbor2
import pytest
from capskin.paths import import_firmware_module

wire = import_firmware_module("wire")
keys = import_firmware_module("keys")

SETUP = """
import fdc2214_sim, main, wire, keys
try:
    import micropython
except ImportError:
    micropython = None

class Ser:
    def __init__(self):
        self.frames = 0
        self.bytes = 0
        self.inbox = bytearray()
        self.out = []
        self.keep = True
    def write(self, b):
        self.frames += 1
        self.bytes += len(b)
        if self.keep:
            self.out.append(bytes(b))
    def readinto(self, b):
        if not self.inbox:
            return None
        n = min(len(b), len(self.inbox))
        b[:n] = self.inbox[:n]
        self.inbox = self.inbox[n:]
        return n

clk = fdc2214_sim.SimClock()
chip = fdc2214_sim.FDC2214Sim(clk)
ser = Ser()

def drive(k, seed=1234):
    x = seed
    for i in range(k):
        x = (x * 1103 + 12345) & 0x3FFFF  # small-int LCG: no allocation
        hand = 80000 if 300 < i < 420 else 0  # on channel 1: capacitance up, count down
        for c in range(4):
            chip.set_count(c, 12500000 + c * 50000 + ((x >> c) & 0x3FF) - (hand if c == 1 else 0))
        clk.advance_us(10000)
        app.step()

def decoded():
    d = wire.Deframer(4096)
    out = []
    for f in ser.out:
        for p in d.feed(f, len(f)):
            out.append(wire.decode_message(bytes(p)))
    ser.out = []
    return out
"""


@pytest.mark.parametrize("window_step_us", [150000, 10000])  # decimated (k = 15, default) and k = 1
def test_sample_path_runs_1000_samples_under_heap_lock(micropython, window_step_us):
    warm = 1600 if window_step_us > 10000 else 200  # the window (n * k samples) fills before the lock
    move = wire.encode_frame(keys.MSG_SET_MOTION_MODE, {keys.K_SEQ: 1, keys.K_MODE: keys.MOTION_MOVING})
    still = wire.encode_frame(keys.MSG_SET_MOTION_MODE, {keys.K_SEQ: 2, keys.K_MODE: keys.MOTION_STILL})
    code = (
        SETUP
        + f"MOVE = {move!r}\nSTILL = {still!r}\nWSTEP = {window_step_us}\nWARM = {warm}\n"
        + """
for c in range(4):
    chip.set_count(c, 12500000)
app = main.App(bus=chip, serial=ser, clock=clk)
app.set_params({"window_step_us": WSTEP})
assert app.trackers[0].wstep == WSTEP // 10000
drive(WARM)
ser.inbox = bytearray(MOVE)  # moving then still: the window restarts (allocation allowed here)
drive(20)
ser.inbox = bytearray(STILL)
drive(WARM)  # refilled from still samples; its reference_update is sent before the lock
drive(WARM, seed=99)  # the locked pass's hand once unlocked: the rare reference report it causes
assert not app.trackers[0].moving and app.ref_updates >= 4
ser.keep = False
def locked():
    micropython.heap_lock()
    try:
        drive(1000, seed=99)
    finally:
        micropython.heap_unlock()
before = ser.frames
locked()
print(ser.frames - before, [t.base for t in app.trackers], [t.updates for t in app.trackers])
"""
    )
    out = micropython.run(code, timeout=300).text.split(None, 1)
    assert out[0] == "1000"
    assert "[0, 0, 0, 0]" not in out[1]  # references were established and updated while locked


def test_same_outputs_on_micropython_and_cpython(micropython):
    from support.micropython import CPython

    code = (
        SETUP
        + """
app = main.App(bus=chip, serial=ser, clock=clk)
app.set_params({"window_step_us": 10000})
drive(300)
app.set_params({"window_step_us": 50000})  # k = 5: the window decimated, detection every sample
drive(600)
import binascii
msgs = decoded()
print(len(msgs))
for m in msgs:
    t, body = m
    if t == keys.MSG_SAMPLE:
        print(body[keys.K_SEQ], body[keys.K_RAW], body[keys.K_BASE], body[keys.K_PROX], body[keys.K_FLAGS])
    else:
        print(t, sorted(body.keys()))
"""
    )
    mp = micropython.run(code, timeout=120).text
    cp = CPython().run(code).text
    assert mp == cp
    lines = mp.splitlines()
    assert int(lines[0]) >= 600
    assert any("[" in ln and " 2, " not in ln for ln in lines[1:])


def test_injected_i2c_faults_become_fault_frames(micropython):
    code = (
        SETUP
        + """
for c in range(4):
    chip.set_capacitance_pf(c, 60.0 + c)
app = main.App(bus=chip, serial=ser, clock=clk)
drive0 = decoded()
def run(k):
    for i in range(k):
        clk.advance_us(10000)
        app.step()
run(50)
chip.nack = 2
run(5)
chip.timeout = 5
run(5)
run(300)                     # offline chips are re-initialised every second
chip.flip_mask = 0x0FFF      # corrupt data reads: garbage counts, no crash
chip.flip_count = 7
run(50)
chip.device_id = 0x1234      # a wrong id, seen when the chip is re-initialised after NACKs
chip.nack = 3
run(300)
chip.device_id = 0x3055
clk.advance_us(2000000)
run(50)
res = []
for t, body in decoded():
    if t == keys.MSG_FAULT:
        res.append((body[keys.K_CODE], body.get(keys.K_DETAIL, "")))
    elif t == keys.MSG_SAMPLE:
        res.append(("S", body[keys.K_FLAGS][0]))
import json
print(json.dumps(res))
"""
    )
    res = json.loads(micropython.run(code, timeout=120).text)
    codes = [r[0] for r in res if r[0] != "S"]
    assert keys.FAULT_I2C in codes and keys.FAULT_CHIP_ID in codes
    ids = [d for c, d in res if c == keys.FAULT_CHIP_ID]
    assert any("DEVICE_ID 0x1234" in d for d in ids)
    samples = [f for c, f in res if c == "S"]
    assert len(samples) >= 300
    assert any(f & keys.STALE for f in samples)  # failed reads repeat the value, marked STALE
    assert not samples[-1] & keys.STALE  # recovered after the chip answered again


def test_commands_params_hello_stop_and_bad_frames(micropython):
    sp = wire.encode_frame(keys.MSG_SET_PARAMS, {keys.K_SEQ: 7, keys.K_PARAMS: {keys.P_ALPHA_FF: 300}})
    bad = wire.encode_frame(keys.MSG_SET_PARAMS, {keys.K_SEQ: 8, keys.K_PARAMS: {keys.P_N: 1}})
    hello = wire.encode_frame(keys.MSG_REQUEST_HELLO, {keys.K_SEQ: 9})
    stop = wire.encode_frame(keys.MSG_STOP, {keys.K_SEQ: 10})
    inbox = sp + b"\x01\x02\x00" + bad + hello + stop
    code = (
        SETUP
        + f"""
app = main.App(bus=chip, serial=ser, clock=clk)
ser.inbox = bytearray({inbox!r})
app.running = True
for i in range(10):
    clk.advance_us(10000)
    app.step()
res = []
for t, body in decoded():
    if t in (keys.MSG_ACK, keys.MSG_NACK):
        res.append((t, body[keys.K_SEQ], body.get(keys.K_CODE, 0), body.get(keys.K_DETAIL, "")))
    elif t == keys.MSG_HELLO:
        res.append((t, body[keys.K_PARAMS][keys.P_ALPHA_FF], len(body[keys.K_CHANNELS])))
import json
print(json.dumps(res), app.running, app.trackers[2].alpha_ff, app._deframer.bad_crc + app._deframer.bad_cobs)
"""
    )
    text = micropython.run(code, timeout=60).text
    res_text, running, alpha, bad_frames = text.strip().rsplit(" ", 3)
    res = [tuple(r) for r in json.loads(res_text)]
    assert (keys.MSG_ACK, 7, 0, "") in res
    nack = [r for r in res if r[0] == keys.MSG_NACK]
    assert nack and nack[0][1] == 8 and nack[0][2] == keys.E_OUT_OF_RANGE and "n:" in nack[0][3]
    hellos = [r for r in res if r[0] == keys.MSG_HELLO]
    assert hellos[-1] == (keys.MSG_HELLO, 300, 4)
    assert running == "False" and alpha == "300" and int(bad_frames) == 1


@pytest.mark.parametrize(
    "board, field",
    [
        ({"chips": [{"address": 7}]}, "chips[0].address"),
        ({"params": {"alpha_ff": -1}}, "params.alpha_ff"),
        ({"period_us": "fast"}, "period_us"),
        ({"channels": [{"name": "a"}]}, "channels"),
    ],
)
def test_bad_board_file_gives_a_fault_naming_the_field(micropython, board, field):
    """The fault follows the hello, and every later hello (request_hello: a host that connects
    after the boot) is followed by it again: the problem stands until the board file is fixed."""
    ask = wire.encode_frame(keys.MSG_REQUEST_HELLO, {keys.K_SEQ: 5})
    code = (
        SETUP
        + f"ASK = {ask!r}\n"
        + """
app = main.App(bus=chip, serial=ser, clock=clk)
def show():
    for t, body in decoded():
        if t == keys.MSG_FAULT:
            print("fault", body[keys.K_CODE], body[keys.K_DETAIL])
        elif t == keys.MSG_HELLO:
            print("hello")
    ser.out = []
show()
ser.inbox = bytearray(ASK)
app.poll_commands()
show()
print("period", app.period_us, "channels", app.n, "alpha", app.trackers[0].alpha_ff)
"""
    )
    out = micropython.run(code, files={"/capskin_board.json": json.dumps(board).encode()}).text.splitlines()
    faults = [i for i, line in enumerate(out) if line.startswith(f"fault {keys.FAULT_CONFIG} ")]
    hellos = [i for i, line in enumerate(out) if line == "hello"]
    assert len(hellos) == 2 and len(faults) == 2, out
    assert hellos[0] < faults[0] < hellos[1] < faults[1] and all(field in out[i] for i in faults)
    assert out[-1] == "period 10000 channels 4 alpha 500"


def test_hello_decodes_on_the_host():
    """The hello the firmware writes (CPython run) is valid CBOR with the channel constants."""
    main = import_firmware_module("main")
    sim = import_firmware_module("fdc2214_sim")

    class Ser:
        def __init__(self):
            self.out = bytearray()

        def write(self, b):
            self.out += bytes(b)

        def readinto(self, b):
            return None

    clk = sim.SimClock()
    ser = Ser()
    app = main.App(config={"board": "bench"}, bus=sim.FDC2214Sim(clk), serial=ser, clock=clk)
    d = wire.Deframer(4096)
    msgs = [wire.decode_message(bytes(p)) for p in d.feed(ser.out, len(ser.out))]
    t, body = msgs[0]
    assert t == keys.MSG_HELLO and body[keys.K_BOARD] == "bench"
    ch0 = body[keys.K_CHANNELS][0]
    assert ch0[keys.K_F_REF_HZ] == 40_000_000 and ch0[keys.K_FIN_SEL] == 2 and ch0[keys.K_L_NH] == 18000
    assert cbor2.loads(bytes(wire.encode_message(t, body)))[keys.K_TYPE] == keys.MSG_HELLO
    assert app.params()[keys.P_N] == 100


def _frame(msg_type: int, body: dict) -> bytes:
    return wire.encode_frame(msg_type, body)


def test_reference_updates_motion_mode_hello_ids_and_overrun_fault(micropython):
    """First reference, recalibrate and a held block absorbed send reference_update; moving holds the
    window and flags MOVING; back at still the first reference comes from still samples only."""
    moving = _frame(keys.MSG_SET_MOTION_MODE, {keys.K_SEQ: 1, keys.K_MODE: keys.MOTION_MOVING})
    still = _frame(keys.MSG_SET_MOTION_MODE, {keys.K_SEQ: 2, keys.K_MODE: keys.MOTION_STILL})
    recal = _frame(keys.MSG_RECALIBRATE, {keys.K_SEQ: 3, keys.K_CH: 0})
    code = (
        SETUP
        + f"""
def run(k, count0):
    for i in range(k):
        chip.set_count(0, count0 + (i * 7919) % 300)
        for c in range(1, 4):
            chip.set_count(c, 12500000 + c * 50000)
        clk.advance_us(10000)
        app.step()
app = main.App(bus=chip, serial=ser, clock=clk)
app.set_params({{"window_step_us": 10000}})  # k = 1: every sample enters the window (as before it)
out = []
def log(tag):
    for t, body in decoded():
        if t == keys.MSG_REFERENCE_UPDATE:
            r = [body[k] for k in (keys.K_CH, keys.K_OLD, keys.K_NEW, keys.K_WINDOW, keys.K_REASON)]
            out.append([tag, "R"] + r)
        elif t == keys.MSG_SAMPLE:
            out.append([tag, "S", body[keys.K_FLAGS][0], body[keys.K_BASE][0]])
        elif t == keys.MSG_FAULT:
            out.append([tag, "F", body[keys.K_CODE]])
        elif t == keys.MSG_HELLO:
            ids = [body[keys.K_CHIP_MFRS], body[keys.K_CHIP_DEVS]]
            out.append([tag, "H"] + ids + [body[keys.K_PARAMS][keys.P_FREEZE_FF]])
log("boot")
run(150, 12500000)
log("first")
ser.inbox = bytearray({moving!r})
run(50, 12550000)
log("moving")
ser.inbox = bytearray({still!r})
run(150, 12550000)
log("still")
run(600, 12500000)  # +~0.8 pF held still and stiller than a hand: DEGRADED, then absorbed
log("block")
ser.inbox = bytearray({recal!r})
run(5, 12500000)
log("recal")
for k in range(3):  # three overruns within 10 s: one fault (rate-limited), carrying the count
    clk.advance_us(50000)
    app.step()
log("late")
clk.advance_us(11000000)
app.step()
log("later")
import json
print(json.dumps(out))
"""
    )
    out = json.loads(micropython.run(code, timeout=120).text)
    by = lambda tag, kind: [r for r in out if r[0] == tag and r[1] == kind]  # noqa: E731
    hello = by("boot", "H")[0]
    assert hello[2] == [0x5449] and hello[3] == [0x3055] and hello[4] == 100
    first = by("first", "R")
    assert [(r[2], r[3], r[5], r[6]) for r in first] == [(c, 0, 100, keys.REASON_FIRST) for c in range(4)]
    assert all(s[2] & keys.MOVING for s in by("moving", "S")[1:])
    still = by("still", "S")
    assert not still[-1][2] & keys.MOVING
    # the window restarted: no reference update until it refilled with still data, then the new level
    ups = by("still", "R")
    assert len(ups) == 1 and ups[0][2] == 0 and abs(ups[0][4] - 12550150) < 200
    assert ups[0][6] == keys.REASON_MOVED
    block = by("block", "S")
    first_deg = next(i for i, s in enumerate(block) if s[2] & keys.DEGRADED)
    absorbed = by("block", "R")
    assert absorbed and abs(absorbed[0][4] - 12500150) < 200 and abs(absorbed[0][3] - ups[0][4]) < 200
    assert absorbed[0][6] == keys.REASON_ABSORB
    assert [r[2] for r in by("block", "F")] == [keys.FAULT_STUCK]  # DEGRADED shown (and told) first
    assert first_deg < next(i for i, s in enumerate(block) if s[3] == absorbed[0][4])
    assert [(r[2], r[6]) for r in by("recal", "R")] == [(0, keys.REASON_RECALIBRATE)]
    overrun = [r[0] for r in out if r[1] == "F" and r[2] == keys.FAULT_OVERRUN]
    assert overrun.count("later") == 1 and 1 <= len(overrun) <= 2  # at most one per 10 s


def test_sample_path_with_the_real_driver_and_usb_writer_allocates_nothing(micropython):
    """The whole per-sample path as on a board: fdc2214.py over an object with machine.I2C's
    readfrom_mem_into/writeto_mem, the tracker, the packer and usb_serial.USBSerial's write and
    non-blocking poll (its lookups once at start, not per sample), 1000 samples under heap_lock."""
    code = """
import fdc2214_sim, main, usb_serial, micropython
class Sink:
    def __init__(self):
        self.n = 0
    def write(self, b):
        self.n += len(b)
        return len(b)
class NoInput:
    def readinto(self, b):
        return None
out = Sink()
ser = usb_serial.USBSerial(NoInput(), out)
clk = fdc2214_sim.SimClock()
chip = fdc2214_sim.FDC2214Sim(clk)
for c in range(4):
    chip.set_capacitance_pf(c, 68.0 + c)
app = main.App(bus=chip, serial=ser, clock=clk)
def drive(k):
    for i in range(k):
        clk.advance_us(10000)
        app.step()
drive(1700)  # the window fills (n entries, every 15th sample) before the lock
n0, s0 = out.n, app.seq
micropython.heap_lock()
try:
    drive(1000)
finally:
    micropython.heap_unlock()
print(app.seq - s0, out.n - n0, app.trackers[0].base)
"""
    frames, nbytes, base = (int(x) for x in micropython.run(code, timeout=300).text.split())
    assert frames == 1000 and nbytes >= 1000 * 40  # every sample framed and written
    assert base > 0  # a reference was established
