"""Install firmware and configuration on a board: stage, verify, switch, reset, check `hello`.

Files are written into /.capskin_stage and checked by SHA-256 on the board before anything in
place is touched. The switch then removes /main.py first and moves it in last, so a board that
loses power half-way boots to the REPL (rerun `capskin flash`), never a half-installed firmware.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial
from mpremote.transport import TransportError
from mpremote.transport_serial import SerialTransport

from capskin.flash.board import FlashError
from capskin.flash.build import CONFIG_PATH, MANIFEST, Item
from capskin.protocol import (
    Deframer,
    Fault,
    FaultCode,
    FaultSource,
    Hello,
    ProtocolError,
    RequestHello,
    decode,
    encode_frame,
    enum_name,
)
from capskin.protocol.keys import PROTOCOL_MAJOR

STAGE = "/.capskin_stage"
Say = Callable[[str], None]

# Runs on the board: move staged files into place, main.py last; drop .py/.mpy twins that would
# shadow the new module (MicroPython imports X.py before X.mpy).
SWITCH = """import os
def _rm(p):
    try:
        os.remove(p)
    except OSError:
        pass
names = %r
if '/main.py' in names:
    _rm('/main.py')
for dest in names:
    stem = dest[:-4] if dest.endswith('.mpy') else dest[:-3] if dest.endswith('.py') else None
    if stem and dest != '/main.py':
        _rm(stem + '.py')
        _rm(stem + '.mpy')
    _rm(dest)
    os.rename(%r + dest, dest)
os.rmdir(%r)
print('switched', len(names))
"""


FAULTS_AFTER_HELLO_S = 0.5  # the firmware sends its standing (board file) faults right after hello


@dataclass(frozen=True)
class HelloCheck:
    hello: Hello
    seconds: float
    faults: tuple[Fault, ...] = ()  # what the board reported in FAULTS_AFTER_HELLO_S after its hello

    def problems(self) -> list[str]:
        """What is wrong with the running board: faults it reported, chips that do not answer."""
        out = []
        for f in self.faults:
            where = f" (channel {f.ch})" if f.ch is not None else ""
            source, code = enum_name(FaultSource, f.source), enum_name(FaultCode, f.code)
            out.append(f"fault {source}/{code}{where}: {f.detail or ''}")
        for i, (m, d) in enumerate(zip(self.hello.chip_mfrs or (), self.hello.chip_devs or (), strict=False)):
            if m == 0 or d == 0:
                out.append(f"chip {i} does not answer (ids 0): check its wiring and address")
        return out


def _exec(transport: SerialTransport, code: str, what: str) -> str:
    try:
        return transport.exec(code).decode(errors="replace")
    except TransportError as exc:
        raise FlashError(f"{what} failed on the board: {str(exc).strip()}") from exc


def _clear_stage(transport: SerialTransport) -> None:
    _exec(
        transport,
        f"import os\ntry:\n for n in os.listdir({STAGE!r}):\n  os.remove({STAGE!r} + '/' + n)\n"
        f" os.rmdir({STAGE!r})\nexcept OSError:\n pass\n",
        "clearing the staging directory",
    )


CopyHook = Callable[[SerialTransport, Item], None]


def stage(
    transport: SerialTransport, items: list[Item], say: Say, after_copy: CopyHook | None = None
) -> None:
    """Copy every item into the staging directory and verify its hash on the board.

    `after_copy` runs between the copy and the hash check (tests use it to damage a file)."""
    _clear_stage(transport)
    _exec(transport, f"import os\nos.mkdir({STAGE!r})", "creating the staging directory")
    for item in items:
        path = STAGE + item.dest
        try:
            transport.fs_writefile(path, item.data)
            if after_copy is not None:
                after_copy(transport, item)
            got = transport.fs_hashfile(path, "sha256").hex()
        except (TransportError, OSError) as exc:
            _clear_stage(transport)
            raise FlashError(f"copy of {item.dest} failed: {exc}; the old firmware is untouched") from exc
        if got != item.sha256:
            _clear_stage(transport)
            raise FlashError(
                f"copy of {item.dest} failed: board has SHA-256 {got[:12]}, expected {item.sha256[:12]}; "
                "the old firmware is untouched"
            )
        say(f"  staged {item.dest} ({len(item.data)} bytes, sha256 {item.sha256[:12]})")


def switch(transport: SerialTransport, items: list[Item]) -> None:
    names = [i.dest for i in items]
    out = _exec(transport, SWITCH % (names, STAGE, STAGE), "switching to the new files")
    if f"switched {len(names)}" not in out:
        raise FlashError(f"switching to the new files failed: board said {out.strip()!r}")


def manifest_item(items: list[Item], version: str) -> Item:
    """A record of what was installed, so a later flash (or a person) can see it on the board."""
    body = {"fw_version": version, "files": {i.dest: i.sha256 for i in items}}
    return Item("/" + MANIFEST, json.dumps(body, sort_keys=True).encode(), "<manifest>")


def config_item(board_json: dict) -> Item:
    return Item(CONFIG_PATH, (json.dumps(board_json, sort_keys=True) + "\n").encode(), "<config>")


def soft_reset(transport: SerialTransport) -> None:
    """Leave the raw REPL and soft-reset from the friendly one, which runs main.py (as at power-on)."""
    transport.exit_raw_repl()
    time.sleep(0.05)
    transport.serial.write(b"\x04")
    time.sleep(0.05)
    transport.close()


def read_hello(port: str, timeout_s: float = 10.0) -> HelloCheck:
    """Wait for the firmware's hello (asking for it each second); FlashError if none arrives."""
    t0 = time.monotonic()
    deframer = Deframer()
    seq = 100
    try:
        ser = serial.serial_for_url(port, baudrate=115200, timeout=0.05)
    except (serial.SerialException, OSError) as exc:
        raise FlashError(f"cannot reopen {port} after the reset: {exc}") from exc
    with ser:
        next_ask = t0 + 1.0
        hello: Hello | None = None
        faults: list[Fault] = []
        while time.monotonic() - t0 < timeout_s:
            for msg in _read_messages(ser, deframer):
                if isinstance(msg, Hello) and hello is None:
                    hello, seconds = msg, time.monotonic() - t0
                elif isinstance(msg, Fault) and hello is not None:
                    faults.append(msg)  # the same read as the hello: its standing faults follow it
            if hello is not None:
                faults += _faults_after(ser, deframer, FAULTS_AFTER_HELLO_S)
                return HelloCheck(hello, seconds, tuple(faults))
            if time.monotonic() > next_ask:
                seq += 1
                ser.write(b"\x00" + encode_frame(RequestHello(seq=seq)))
                next_ask += 1.0
    raise FlashError(
        f"no hello from the firmware within {timeout_s} s after the reset: connect with "
        f"`mpremote connect {port} repl` to see its error"
    )


