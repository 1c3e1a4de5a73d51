"""`--udp`, `--foxglove`, `--jsonl` switch outputs on without editing the TOML (run and replay --play);
`replay --play` publishes a recording to them. Ports come from the config (free ones here)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

from capskin.config import default_config, dumps_config
from support.recordings import write_recording

CLI = [sys.executable, "-m", "capskin"]


def _config(tmp_path, udp_port: int, foxglove_port: int = 8765):
    text = dumps_config(default_config())
    assert "port = 9870" in text and "port = 8765" in text
    text = text.replace("port = 9870", f"port = {udp_port}").replace("port = 8765", f"port = {foxglove_port}")
    path = tmp_path / "capskin.toml"
    path.write_text(text)
    return path


def _udp_listener() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(60)
    return s


def _free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_replay_play_publishes_the_recording_over_udp(tmp_path):
    rec = write_recording(tmp_path / "run.mcap", n_frames=200)
    with _udp_listener() as rx:
        cfg = _config(tmp_path, rx.getsockname()[1])
        # 2 s of recording at rate 2: read while it plays (a burst could overflow the socket buffer)
        p = subprocess.Popen(
            CLI + ["replay", str(rec), "--play", "--udp", "--rate", "2", "--config", str(cfg)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            got = [json.loads(rx.recv(65536)) for _ in range(200)]
        finally:
            _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert "playing" in err and "UDP 127.0.0.1" in err
    assert [m["seq"] for m in got] == list(range(200))  # every recorded decision, in order
    assert set(got[0]["sensors"]) == {"s0", "s1", "s2", "s3"}


def test_replay_play_needs_an_output_and_a_recording(tmp_path):
    rec = write_recording(tmp_path / "run.mcap", n_frames=10)
    r = subprocess.run(CLI + ["replay", str(rec), "--play"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--play needs an output: --foxglove, --udp or --jsonl" in r.stderr
    csv = tmp_path / "x.csv"
    csv.write_text("t,cap_s0,joint_j1\n0,20,0\n0.01,20,0\n")
    r = subprocess.run(
        CLI + ["replay", str(csv), "--play", "--jsonl"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "--play needs a recording (.mcap)" in r.stderr


def test_run_udp_and_foxglove_flags_switch_outputs_on(tmp_path):
    fox_port = _free_tcp_port()
    with _udp_listener() as rx:
        cfg = _config(tmp_path, rx.getsockname()[1], fox_port)
        p = subprocess.Popen(
            CLI + ["run", "--config", str(cfg), "--udp", "--foxglove", "--seconds", "120", "--no-status"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            first = json.loads(rx.recv(65536))  # the daemon streams decisions to PlotJuggler's port
            assert set(first["sensors"]) == {"s0", "s1", "s2", "s3"}
            end = time.monotonic() + 30
            while True:  # and serves Foxglove on the configured port
                try:
                    with socket.create_connection(("127.0.0.1", fox_port), timeout=5):
                        break
                except OSError:
                    assert time.monotonic() < end, "no Foxglove server"
                    time.sleep(0.2)
        finally:
            p.terminate()
            _, err = p.communicate(timeout=60)
    assert p.returncode == 0, err[-2000:]
    assert f"foxglove: ws://127.0.0.1:{fox_port}" in err
