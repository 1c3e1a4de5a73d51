"""Board session against a fake board speaking the real protocol over socket://."""

from __future__ import annotations

import dataclasses
import time

import pytest
from capskin.config import default_config
from capskin.joints.sources import JointInput
from capskin.link.session import BoardSession
from capskin.outputs.base import Fanout
from capskin.pipeline.live import Pipeline
from capskin.protocol import Param, Sample, SetParams, frame
from support.fake_board import FakeBoard


class Capture:
    def __init__(self):
        self.msgs = []

    def send(self, topic, msg, t, p):
        self.msgs.append((topic, msg))

    def close(self):
        pass


def _session(url, **kw):
    cfg = default_config()
    b = dataclasses.replace(cfg.boards[0], port=url, reconnect_s=0.05, **kw)
    cfg = dataclasses.replace(cfg, boards=(b,))
    cap = Capture()
    pipe = Pipeline(cfg, Fanout([cap]))
    s = BoardSession(b, pipe.on_device, pipe.on_event)
    return s, pipe, cap


def _pump(s, until, timeout_s=10.0):
    end = time.monotonic() + timeout_s
    while not until() and time.monotonic() < end:
        s.poll()
        time.sleep(0.002)
    assert until(), "condition not reached in time"


def _decisions(cap):
    return [m for t, m in cap.msgs if t == "/capskin/decisions"]


def _events(cap, kind):
    return [m for t, m in cap.msgs if t == "/capskin/board0/link" and m["event"] == kind]


def test_handshake_params_frames_and_contact():
    c = lambda t: (20.0 + (2.0 if t > 0.5 else 0.0), 20.0, 20.0, 20.0)  # noqa: E731
    with FakeBoard(c) as fb:
        s, pipe, cap = _session(fb.url)
        _pump(s, lambda: len(_decisions(cap)) > 80)
        assert s.hello is not None and s.hello.fw_version == "fake-0.1"
        sent = [m for m in fb.received if isinstance(m, SetParams)]
        assert sent and sent[0].params[int(Param.TOUCH_OFFSET_FF)] == 1000
        d = _decisions(cap)[-1]
        assert d["sensors"]["s0"]["contact"] is True and d["sensors"]["s1"]["contact"] is False
        assert (
            d["sensors"]["s1"]["base"] == pytest.approx(20.0, abs=1e-3) and not d["sensors"]["s1"]["degraded"]
        )
        ts = [m["t"] for m in _decisions(cap)]
        assert all(b > a for a, b in zip(ts, ts[1:], strict=False))
        assert s.status.dropped == 0 and s.status.crc_errors == 0
        s.close()


def test_corrupt_bytes_are_counted_and_skipped():
    with FakeBoard() as fb:
        s, pipe, cap = _session(fb.url)
        _pump(s, lambda: len(_decisions(cap)) > 5)
        good = frame(b"\xa2\x00\x01\x01\x02")
        fb.inject(b"\x05\x11\x22\x33\x44\x00")  # COBS ok, CRC wrong
        fb.inject(good[:-3] + b"\x99\x00")  # damaged CRC
        fb.inject(b"\x01" * 3000 + b"\x00")  # oversize
        fb.inject(frame(b"\xff\xfe"))  # intact frame, not CBOR
        n = len(_decisions(cap))
        _pump(s, lambda: len(_decisions(cap)) > n + 20)
        assert s.status.crc_errors >= 3 and s.status.bad_messages >= 1 and s.state == "live"
        s.close()


def test_unplug_replug_marks_the_gap():
    with FakeBoard() as fb:
        s, pipe, cap = _session(fb.url)
        _pump(s, lambda: len(_decisions(cap)) > 10)
        fb.unplug()
        _pump(s, lambda: s.state == "closed")
        time.sleep(0.3)  # the board keeps sampling: ~30 frames are lost
        fb.replug()
        n = len(_decisions(cap))
        _pump(s, lambda: len(_decisions(cap)) > n + 10)
        assert _events(cap, "disconnected") and len(_events(cap, "connected")) == 2
        # under CPU load the fake board may also skip a frame now and then: those are "sequence" gaps
        gaps = _events(cap, "gap")
        gap = [g for g in gaps if g["detail"] == "reconnect"][0]
        assert gap["lost"] >= 20 and all(g["detail"] in ("reconnect", "sequence") for g in gaps)
        assert s.status.reconnects == 1 and s.status.dropped == sum(g["lost"] for g in gaps)
        s.close()


def test_other_protocol_major_is_refused():
    with FakeBoard(major=2) as fb:
        s, pipe, cap = _session(fb.url)
        _pump(s, lambda: s.state == "failed" or s.status.bad_messages > 0)
        errs = _events(cap, "error")
        assert errs and "protocol major version 2" in errs[0]["detail"]
        assert not _decisions(cap)
        s.close()


def test_missing_channel_is_a_handshake_error():
    with FakeBoard(c_pf=lambda t: (20.0, 20.0), n_channels=2) as fb:
        s, pipe, cap = _session(fb.url)
        _pump(s, lambda: s.state == "failed")
        assert "channel 2 but the board has 2" in _events(cap, "error")[0]["detail"]
        s.close()


def test_stale_joints_pause_the_model_and_degrade_never_clear():
    with FakeBoard() as fb:
        cfg = default_config()
        b = dataclasses.replace(cfg.boards[0], port=fb.url)
        j = dataclasses.replace(cfg.joints, source="udp", names=("j1", "j2"), max_age_s=0.05)
        cfg = dataclasses.replace(cfg, boards=(b,), joints=j)
        cap = Capture()
        ji = JointInput(j.names, j.max_age_s)
        pipe = Pipeline(cfg, Fanout([cap]), ji)
        s = BoardSession(b, pipe.on_device, pipe.on_event)
        fresh_until = time.time() + 0.6
        end = time.monotonic() + 10

        def feed():
            if time.time() < fresh_until:
                ji.push(time.time(), {"j1": 0.0, "j2": 0.0})
            return len(_decisions(cap)) > 100

        while not feed() and time.monotonic() < end:
            s.poll()
            time.sleep(0.002)
        d = _decisions(cap)
        fresh = [m for m in d if not m["joints_stale"]]
        stale = [m for m in d if m["joints_stale"]]
        assert fresh and stale
        assert all(m["sensors"]["s0"]["mode"] in ("still", "moving", "learning") for m in fresh)
        last = stale[-1]["sensors"]["s0"]
        assert last["mode"] == "paused" and last["degraded"] is True
        joints_msgs = [m for t, m in cap.msgs if t == "/capskin/joints"]
        assert joints_msgs and set(joints_msgs[0]["angles_rad"]) == {"j1", "j2"}
        s.close()


def test_loop_url_opens_and_reads_what_is_written():
    from capskin.link.transport import SerialTransport

    t = SerialTransport("loop://")
    t.write(b"abc")
    assert t.read_available() == b"abc"
    assert t.read_available() == b""
    t.close()
    assert isinstance(Sample, type)
