"""kill -9 from another process at several moments of a recording, the first seconds included:
`capskin recover` makes every cut file complete for the official `mcap` reader's default API, the
recovered file replays to the same decisions, and what is lost is bounded by `flush_s`.

Bound (mcap_writer.Recorder): a message reaches the file at the first write at least `flush_s` after
the previous flush, so only frames handled in the last `flush_s` (plus the batch being handled) are
lost. Asserted as: the newest frame printed on stdout is at most flush_s + BATCH_S newer (host
arrival time) than the newest one in the recovered file.
"""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time

import pytest
from capskin.config import EXAMPLE_TOML
from capskin.record.mcap_reader import read_recording
from mcap.reader import make_reader
from support.daemon_process import CLI, touch_pf
from support.fake_board import FakeBoard

FLUSH_S = 1.0  # the example configuration's
BATCH_S = 0.5  # generous: one loop pass on a loaded machine (frames handled after their arrival)
WAIT_S = 60.0


class Lines:
    """stdout lines of the daemon as they come (a thread: readline blocks)."""

    def __init__(self, p: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, args=(p,), daemon=True)
        self._t.start()

    def _read(self, p: subprocess.Popen) -> None:
        for line in p.stdout:
            self.lines.append(line)

    def frames(self) -> list[dict]:
        return [r for r in (json.loads(x) for x in list(self.lines)) if "link" not in r]

    def join(self) -> None:
        self._t.join(timeout=30)


def _official_count(path) -> int:
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


@pytest.mark.parametrize(
    "after_first_frame, delay_s",
    [(False, 0.3), (False, 1.5), (True, 0.0), (True, 0.5), (True, 1.2), (True, 3.0)],
)
def test_kill_9_at_several_moments_then_recover(tmp_path, after_first_frame, delay_s):
    cfg = tmp_path / "c.toml"
    cfg.write_text(EXAMPLE_TOML)
    assert f"flush_s = {FLUSH_S}" in EXAMPLE_TOML
    rec = tmp_path / "cut.mcap"
    with FakeBoard(touch_pf) as fb:
        p = subprocess.Popen(
            CLI
            + ["run", "--config", str(cfg), "--port", fb.url, "--no-status", "--jsonl", "--record", str(rec)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        out = Lines(p)
        end = time.monotonic() + WAIT_S
        if after_first_frame:
            while not out.frames() and time.monotonic() < end:
                time.sleep(0.01)
            assert out.frames(), "no frame printed"
        time.sleep(delay_s)
        p.send_signal(signal.SIGKILL)  # from this process: the daemon gets no chance to close
        p.wait(timeout=30)
        out.join()
        p.stdout.close()
    printed = out.frames()
    r = subprocess.run(CLI + ["recover", str(rec)], capture_output=True, text=True, timeout=120)
    if not rec.exists() or rec.stat().st_size < 8:  # killed before the file's magic was written
        assert not printed
        return
    assert r.returncode == 0, r.stderr
    fixed = tmp_path / "cut.recovered.mcap"
    info, msgs = read_recording(fixed)
    assert not info.truncated
    assert _official_count(fixed) == len(msgs)  # the official reader's default API reads them all
    _, original = read_recording(rec)
    assert [(m.topic, m.log_time_ns, m.data) for m in original] == [
        (m.topic, m.log_time_ns, m.data) for m in msgs
    ]
    recorded = [m.json() for m in msgs if m.topic == "/capskin/decisions"]
    recorded = [d for d in recorded if "link" not in d]  # frame decisions (unknown records have no seq)
    assert [d["seq"] for d in recorded] == [d["seq"] for d in printed[: len(recorded)]]  # a prefix
    if printed:
        newest_recorded = recorded[-1]["timestamp"] if recorded else None
        lost_s = printed[-1]["timestamp"] - (newest_recorded if recorded else printed[0]["timestamp"])
        assert lost_s <= FLUSH_S + BATCH_S, lost_s
    if recorded:  # replays to the same decisions as the cut file (read by capskin's tolerant reader)
        a = subprocess.run(
            CLI + ["replay", str(rec), "--jsonl", "--no-progress"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        b = subprocess.run(
            CLI + ["replay", str(fixed), "--jsonl", "--no-progress"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert b.returncode == 0 and a.stdout == b.stdout
        replayed = [d for d in map(json.loads, b.stdout.splitlines()) if "link" not in d]
        assert replayed[: len(recorded)] == recorded  # (+1 if the cut fell between a frame and its decision)
        assert "capskin recover" in a.stderr  # the cut is detected and the way out named