def _read_messages(ser, deframer: Deframer) -> list:
    """The messages one read of the port completes; undecodable frames are skipped, another protocol
    major version is a FlashError."""
    out = []
    for payload in deframer.feed(ser.read(ser.in_waiting or 1)):
        try:
            out.append(decode(payload))
        except ProtocolError as exc:
            if "major version" in str(exc):
                raise FlashError(f"the board speaks another protocol: {exc}") from exc
    return out


def _faults_after(ser, deframer: Deframer, seconds: float) -> list[Fault]:
    """Fault frames arriving within `seconds` (the rest of the stream is not needed here)."""
    faults: list[Fault] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        faults += [m for m in _read_messages(ser, deframer) if isinstance(m, Fault)]
    return faults


def check_hello(check: HelloCheck, version: str) -> None:
    if check.hello.fw_version != version:
        raise FlashError(
            f"board runs firmware {check.hello.fw_version!r} after the flash, expected {version!r}: "
            "an older copy may shadow the new one; look at the files with `mpremote fs ls`"
        )


def install(
    transport: SerialTransport,
    items: list[Item],
    board_json: dict | None,
    version: str | None,
    say: Say,
    after_copy: CopyHook | None = None,
) -> None:
    """Stage and verify everything (configuration, firmware, manifest), then switch, main.py last."""
    extra = [config_item(board_json)] if board_json is not None else []
    if version is not None and items:
        extra.append(manifest_item(items, version))
    firmware = [i for i in items if i.dest != "/main.py"]
    mains = [i for i in items if i.dest == "/main.py"]
    ordered = extra + firmware + mains
    stage(transport, ordered, say, after_copy)
    switch(transport, ordered)
    say(f"  switched {len(ordered)} files into place (protocol v{PROTOCOL_MAJOR})")
