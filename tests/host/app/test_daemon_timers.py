"""The daemon's timers (unknown records, the model state file, the status line) run on every idle
pass and at most every TIMERS_S while messages come, not once per frame."""

from __future__ import annotations

import dataclasses

from capskin.app import daemon as daemon_mod
from capskin.app.daemon import Daemon
from capskin.config import default_config


def test_timers_run_every_idle_pass_and_at_most_every_timers_s_while_frames_come(monkeypatch):
    cfg = default_config()
    board = dataclasses.replace(cfg.boards[0], port="socket://127.0.0.1:9")  # never opened here
    d = Daemon(dataclasses.replace(cfg, boards=(board,)), status=False)
    d.build()
    clock = [1000.0]
    monkeypatch.setattr(daemon_mod.time, "monotonic", lambda: clock[0])
    ticks: list[float] = []
    saves: list[float] = []
    tick = d.pipeline.tick
    monkeypatch.setattr(d.pipeline, "tick", lambda now_ns, links: ticks.append(now_ns) or tick(now_ns, links))
    monkeypatch.setattr(d.model_store, "maybe_save", lambda now_s: saves.append(now_s) or False)
    handled = [1]
    monkeypatch.setattr(d.sessions[0], "poll", lambda: handled[0])
    for _ in range(100):  # a frame every 1 ms for 0.1 s
        d.step()
        clock[0] += 0.001
    busy = len(ticks)
    assert 1 <= busy <= 0.1 / getattr(daemon_mod, "TIMERS_S", 0.02) + 1 and len(saves) == busy
    handled[0] = 0
    for _ in range(5):  # idle passes: the timers every time
        d.step()
        clock[0] += 0.001
    assert len(ticks) == busy + 5 and len(saves) == busy + 5
