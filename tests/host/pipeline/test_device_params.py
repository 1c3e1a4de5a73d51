"""The live Fusion mirrors the board: debounce/hysteresis in force on the board, its sample period
for gamma_s/epsilon_s; the MOVING flag reaches the output."""

from __future__ import annotations

import dataclasses

import pytest
from capskin.config import JointsConfig, default_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage
from capskin.outputs.base import Fanout
from capskin.pipeline.live import Pipeline, device_params
from capskin.protocol import Flag, MsgType, Nack, encode
from hypothesis import given, settings
from hypothesis import strategies as st
from support.fake_board import FakeBoard

T0_NS = 1_000_000_000_000
JUMP_S = 3.0


def _pipe(sent=None, model=None):
    cfg = default_config()
    b = cfg.boards[0] if sent is None else dataclasses.replace(cfg.boards[0], params=sent)
    joints = JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    cfg = dataclasses.replace(cfg, boards=(b,), joints=joints, model=dict(model or {}))
    return Pipeline(cfg, Fanout(), JointInput(("j1",), 0.1))


def _board(hello_params, period_s=0.01):
    """A fake board's frames (no sockets): the arm sweeps, s0 gets 2 pF more at JUMP_S (touch 1 pF)."""
    fb = FakeBoard(
        c_pf=lambda t: (22.0 if t >= JUMP_S else 20.0, 20.0, 20.0, 20.0),
        joints=lambda t: (0.4 * t,),
        params=hello_params,
        period_s=period_s,
    )
    fb.close()
    return fb


def _samples_to_contact(hello_debounce: int) -> int:
    fb = _board({"debounce": hello_debounce})
    pipe = _pipe()
    pipe.on_device(DeviceMessage("board0", b"", fb.hello(), T0_NS))
    for k in range(int((JUMP_S + 1.0) / fb.period_s)):
        t = k * fb.period_s
        fb.seq = k
        s = fb.sample(t)
        d = pipe.on_device(DeviceMessage("board0", encode(s), s, T0_NS + int(t * 1e9)))
        assert d is not None
        s0 = d["sensors"]["s0"]
        if s0["contact"]:
            assert s0["mode"] != "still"  # the host decided (the arm moves), not the device's flag
            return k - round(JUMP_S / fb.period_s) + 1
    raise AssertionError("no contact")


@pytest.mark.parametrize("debounce", [2, 5])
def test_host_contact_needs_the_boards_debounce_while_moving(debounce):
    # the fake device flags contact at once; the host, deciding while the arm moves, waits as the board would
    assert _samples_to_contact(debounce) == debounce


def test_sent_params_are_in_force_unless_the_board_refuses_them():
    fb = _board({"debounce": 5, "hysteresis_ff": 200})
    pipe = _pipe(sent={"debounce": 4})
    pipe.on_device(DeviceMessage("board0", b"", fb.hello(), T0_NS))
    fusion = pipe.boards["board0"].fusion
    assert fusion is not None
    assert (fusion.config.debounce_samples, fusion.config.hysteresis_pf_used) == (4, pytest.approx(0.2))
    nack = Nack(seq=0, cmd=int(MsgType.SET_PARAMS), code=4)
    pipe.on_device(DeviceMessage("board0", encode(nack), nack, T0_NS + 10**7))
    fusion = pipe.boards["board0"].fusion
    assert fusion is not None and fusion.config.debounce_samples == 5  # the hello's value stands


@settings(max_examples=25, deadline=None)
@given(period_us=st.integers(1000, 100_000), gamma_s=st.floats(0.05, 20.0), epsilon_s=st.floats(0.01, 5.0))
def test_gamma_s_and_epsilon_s_use_the_boards_period(period_us, gamma_s, epsilon_s):
    fb = _board({}, period_s=period_us * 1e-6)
    pipe = _pipe(sent={}, model={"gamma_s": gamma_s, "epsilon_s": epsilon_s})
    hello = fb.hello()
    pipe.on_device(DeviceMessage("board0", b"", hello, T0_NS))  # raised before: no period_s
    bank = pipe.boards["board0"].fusion.bank
    period_s = hello.period_us * 1e-6
    assert bank.config.gamma == max(1, round(gamma_s / period_s))
    assert bank.config.epsilon == max(1, round(epsilon_s / period_s))


def test_device_params_by_name_skips_unknown_keys():
    fb = _board({"debounce": 7, "n": 50})
    hello = dataclasses.replace(fb.hello(), params={**fb.hello().params, 99: 1})
    got = device_params(hello, {"n": 80})
    assert got == {"debounce": 7, "n": 80, "period_us": hello.period_us}


def test_moving_flag_is_device_moving_in_the_output():
    fb = _board({})
    for joints in (True, False):
        pipe = _pipe() if joints else Pipeline(default_config(), Fanout())
        pipe.on_device(DeviceMessage("board0", b"", fb.hello(), T0_NS))
        for k, extra in enumerate((0, int(Flag.MOVING), 0)):
            fb.seq = k
            s = fb.sample(k * fb.period_s)
            s = dataclasses.replace(s, flags=tuple(f | extra for f in s.flags[:1]) + s.flags[1:])
            d = pipe.on_device(DeviceMessage("board0", encode(s), s, T0_NS + k * 10**7))
            assert d is not None
            assert d["sensors"]["s0"]["device_moving"] is bool(extra)
            assert d["sensors"]["s1"]["device_moving"] is False


def test_host_thresholds_are_the_boards():
    fb = _board({"max_offset_ff": 400, "touch_offset_ff": 800})
    pipe = _pipe(sent={})
    pipe.on_device(DeviceMessage("board0", b"", fb.hello(), T0_NS))
    fusion = pipe.boards["board0"].fusion
    assert fusion is not None
    assert (fusion.config.max_offset_pf, fusion.config.touch_offset_pf) == (
        pytest.approx(0.4),
        pytest.approx(0.8),
    )
