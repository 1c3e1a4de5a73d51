"""ROS 2 over Zenoh as separate processes on 127.0.0.1 (peer mode, no scouting, explicit endpoints).

A publisher sends sensor_msgs/msg/JointState the rmw_zenoh way (or the bridge's), a daemon runs on
a virtual board with `[joints] source = "zenoh"` and `[outputs.zenoh]`, and independent subscribers
decode what it publishes with rosbags. Every wait is for a condition, with a generous timeout.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from support.daemon_process import CLI
from support.ros2_peer import POISON_RAD

PEER = [sys.executable, str(Path(__file__).parents[1] / "support" / "ros2_peer.py")]
WAIT_S = 90.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def config(
    tmp_path: Path, layout: str, listen: int, connect: int, robot: str = "arm1", joints: bool = True
) -> Path:
    p = tmp_path / f"{robot}.toml"
    text = f"""
[[boards]]
name = "board0"
port = ""
clock = "host"
[[boards.sensors]]
name = "s0"
channel = 0
[[boards.sensors]]
name = "s1"
channel = 1
[joints]
source = "zenoh"
names = ["j1", "j2"]
max_age_s = 0.5
[joints.map.j1]
from = "joint_a"
[joints.map.j2]
from = "joint_b"
[outputs.zenoh]
enabled = true
robot = "{robot}"
[zenoh]
layout = "{layout}"
listen = ["tcp/127.0.0.1:{listen}"]
connect = ["tcp/127.0.0.1:{connect}"]
"""
    p.write_text(text if joints else text.replace('source = "zenoh"', 'source = "none"'))
    return p


def peer(*args: str) -> subprocess.Popen:
    env_path = str(Path(__file__).parents[1])
    env = dict(os.environ, PYTHONPATH=env_path + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen(
        PEER + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    assert p.stdout.readline().strip() == "ready", p.stderr.read()
    return p


def end(p: subprocess.Popen) -> str:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    try:
        p.wait(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
    err = p.stderr.read()
    p.stdout.close()
    p.stderr.close()
    return err


def records(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    return [json.loads(x) for x in lines[:-1] + ([lines[-1]] if lines and lines[-1].endswith("}") else [])]


def wait_for(cond, what: str, timeout_s: float = WAIT_S, detail=None):
    """cond() until it holds; `detail()` says what was there instead when it times out."""
    end_t = time.monotonic() + timeout_s
    while time.monotonic() < end_t:
        got = cond()
        if got:
            return got
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}" + (f" ({detail()})" if detail else ""))


class DaemonLines:
    """The daemon's --jsonl frame decisions, read as they come (its stdout must keep draining);
    `unknown_records` are its unknown records (board not live yet, or late), which have no seq."""

    def __init__(self, p: subprocess.Popen) -> None:
        import threading

        self.p, self.lines, self.unknown_records = p, [], []
        self.t = threading.Thread(target=self._read, daemon=True)
        self.t.start()

    def _read(self) -> None:
        for line in self.p.stdout:
            m = json.loads(line)
            if "link" in m:
                self.unknown_records.append(m)
            else:
                self.lines.append(m)

    def stop(self) -> str:
        self.p.send_signal(signal.SIGINT)
        try:
            self.p.wait(timeout=30)
        finally:
            if self.p.poll() is None:
                self.p.kill()
                self.p.wait(timeout=10)
        self.t.join(timeout=10)
        return self.p.stderr.read()


def daemon(cfg: Path) -> DaemonLines:
    p = subprocess.Popen(
        CLI + ["run", "--config", str(cfg), "--jsonl", "--no-status"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return DaemonLines(p)


def count(items, pred) -> int:
    return sum(1 for x in items if pred(x))


def test_rmw_zenoh_joints_in_bad_ones_counted_decisions_out_as_ros2(tmp_path):
    p_pub, p_daemon = free_port(), free_port()
    stop_file, sub_out = tmp_path / "stop-good", tmp_path / "sub.jsonl"
    pub = peer("publish", "--listen", f"tcp/127.0.0.1:{p_pub}", "--bad", "--stop-file", str(stop_file))
    sub = peer(
        "subscribe", "--connect", f"tcp/127.0.0.1:{p_daemon}", "--key", "capskin/**",
        "--key", "0/capskin/**", "--out", str(sub_out),
    )  # fmt: skip
    d = daemon(config(tmp_path, "rmw_zenoh", p_daemon, p_pub))
    try:
        wait_for(lambda: count(d.lines, lambda m: not m["joints_stale"]) >= 50, "fresh joints from zenoh")
        wait_for(lambda: count(records(sub_out), lambda r: r["kind"] == "ros") >= 40, "ROS 2 messages")
        stop_file.touch()  # from now on only bad messages: the joints must go stale
        n = len(d.lines)
        wait_for(lambda: count(d.lines[n:], lambda m: m["joints_stale"]) >= 50, "stale joints")
    finally:
        err = d.stop()
        end(pub)
        end(sub)
    assert d.p.returncode == 0, err
    summary = [x for x in err.splitlines() if "zenoh joints:" in x and "received" in x]
    assert summary, err
    for reason in ("type_hash", "malformed", "names", "nan"):
        assert f" {reason} " in summary[-1] + " ", summary[-1]
    assert "Traceback" not in err
    # after the good messages stopped every frame is stale, every sensor degraded: bad ones kept nothing
    last = d.lines[-20:]
    assert all(m["joints_stale"] and all(s["degraded"] for s in m["sensors"].values()) for m in last)

    got = records(sub_out)
    joints = [r["msg"] for r in got if r["key"] == "capskin/arm1/joints"]
    assert joints and all(abs(q) <= 0.5 + 1e-9 for j in joints for q in j["angles_rad"].values())
    assert not any(math.isclose(q, POISON_RAD) for j in joints for q in j["angles_rad"].values())
    assert any(r["key"] == "capskin/arm1/board0/device" and r["n_bytes"] > 0 for r in got)

    by_seq = {m["seq"]: m for m in d.lines}
    frames = [r for r in got if r.get("type") == "capskin_msgs/msg/SkinFrame"]
    frames = [r for r in frames if any(s["mode"] != "unknown" for s in r["msg"]["sensors"])]
    diags = [r for r in got if r.get("type") == "diagnostic_msgs/msg/DiagnosticArray"]
    assert frames and diags
    assert frames[0]["key"].startswith(
        "0/capskin/arm1/board0/frame/capskin_msgs::msg::dds_::SkinFrame_/RIHS01_"
    )
    for r in frames:
        f = r["msg"]
        m = by_seq[f["seq"]]
        assert f["joints_stale"] == m["joints_stale"] and f["board"] == "board0"
        for s in f["sensors"]:
            want = m["sensors"][s["name"]]
            assert s["contact"] == want["contact"] and s["degraded"] == want["degraded"]
            assert math.isclose(s["proximity"], want["proximity"], abs_tol=1e-6)
    seqs: dict[str, list[int]] = {}  # rmw_zenoh's attachment on every ROS 2 message, seq per key
    gids: dict[str, set[str]] = {}
    for r in got:
        if r["kind"] == "ros":
            assert r["attachment"] is not None, r["key"]
            seqs.setdefault(r["key"], []).append(r["attachment"][0])
            gids.setdefault(r["key"], set()).add(r["attachment"][2])
    assert all(s == sorted(s) and len(set(s)) == len(s) for s in seqs.values())
    assert all(len(g) == 1 for g in gids.values()) and len({next(iter(g)) for g in gids.values()}) == len(
        gids
    )
    # (diagnostics go out for the unknown records too: a board not live yet, as under load at start)
    by_stamp_ns = {round(m["timestamp"] * 1e9): m for m in d.lines + d.unknown_records}
    for r in diags:  # level ERROR exactly when the daemon said degraded
        st_ns = r["msg"]["header"]["stamp"]["sec"] * 1_000_000_000 + r["msg"]["header"]["stamp"]["nanosec"]
        m = by_stamp_ns[st_ns]
        for st in r["msg"]["status"]:
            sensor = st["name"].rsplit("/", 1)[-1]
            assert (st["level"] == 2) == m["sensors"][sensor]["degraded"], st


def heard_by_both(early_out: Path, late_out: Path) -> list[tuple[dict, dict]]:
    """(late, early) pairs of the frame decisions both subscribers received, matched by
    (seq, timestamp); unknown records have no seq and are left out."""
    e_dec = {
        (r["msg"]["seq"], r["msg"]["timestamp"]): r["msg"]
        for r in records(early_out)
        if r["key"].endswith("/decisions") and "link" not in r["msg"]
    }
    l_dec = [r["msg"] for r in records(late_out) if "link" not in r["msg"]]
    return [(m, e_dec[(m["seq"], m["timestamp"])]) for m in l_dec if (m["seq"], m["timestamp"]) in e_dec]


def test_bridge_layout_late_subscriber_and_daemon_restart(tmp_path):
    p_pub, p_daemon = free_port(), free_port()
    early_out, late_out = tmp_path / "early.jsonl", tmp_path / "late.jsonl"
    pub = peer("publish", "--listen", f"tcp/127.0.0.1:{p_pub}", "--layout", "bridge")
    early = peer("subscribe", "--connect", f"tcp/127.0.0.1:{p_daemon}", "--layout", "bridge",
                 "--key", "capskin/**", "--out", str(early_out))  # fmt: skip
    cfg = config(tmp_path, "bridge", p_daemon, p_pub)
    d = daemon(cfg)
    late = None
    try:
        wait_for(
            lambda: count(d.lines, lambda m: not m["joints_stale"]) >= 100,
            "fresh joints (bridge)",
            detail=lambda: (
                f"{len(d.lines)} decisions, {count(d.lines, lambda m: not m['joints_stale'])} "
                f"with fresh joints, {len(d.unknown_records)} unknown records"
            ),
        )
        joined_after = d.lines[-1]["seq"]
        late = peer("subscribe", "--connect", f"tcp/127.0.0.1:{p_daemon}", "--layout", "bridge",
                    "--key", "capskin/*/*/decisions", "--out", str(late_out))  # fmt: skip
        wait_for(lambda: len(records(late_out)) >= 30, "the late subscriber's first decisions")
        err1 = d.stop()
        assert d.p.returncode == 0, err1
        n_early = len(records(early_out))
        d = daemon(cfg)  # restarted mid-run, same endpoints: both subscribers hear it again
        wait_for(lambda: count(d.lines, lambda m: not m["joints_stale"]) >= 20, "joints after the restart")
        wait_for(lambda: len(records(early_out)) > n_early + 20, "the early subscriber after the restart")
        # Zenoh drops what a loaded subscriber cannot take (never blocks the daemon): wait until
        # enough decisions reached both, rather than assume none were dropped.
        wait_for(lambda: len(heard_by_both(early_out, late_out)) >= 20, "20 decisions both subscribers heard")
    finally:
        err = d.stop()
        end(pub)
        end(early)
        if late is not None:
            end(late)
    assert d.p.returncode == 0, err
    lt = records(late_out)
    e = [r for r in records(early_out) if "link" not in r.get("msg", {})]
    l_dec = [r["msg"] for r in lt if "link" not in r["msg"]]
    assert all(r["key"] == "capskin/arm1/board0/decisions" for r in lt)
    assert l_dec[0]["seq"] > joined_after - 50  # it joined late: it never saw the start
    both = heard_by_both(early_out, late_out)
    assert len(both) >= 20 and all(mine == theirs for mine, theirs in both)
    bridge_ros = [r for r in e if r["kind"] == "ros"]
    assert any(r["key"] == "capskin/arm1/board0/diagnostics" for r in bridge_ros)
    assert any(
        r["key"] == "capskin/arm1/board0/s0/proximity" and 0 <= r["msg"]["data"] <= 1 for r in bridge_ros
    )


def test_daemon_without_a_router_starts_and_ends_cleanly(tmp_path):
    cfg = config(tmp_path, "rmw_zenoh", free_port(), free_port())  # nobody at the connect endpoint
    r = subprocess.run(
        CLI + ["run", "--config", str(cfg), "--jsonl", "--no-status", "--seconds", "1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert lines and all(m["joints_stale"] for m in lines)  # no joints ever: stale, degraded, never clear
    assert all(s["degraded"] for m in lines for s in m["sensors"].values())


def test_watch_shows_every_robot_and_says_when_one_falls_silent(tmp_path):
    """Two daemons on two virtual boards; `capskin watch` and a rosbags subscriber hear both."""
    p1, p2 = free_port(), free_port()
    sub_out = tmp_path / "both.jsonl"
    sub = peer("subscribe", "--connect", f"tcp/127.0.0.1:{p1}", "--connect", f"tcp/127.0.0.1:{p2}",
               "--key", "0/capskin/**", "--out", str(sub_out))  # fmt: skip
    d1 = daemon(config(tmp_path, "rmw_zenoh", p1, free_port(), robot="arm1", joints=False))
    d2 = daemon(config(tmp_path, "rmw_zenoh", p2, free_port(), robot="arm2", joints=False))
    w = subprocess.Popen(
        CLI + ["watch", "capskin/*/*/decisions", "--connect", f"tcp/127.0.0.1:{p1}",
               "--connect", f"tcp/127.0.0.1:{p2}", "--every-s", "0", "--silent-s", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    lines: list[str] = []
    import threading

    reader = threading.Thread(target=lambda: lines.extend(w.stdout), daemon=True)
    reader.start()
    try:
        for robot in ("arm1", "arm2"):
            wait_for(lambda r=robot: any(x.startswith(f"{r}/board0 seq ") for x in list(lines)), robot)
            wait_for(
                lambda r=robot: any(
                    x.get("type") == "capskin_msgs/msg/SkinFrame" and x["msg"]["robot"] == r
                    for x in records(sub_out)
                ),
                f"{robot}'s SkinFrame decoded with rosbags",
            )
        view = subprocess.run(  # the live table (rich), leaving its final state on stderr
            CLI + ["watch", "--view", "--connect", f"tcp/127.0.0.1:{p2}", "--seconds", "4"],
            capture_output=True, text=True, timeout=120, env=dict(os.environ, COLUMNS="200"),
        )  # fmt: skip
        assert view.returncode == 0 and "arm2/board0/s0" in view.stderr, view.stderr
        d1.stop()  # arm1 goes away: the view must say so, arm2 goes on
        wait_for(lambda: any(x.startswith("arm1/board0 SILENT") for x in list(lines)), "arm1 SILENT")
        n = len(lines)
        wait_for(
            lambda: any(x.startswith("arm2/board0 seq ") for x in list(lines)[n:]), "arm2 after arm1 left"
        )
    finally:
        for d in (d1, d2):
            if d.p.poll() is None:
                d.stop()
        w.send_signal(signal.SIGINT)
        w.wait(timeout=30)
        reader.join(timeout=10)
        end(sub)
    assert w.returncode == 0, w.stderr.read()
    for x in lines:  # s0..s1 each with a state word; no joints configured: no joints field
        robot_board, _, sensors = x.partition(" | ")
        assert robot_board.split(" ")[0] in ("arm1/board0", "arm2/board0")
        if " seq " in robot_board:
            words = ("clear", "prox", "CONTACT", "DEGRADED", "prox?", "CONTACT?", "UNKNOWN")
            assert all(w_.split(":")[1] in words for w_ in sensors.split())


def test_watch_refuses_a_bad_pattern_and_endpoint():
    r = subprocess.run(CLI + ["watch", "capskin/**/a**"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "is not a Zenoh key expression" in r.stderr
    r = subprocess.run(CLI + ["watch", "--connect", "localhost"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "'localhost' is not a Zenoh endpoint" in r.stderr
