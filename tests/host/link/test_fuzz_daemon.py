"""Daemon-level fuzz: hostile UDP joint datagrams (400-digit angles, integer, 1e300 and day-ahead
timestamps, any bytes) and valid-CRC frames with hostile CBOR from the board, while a fake board
streams; after each, good joints make the frames fresh again and the daemon keeps deciding. The
loop is driven by `Daemon.step()` in the test's thread."""

from __future__ import annotations

import dataclasses
import json
import socket
import time

import cbor2
import pytest
from capskin.app.daemon import Daemon
from capskin.config import default_config
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.fake_board import FakeBoard
from test_fuzz_session import hostile_frames

LIVENESS_S = 30.0  # generous: a loaded 2-core machine; the assertion is "it comes", not how fast


class Capture:
    def __init__(self) -> None:
        self.decisions: list[dict] = []

    def send(self, topic, msg, t, p):
        if topic == "/capskin/decisions":
            self.decisions.append(msg)

    def close(self):
        pass


@pytest.fixture(scope="module")
def rig():
    with FakeBoard() as fb:
        cfg = default_config()
        board = dataclasses.replace(cfg.boards[0], port=fb.url)
        joints = dataclasses.replace(cfg.joints, source="udp", names=("j1",), udp_port=0, max_age_s=0.2)
        cfg = dataclasses.replace(cfg, boards=(board,), joints=joints)
        d = Daemon(cfg, status=False)
        d.build()
        cap = Capture()
        d.out.add(cap)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        yield d, cap, tx, d.sources[0].address, fb
        tx.close()
        d.close()


def _fresh_decision_after(d, cap, tx, addr, t0: float) -> dict:
    """Good joints every step until a frame decided after t0 has fresh joints."""
    end = time.monotonic() + LIVENESS_S
    while time.monotonic() < end:
        tx.sendto(json.dumps({"type": "joints", "angles_rad": {"j1": 0.1}}).encode(), addr)
        d.step()
        fresh = [m for m in cap.decisions if "link" not in m and m["t"] > t0 and not m["joints_stale"]]
        if fresh:
            return fresh[-1]
        time.sleep(0.002)
    raise AssertionError("no fresh decision after the hostile datagrams")


def _json(obj) -> bytes:
    return json.dumps(obj).encode()


BIG = int("1" + "0" * 400)
NOW = time.time()
hostile = st.one_of(
    st.sampled_from(
        [
            _json({"type": "joints", "angles_rad": {"j1": BIG}}),
            b'{"type": "joints", "angles_rad": {"j1": 1' + b"0" * 400 + b"}}",
            _json({"type": "joints", "timestamp": int(NOW), "angles_rad": {"j1": 0.1}}),
            _json({"type": "joints", "timestamp": 1e300, "angles_rad": {"j1": 0.1}}),
            _json({"type": "joints", "timestamp": -1e300, "angles_rad": {"j1": 0.1}}),
            _json({"type": "joints", "timestamp": NOW + 86400, "angles_rad": {"j1": 0.1}}),
            _json({"type": "joints", "timestamp": BIG, "angles_rad": {"j1": 0.1}}),
            b'{"type": "joints", "angles_rad": {"j1": NaN}}',
            _json({"type": BIG, "angles_rad": [0.1]}),
            _json({"type": "joints", "angles_rad": [[0.1]]}),
            cbor2.dumps({"type": "joints", "timestamp": 10**5000, "angles_rad": [10**5000]}),
        ]
    ),
    st.builds(
        lambda ts, a: _json({"type": "joints", "timestamp": ts, "angles_rad": {"j1": a}}),
        st.floats(allow_nan=False) | st.integers(-(2**80), 2**80),
        st.floats(allow_nan=False) | st.integers(-(2**80), 2**80),
    ),
    st.binary(max_size=64),
)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(hostile, min_size=1, max_size=4))
def test_hostile_joint_datagrams_never_stop_or_stale_the_daemon(rig, datagrams):
    d, cap, tx, addr, _ = rig
    _fresh_decision_after(d, cap, tx, addr, 0.0)  # the board is live and the joints fresh
    t0 = time.time()
    for data in datagrams:
        tx.sendto(data, addr)
    d.step()
    last = _fresh_decision_after(d, cap, tx, addr, t0)
    assert d.sessions[0].state == "live"
    assert all(isinstance(s["degraded"], bool) for s in last["sensors"].values())
    del cap.decisions[:-10]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(hostile_frames(), min_size=1, max_size=5))
def test_hostile_board_frames_never_stop_the_daemon(rig, frames):
    d, cap, tx, addr, fb = rig
    _fresh_decision_after(d, cap, tx, addr, 0.0)
    t0 = time.time()
    for data in frames:
        fb.inject(data)
    last = _fresh_decision_after(d, cap, tx, addr, t0)
    assert d.sessions[0].state == "live" and last["board"] == "board0"
    del cap.decisions[:-10]
