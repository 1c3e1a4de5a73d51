"""`capskin` as a real process in e2e tests: start it, read its JSON lines, stop it by signal."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

CLI = [sys.executable, "-m", "capskin"]


def touch_pf(t: float) -> tuple[float, ...]:
    """A fake board's four channels (pF): channel 0 touched for the second half of every second."""
    return (20.0 + (2.0 if (t % 1.0) > 0.5 else 0.0), 20.0, 20.5, 20.0)


def read_lines(p: subprocess.Popen, n: int, timeout_s: float) -> list[str]:
    """Up to n lines of the process's stdout, until EOF or the timeout."""
    lines, end = [], time.monotonic() + timeout_s
    while len(lines) < n and time.monotonic() < end:
        line = p.stdout.readline()
        if not line:
            break
        lines.append(line)
    return lines


def stop(p: subprocess.Popen, sig: int) -> tuple[str, str]:
    """Send `sig`, wait (kill after 20 s), and return the rest of stdout and stderr.

    Both pipes are drained while it waits: a daemon catching up on a backlog can write more than
    a pipe holds after the reader stopped, and would then block in that write and never get to
    its exit (seen once on a loaded CI machine). `read()` on the file objects also returns what
    an earlier `readline()` buffered.
    """
    got: dict[str, str] = {}
    readers = [
        threading.Thread(target=lambda name=name, f=f: got.__setitem__(name, f.read()), daemon=True)
        for name, f in (("out", p.stdout), ("err", p.stderr))
    ]
    for r in readers:
        r.start()
    p.send_signal(sig)
    try:
        p.wait(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
        for r in readers:
            r.join(timeout=10)
    p.stdout.close()
    p.stderr.close()
    return got.get("out", ""), got.get("err", "")


def frame_records(lines: list[str]) -> list[dict]:
    """The JSON lines that decide a frame, without the "unknown" records (a `link` key: board not
    live, frames late), whose number depends on how long the link took."""
    records = [json.loads(x) for x in lines]
    return [r for r in records if "link" not in r]
