"""The model's outputs act on the device: set_motion_mode on change, recalibrate rate-limited,
DEGRADED passed as ref_degraded (not as a hardware fault)."""

from __future__ import annotations

import dataclasses
import time

from capskin.config import JointsConfig, default_config
from capskin.joints.sources import JointInput
from capskin.link.session import BoardSession, DeviceMessage
from capskin.outputs.base import Fanout
from capskin.pipeline.live import RECAL_MIN_INTERVAL_S, Pipeline
from capskin.protocol import Flag, MotionMode, Recalibrate, SetMotionMode, encode
from support.fake_board import FakeBoard


def _angle(t: float) -> float:
    """Sweep -0.8..0.8 rad and back for 12 s (0.4 rad/s), then stand still at 0."""
    if t >= 12.0:
        return 0.0
    x = (t % 8.0) / 8.0
    return -0.8 + 3.2 * x if x < 0.5 else 2.4 - 3.2 * x


def _cfg():
    cfg = default_config()
    joints = JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    return dataclasses.replace(cfg, joints=joints)


class Commands:
    def __init__(self):
        self.sent: list[tuple[float, str, dict]] = []
        self.t = 0.0

    def __call__(self, board, cls, name, **fields):
        assert board == "board0"
        self.sent.append((self.t, name, fields))
        return len(self.sent)


def _run(seconds: float, flags_of=lambda t: 0):
    fb = FakeBoard(joints=lambda t: (_angle(t),))
    fb.close()  # only its frame generator is used here: no sockets, simulated arrival times
    cfg = _cfg()
    cmds = Commands()
    pipe = Pipeline(cfg, Fanout(), JointInput(("j1",), 0.1), command=cmds)
    t0_ns = 1_000_000_000_000
    pipe.on_device(DeviceMessage("board0", b"", fb.hello(), t0_ns))
    out = []
    for k in range(int(seconds / fb.period_s)):
        t = k * fb.period_s
        fb.seq = k
        s = fb.sample(t)
        extra = flags_of(t)
        if extra:
            s = dataclasses.replace(s, flags=tuple(f | extra for f in s.flags))
        cmds.t = t
        out.append(pipe.on_device(DeviceMessage("board0", encode(s), s, t0_ns + int(t * 1e9))))
    return pipe, cmds, out


def test_motion_mode_follows_the_arm_and_recalibrate_is_rate_limited():
    pipe, cmds, out = _run(35.0)  # the device window refills for 15 s after the stop (n * k samples)
    modes = [(t, f["mode"]) for t, n, f in cmds.sent if n == "set_motion_mode"]
    still, moving = int(MotionMode.STILL), int(MotionMode.MOVING)
    assert [m for _, m in modes] == [still, moving, still]  # told at the first frame, then on change only
    assert modes[1][0] < 0.5 and 11.9 < modes[2][0] < 14.0  # the arm stops at 12 s (plus the hold)
    recal = [(t, f["ch"]) for t, n, f in cmds.sent if n == "recalibrate"]
    # the fake device's reference never changes, so after the stop the model keeps asking for it
    assert recal and all(t > 12.0 for t, _ in recal)
    assert {ch for _, ch in recal} == {0, 1, 2, 3}
    for ch in range(4):
        times = [t for t, c in recal if c == ch]
        assert all(b - a >= RECAL_MIN_INTERVAL_S - 1e-9 for a, b in zip(times, times[1:], strict=False))
        assert len(times) <= (20.0 - 12.0) / RECAL_MIN_INTERVAL_S + 1
    assert pipe.commands_sent["recalibrate"] == len(recal)


def test_stale_joints_tell_the_device_motion_is_unknown():
    pipe, cmds, _ = _run(3.0)
    n_before = len(cmds.sent)
    fb = FakeBoard()
    fb.close()
    s = fb.sample(10.0)  # no joints in this frame, 7 s after the last: stale
    pipe.on_device(DeviceMessage("board0", encode(s), s, 1_000_000_000_000 + 10 * 10**9))
    assert cmds.sent[n_before:] == [(cmds.t, "set_motion_mode", {"mode": int(MotionMode.UNKNOWN)})]


