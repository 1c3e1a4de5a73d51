"""`capskin run` with `[model_state] file`: a restarted daemon is not "learning" at poses it knows.

The simulated demo arm swings joint1 from the first frame; a fresh pose model says "learning" until
its fit is trusted there. Run once (the model is saved at shutdown), run again on the same scenario:
the restored model is in charge from the first frame. Runs count simulated time (--fast --seconds),
so a loaded machine makes them longer, not different.
"""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import time

from capskin.config import default_config, dumps_config
from capskin.config.schema import ModelStateConfig
from capskin.model.state_file import read_state_file
from capskin.record.mcap_reader import read_recording
from capskin.sim.simboard import plan_sim
from support.daemon_process import CLI, frame_records, read_lines, stop

SENSORS = ("link1", "link2")
DEADLINE_S = 180.0  # generous: a firmware boot on a loaded 2-core machine


def _config(tmp_path, state_file) -> str:
    cfg, _ = plan_sim(default_config(), "demo", 0, own_config=False)
    cfg = dataclasses.replace(cfg, model_state=ModelStateConfig(str(state_file), 0.0))
    path = tmp_path / "capskin.toml"
    path.write_text(dumps_config(cfg))
    return str(path)


def _run(config: str, seconds: float, *extra: str) -> tuple[list[dict], str]:
    r = subprocess.run(
        CLI
        + ["run", "--config", config, "--scenario", "demo", "--fast", "--seconds", str(seconds)]
        + ["--jsonl", "--no-status", *extra],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    return frame_records(r.stdout.splitlines()), r.stderr


def _learning(frames: list[dict]) -> dict[int, set[str]]:
    """seq -> sensors in mode "learning" (seq counts frames from the board's start, in both runs)."""
    return {f["seq"]: {s for s in SENSORS if f["sensors"][s]["mode"] == "learning"} for f in frames}


def test_restarted_daemon_knows_the_poses_it_learnt(tmp_path):
    state = tmp_path / "state" / "model.npz"
    config = _config(tmp_path, state)
    first, err1 = _run(config, 12)
    assert "restored" not in err1
    assert state.exists(), err1[-2000:]
    saved = read_state_file(state)
    assert set(saved) == {"board0"} and saved["board0"].state["i"] >= 1100  # 12 s of 10 ms frames
    learning1 = _learning(first)
    assert learning1[min(learning1)] == set(SENSORS)  # a fresh model learns at the arm's first poses

    rec = tmp_path / "second.mcap"
    second, err2 = _run(config, 12, "--record", str(rec))
    assert "board0: pose model restored from" in err2, err2[-2000:]
    learning2 = _learning(second)
    # the first frames come at poses the first run learnt (the handshake decides which frame is the
    # first one decided): the model is in charge at once, and stays so while the arm swings on
    early = sorted(learning2)[:50]
    assert all(learning2[seq] == set() for seq in early), [learning2[s] for s in early]
    assert sum(map(len, learning2.values())) < sum(map(len, learning1.values()))
    assert read_state_file(state)["board0"].state["i"] > saved["board0"].state["i"]  # saved again, longer
    # the recording says so, and its replay (which starts the model fresh) warns that it may differ
    info, _ = read_recording(rec)
    assert info.metadata["model_state:board0"]["restored_from"] == str(state)
    rp = subprocess.run(
        CLI + ["replay", str(rec), "--jsonl", "--no-progress"], capture_output=True, text=True, timeout=240
    )
    assert rp.returncode == 0, rp.stderr[-2000:]
    assert "restored the pose model of board0 from a state file" in rp.stderr
    assert not state.with_name("model.npz.unusable").exists()  # replay never touched the live file


def test_corrupt_state_file_is_one_line_and_a_fresh_model(tmp_path):
    state = tmp_path / "model.npz"
    state.write_bytes(b"PK\x03\x04 this is not a whole zip file")
    frames, err = _run(_config(tmp_path, state), 2)
    lines = [x for x in err.splitlines() if "model state" in x]
    assert len(lines) == 1 and "unreadable" in lines[0] and "fresh" in lines[0], err[-2000:]
    assert _learning(frames)[min(f["seq"] for f in frames)] == set(SENSORS)  # learning from scratch
    assert (tmp_path / "model.npz.unusable").read_bytes().startswith(b"PK\x03\x04 this")
    assert set(read_state_file(state)) == {"board0"}  # the fresh model was saved at shutdown


def test_saved_at_the_interval_while_running_and_at_sigterm(tmp_path):
    """A paced run: the interval's save appears while it runs; SIGTERM saves the frames since."""
    state = tmp_path / "model.npz"
    cfg, _ = plan_sim(default_config(), "demo", 0, own_config=False)
    cfg = dataclasses.replace(cfg, model_state=ModelStateConfig(str(state), 1.0))
    config = tmp_path / "capskin.toml"
    config.write_text(dumps_config(cfg))
    p = subprocess.Popen(
        CLI + ["run", "--config", str(config), "--scenario", "demo", "--jsonl", "--no-status"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        end = time.monotonic() + DEADLINE_S
        while not state.exists() and time.monotonic() < end:
            assert p.stdout.readline(), "capskin run ended before its first save"  # condition wait
        assert state.exists(), "no save at the interval"
        at_interval = read_state_file(state)["board0"].state["i"]
        assert at_interval > 0
        frame_records(read_lines(p, 300, DEADLINE_S))  # more frames decided after that save
    finally:
        _, err = stop(p, signal.SIGTERM)
    assert p.returncode == 0, err[-2000:]
    assert read_state_file(state)["board0"].state["i"] > at_interval
