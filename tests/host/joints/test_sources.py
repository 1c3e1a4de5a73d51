"""Joint sources: UDP JSON and CBOR datagrams, bad datagrams counted, mapping, CSV file."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import cbor2
import pytest
from capskin.config import JointMap
from capskin.joints.sources import (
    FileJointSource,
    JointInput,
    JointMessageError,
    UdpJointSource,
    parse_joint_message,
)
from capskin.paths import REPO_ROOT
from hypothesis import given
from hypothesis import strategies as st


def _drain(src: UdpJointSource, want: int, timeout_s: float = 5.0) -> None:
    end = time.monotonic() + timeout_s
    while src.n_received < want and time.monotonic() < end:
        src.poll()
        time.sleep(0.005)


@pytest.fixture
def udp():
    ji = JointInput(["a", "b"], max_age_s=1.0, mapping=[JointMap("b", "elbow", scale=-1.0, offset_rad=0.5)])
    src = UdpJointSource(ji, "127.0.0.1", 0, clock=lambda: 42.0)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield ji, src, lambda data: tx.sendto(data, src.address)
    tx.close()
    src.close()


def test_udp_json_cbor_and_bad_datagrams(udp):
    ji, src, send = udp
    assert src.address[0] == "127.0.0.1"
    send(json.dumps({"type": "joints", "timestamp": 10.0, "angles_rad": {"a": 0.1, "elbow": 0.2}}).encode())
    send(cbor2.dumps({"type": "joints", "timestamp": 11.0, "angles_rad": {"a": 0.3, "elbow": 0.4}}))
    send(b"\xff\x00garbage")
    send(json.dumps({"type": "joints", "angles_rad": {"a": 1.0}}).encode())  # elbow missing
    send(json.dumps({"angles_rad": [2.0, 3.0]}).encode())  # no timestamp: receive time (42.0)
    _drain(src, 5)
    assert ji.n_bad == 2 and ji.buffer.n_pushed == 3
    s = ji.buffer.at(10.5)
    assert s.angles_rad == pytest.approx([0.2, 0.5 - 0.3])  # midway, b = -elbow + 0.5
    assert ji.buffer.at(42.0).angles_rad == pytest.approx([2.0, 0.5 - 3.0])


@given(data=st.binary(max_size=64))
def test_any_bytes_parse_or_raise_joint_message_error(data):
    try:
        parse_joint_message(data)
    except JointMessageError:
        pass


def test_example_sender_reaches_the_listener(udp):
    ji, src, _ = udp
    ji2 = JointInput(["j1", "j2"], max_age_s=1.0)
    src2 = UdpJointSource(ji2, "127.0.0.1", 0)
    try:
        sender = REPO_ROOT / "examples" / "udp_joint_sender.py"
        for extra in ([], ["--cbor"]):
            subprocess.run(
                [
                    sys.executable,
                    str(sender),
                    "--port",
                    str(src2.address[1]),
                    "--rate",
                    "200",
                    "--seconds",
                    "0.2",
                ]
                + extra,
                check=True,
                timeout=30,
            )
            src2.poll()
        assert ji2.buffer.n_pushed >= 10 and ji2.n_bad == 0
    finally:
        src2.close()


def test_file_source(tmp_path):
    f = tmp_path / "j.csv"
    f.write_text("t,joint_j1,joint_j2\n0.0,0.0,1.0\n1.0,1.0,3.0\n")
    ji = JointInput(["j1", "j2"], max_age_s=2.0)
    FileJointSource(ji, str(f), t0_host_s=100.0)
    assert ji.buffer.at(100.5).angles_rad == pytest.approx([0.5, 2.0])


def test_board_joints_in_urad():
    ji = JointInput(["a", "b"], max_age_s=1.0)
    ji.push_urad(1.0, [1_000_000, -500_000])
    assert ji.buffer.at(1.0).angles_rad == pytest.approx([1.0, -0.5])
    with pytest.raises(JointMessageError, match="expected 2"):
        ji.push_urad(2.0, [1])


def test_hostile_timestamps_and_numbers_are_refused_and_later_joints_stay_fresh(udp):
    ji, src, send = udp  # host clock 42.0
    big = int("1" + "0" * 400)
    for msg in (
        {"timestamp": 42.0 + 86400, "angles_rad": [0.1, 0.1]},  # a day ahead
        {"timestamp": 1e300, "angles_rad": [0.1, 0.1]},
        {"timestamp": -1e300, "angles_rad": [0.1, 0.1]},
        {"timestamp": big, "angles_rad": [0.1, 0.1]},
        {"timestamp": 41.0, "angles_rad": [big, 0.1]},
    ):
        send(json.dumps(msg).encode())
    send(json.dumps({"timestamp": 41, "angles_rad": [0.2, 0.2]}).encode())  # an integer timestamp is fine
    _drain(src, 6)
    assert ji.n_bad == 5 and ji.buffer.n_pushed == 1
    assert not ji.buffer.at(41.5).stale  # max_age_s 1.0: the good sample serves later frames
