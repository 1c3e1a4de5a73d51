"""`capskin run` with no port: the real firmware on a VirtualBoard, a scenario, the simulated arm."""

from __future__ import annotations

import json
import subprocess
import sys

from capskin.record.mcap_reader import read_recording
from support.daemon_process import frame_records

CLI = [sys.executable, "-m", "capskin"]


def test_run_without_port_drives_the_virtual_board_and_detects_the_contact(tmp_path):
    rec = tmp_path / "sim.mcap"
    # demo: a hand touches link1 at standstill from about 6 s; --seconds counts simulated time, so
    # 9 s reach it however loaded the machine is
    r = subprocess.run(
        CLI
        + ["run", "--scenario", "demo", "--fast", "--seconds", "9", "--jsonl", "--no-status"]
        + ["--record", str(rec)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "simulated board scenario demo" in r.stderr and "connected: capskin firmware" in r.stderr
    live = frame_records(r.stdout.splitlines())
    assert len(live) >= 890, r.stderr[-2000:]  # 9 s of 10 ms frames
    assert live[-1]["t"] - live[0]["t"] >= 9.0 - 1e-6
    seqs = [m["seq"] for m in live]
    assert all((b - a) % 65536 == 1 for a, b in zip(seqs, seqs[1:], strict=False)), "frames lost"
    # the simulated board's own time (clock "device"): 10 ms per frame however fast the run went
    steps = [b["t"] - a["t"] for a, b in zip(live, live[1:], strict=False)]
    assert max(abs(s - 0.01) for s in steps) < 1e-6, (min(steps), max(steps))
    assert set(live[-1]["sensors"]) == {"link1", "link2"}  # the scenario's electrodes
    assert not any(m["joints_stale"] for m in live[50:])  # the simulated arm feeds the joints
    touched = [m for m in live if m["sensors"]["link1"]["contact"]]
    assert touched, "the demo's first contact (link1, standstill) was not detected"
    assert not any(m["sensors"]["link2"]["contact"] for m in live)  # nobody touches link2 before 26 s
    assert any(m["sensors"]["link1"]["mode"] == "still" for m in live)  # the device's reference in charge
    info, msgs = read_recording(rec)
    assert not info.truncated
    assert info.metadata["board:board0"]["fw_version"] == "0.1.0"
    joints = [m.json() for m in msgs if m.topic == "/capskin/joints"]
    assert len(joints) >= len(live) - 5 and set(joints[-1]["angles_rad"]) == {"joint1"}
    # replay gives the same decisions: the arm's angles were recorded before each frame
    rp = subprocess.run(
        CLI + ["replay", str(rec), "--jsonl", "--no-progress"], capture_output=True, text=True, timeout=120
    )
    assert rp.returncode == 0, rp.stderr
    everything = [json.loads(x) for x in r.stdout.splitlines()]  # the unknown records (handshake) too
    assert [json.loads(x) for x in rp.stdout.splitlines()] == everything


def test_unknown_scenario_and_port_with_scenario_are_refused():
    r = subprocess.run(CLI + ["run", "--scenario", "nope"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "unknown scenario 'nope'" in r.stderr and "demo" in r.stderr
    r = subprocess.run(
        CLI + ["run", "--port", "loop://", "--scenario", "demo"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "--scenario needs a simulated board" in r.stderr