def test_device_degraded_is_a_stuck_reference_not_a_broken_sample():
    """DEGRADED while the arm moves (the pose model in charge where trusted) must not mark every
    sensor degraded, but ERR_WD (a hardware fault) must, and a stuck reference never reads clear."""
    pipe, _, out = _run(12.0, flags_of=lambda t: int(Flag.DEGRADED) if t > 6.0 else 0)
    late = [m for m in out[-200:] if m is not None]
    for m in late:
        for s in m["sensors"].values():
            assert s["mode"] == "moving" or s["degraded"]  # where the device would be in charge: degraded
    assert any(not s["degraded"] for m in late for s in m["sensors"].values())
    _, _, out = _run(12.0, flags_of=lambda t: int(Flag.ERR_WD) if t > 6.0 else 0)
    assert all(s["degraded"] for m in out[-200:] for s in m["sensors"].values())


def test_the_fake_board_receives_the_commands_over_the_link():
    with FakeBoard(joints=lambda t: (0.3 * t,)) as fb:
        cfg = _cfg()
        b = dataclasses.replace(cfg.boards[0], port=fb.url, reconnect_s=0.05)
        cfg = dataclasses.replace(cfg, boards=(b,))
        sessions: dict[str, BoardSession] = {}
        pipe = Pipeline(
            cfg,
            Fanout(),
            JointInput(("j1",), 0.1),
            command=lambda n, c, nm, **f: sessions[n].send(c, nm, **f),
        )
        s = BoardSession(b, pipe.on_device, pipe.on_event)
        sessions["board0"] = s
        end = time.monotonic() + 20
        moving = int(MotionMode.MOVING)
        while time.monotonic() < end and not any(
            isinstance(m, SetMotionMode) and m.mode == moving for m in fb.received
        ):
            s.poll()
            time.sleep(0.002)
        s.close()
    got = [m.mode for m in fb.received if isinstance(m, SetMotionMode)]
    assert got[-1] == int(MotionMode.MOVING) and len(got) <= 2  # (still at the first frame,) moving
    assert not [m for m in fb.received if isinstance(m, Recalibrate)]  # moving: nothing to recalibrate


def test_an_absorb_reference_update_reaches_fusion_as_justified_on_the_next_sample(monkeypatch):
    """reference_update reason absorb/recalibrate -> DeviceResult.justified for that channel's sensor,
    once, on the next sample; reason moved (or none, a minor-0 device) is not justified."""
    from capskin.model.fusion import Fusion
    from capskin.protocol import ReferenceUpdate, RefReason

    seen: list[list[bool]] = []
    step = Fusion.step

    def spy(self, t_s, c_pf, angles_rad, device=None):
        seen.append([bool(x) for x in device.justified])
        return step(self, t_s, c_pf, angles_rad, device)

    monkeypatch.setattr(Fusion, "step", spy)
    fb = FakeBoard(joints=lambda t: (0.0,))
    fb.close()
    pipe = Pipeline(_cfg(), Fanout(), JointInput(("j1",), 0.1), command=Commands())
    t0_ns = 1_000_000_000_000
    pipe.on_device(DeviceMessage("board0", b"", fb.hello(), t0_ns))

    def sample(k: int) -> None:
        fb.seq = k
        s = fb.sample(k * fb.period_s)
        pipe.on_device(DeviceMessage("board0", encode(s), s, t0_ns + int(k * fb.period_s * 1e9)))

    def update(ch: int, reason: int | None) -> None:
        ru = ReferenceUpdate(ch, 12_500_000, 12_400_000, 100, 10_000, reason)
        pipe.on_device(DeviceMessage("board0", encode(ru), ru, t0_ns))

    sample(0)
    update(2, int(RefReason.ABSORB))
    sample(1)
    sample(2)
    update(1, int(RefReason.MOVED))
    update(3, None)
    sample(3)
    update(0, int(RefReason.RECALIBRATE))
    sample(4)
    assert seen == [
        [False] * 4,
        [False, False, True, False],
        [False] * 4,
        [False] * 4,
        [True, False, False, False],
    ]
