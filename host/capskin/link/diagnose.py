"""Why a port gave no `hello`: what was seen on it, in words, with what to do about it.

A board at the MicroPython REPL (after `capskin flash --stay-in-repl` or `capskin board stop`, or
never flashed), a port that sends nothing, a firmware that crashed into a traceback, and bytes
that are not capskin frames all look the same to the handshake ("no hello"); the bytes it saw
tell them apart. Pure functions: the session logs the text and puts the short form on the
status line.
"""

from __future__ import annotations

from dataclasses import dataclass

REPL_MARKS = (b">>> ", b"raw REPL", b"MicroPython v", b'Type "help()"')
SEEN_MAX = 4096  # bytes kept from one handshake attempt: enough for a banner or a traceback


@dataclass(frozen=True)
class Diagnosis:
    short: str  # for the status line: `board0 DOWN (at the MicroPython REPL)`
    text: str  # one log line: what was seen and what to do


def no_hello(seen: bytes, port: str, timeout_s: float, frames: int = 0) -> Diagnosis:
    """What `seen` (the bytes of one handshake attempt, `frames` of them intact frames) says."""
    if not seen:
        return Diagnosis(
            "no bytes",
            f"no bytes from {port} in {timeout_s:g} s: the board is not powered, not running capskin, "
            f"or this is not its port; `capskin board status --port {port}` says what answers there, "
            f"`capskin flash --port {port}` installs the firmware",
        )
    if b"Traceback (most recent call last)" in seen:
        last = _last_line(seen)
        return Diagnosis(
            "firmware error",
            f"{port} printed a Python traceback instead of capskin frames ({last!r}): the firmware "
            f"failed; `mpremote connect {port} repl` shows the whole error, `capskin flash --port "
            f"{port}` reinstalls it",
        )
    if any(mark in seen for mark in REPL_MARKS):
        return Diagnosis(
            "at the MicroPython REPL",
            f"{port}: a MicroPython REPL answers, not the capskin firmware (stopped by `capskin flash "
            f"--stay-in-repl` or `capskin board stop`, or never installed): `capskin board start --port "
            f"{port}` starts it, `capskin flash --port {port}` installs it",
        )
    if frames:
        return Diagnosis(
            "no hello",
            f"{port} sends {frames} frame(s) but no hello capskin can use; `--log-level debug` shows "
            f"why each was skipped; `capskin flash --port {port}` installs the firmware this capskin speaks",
        )
    return Diagnosis(
        "not capskin frames",
        f"{port} sent {len(seen)} byte(s) but no capskin frame (e.g. {_excerpt(seen)!r}): another "
        "program or device on the port, a wrong baud rate on a UART, or not a capskin board",
    )


def another_version(problem: str, port: str) -> str:
    """The log line for a board speaking another protocol major version."""
    return (
        f"{problem}: the board runs a firmware of another capskin release; `capskin flash --port {port}` "
        "installs this release's firmware (or run the capskin release that matches the board)"
    )


def _last_line(data: bytes) -> str:
    """The traceback's last line (the error), not the prompt after it."""
    lines = [ln.strip() for ln in data.decode("utf-8", "replace").splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith((">>>", ">", "raw REPL"))]
    return lines[-1][:120] if lines else ""


def _excerpt(data: bytes, n: int = 32) -> str:
    return data[:n].decode("latin-1")
