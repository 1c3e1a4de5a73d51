"""A built wheel installed into a fresh venv outside the repository: replay, the simulated board
and flash --dry-run work from there (the firmware and the Node side travel inside the wheel)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from capskin.paths import REPO_ROOT

pytestmark = pytest.mark.timeout(1200)  # pip and npm installs from their registries (caches help)


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert r.returncode == 0, f"{cmd}: {r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    tmp = tmp_path_factory.mktemp("wheel")
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(REPO_ROOT)],
        timeout=900,
    )
    (wheel,) = (tmp / "dist").glob("capskin-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], timeout=300)
    _run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)], timeout=900)
    work = tmp / "elsewhere"  # not the repository: nothing can be found by relative paths
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["CAPSKIN_CACHE"] = str(tmp / "cache")
    return {"wheel": wheel, "bin": venv / "bin", "cwd": work, "env": env}


def test_the_wheel_carries_the_firmware_and_the_node_side(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for p in sorted((REPO_ROOT / "firmware").glob("*.py")):
        assert f"capskin/_shipped/firmware/{p.name}" in names
    assert {"capskin/_shipped/js/bridge.mjs", "capskin/_shipped/js/package-lock.json"} <= names
    for p in (REPO_ROOT / "ros2" / "capskin_msgs" / "msg").glob("*.msg"):  # capskin_msgs for ROS 2 output
        assert f"capskin/_shipped/ros2_msgs/{p.name}" in names


def test_installed_capskin_replays_a_csv_outside_the_repository(installed):
    csv = installed["cwd"] / "run.csv"
    rows = ["t,cap_s0,joint_j1"] + [f"{i * 0.01:.2f},68.0,0.0" for i in range(300)]
    csv.write_text("\n".join(rows) + "\n")
    cfg = installed["cwd"] / "capskin.toml"
    cfg.write_text(
        '[[boards]]\nname = "board0"\n[[boards.sensors]]\nname = "s0"\nchannel = 0\n'
        '[joints]\nsource = "none"\nnames = ["j1"]\n'
    )
    capskin_cmd = str(installed["bin"] / "capskin")
    r = _run(
        [capskin_cmd, "replay", str(csv), "--config", str(cfg), "--jsonl", "--no-progress"],
        cwd=installed["cwd"],
        env=installed["env"],
        timeout=300,
    )
    out = [json.loads(x) for x in r.stdout.splitlines()]
    assert len(out) == 300 and set(out[-1]["sensors"]) == {"s0"}
    import capskin

    code = "import capskin.paths as p; print(p.FIRMWARE_DIR, p.INSTALLED)"
    where = _run(
        [str(installed["bin"] / "python"), "-c", code],
        cwd=installed["cwd"],
        env=installed["env"],
    ).stdout.split()
    assert where[1] == "True" and not where[0].startswith(str(Path(capskin.__file__).parents[2]))


def test_installed_capskin_simulates_a_board_and_flash_dry_run_reads_it(installed):
    sim = subprocess.Popen(
        [str(installed["bin"] / "capskin"), "sim", "--fast"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=installed["cwd"],
        env=installed["env"],
    )
    try:
        port = sim.stdout.readline().strip()  # first use: npm ci of the pinned runtime, then the pty
        assert port.startswith("/dev/"), sim.stderr.read() if sim.poll() is not None else port
        r = _run(
            [str(installed["bin"] / "capskin"), "flash", "--dry-run", "--port", port],
            cwd=installed["cwd"],
            env=installed["env"],
            timeout=300,
        )
        assert "would copy /main.py" in r.stdout and "_shipped/firmware/main.py" in r.stdout
    finally:
        sim.send_signal(signal.SIGINT)
        try:
            sim.wait(timeout=30)
        except subprocess.TimeoutExpired:
            sim.kill()


def test_installed_capskin_serialises_capskin_msgs_outside_the_repository(installed):
    from capskin.ros2 import cdr

    code = "from capskin.ros2 import cdr; print(cdr.type_hash('capskin_msgs/msg/SkinFrame'))"
    r = _run([str(installed["bin"] / "python"), "-c", code], cwd=installed["cwd"], env=installed["env"])
    assert r.stdout.strip() == cdr.type_hash("capskin_msgs/msg/SkinFrame")  # the same definitions
