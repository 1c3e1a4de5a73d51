"""BoardPolicy: one host policy for the daemon, replay and the scorer.

Flags to DeviceResult per bit, the settle time from the board's window (the firmware tracker's own
n * k), the motion and recalibrate requests against simple oracles, and the live Pipeline and the
OfflinePipeline building their Fusion from the same parameters to the same configuration.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from capskin.config import JointsConfig, default_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage
from capskin.model.config import configs_from_mapping
from capskin.model.contact import ProximityDebouncer
from capskin.outputs.base import Fanout
from capskin.paths import import_firmware_module
from capskin.pipeline.live import Pipeline
from capskin.pipeline.offline import OfflinePipeline
from capskin.pipeline.policy import (
    RECAL_MIN_INTERVAL_S,
    BoardPolicy,
    device_answer,
    device_result,
    window_settle_s,
)
from capskin.protocol import Flag, MotionMode, Param, encode
from hypothesis import given, settings
from hypothesis import strategies as st
from support.session_rig import hello

K = 4


@given(flags=st.lists(st.integers(0, 0xFFFF), min_size=K, max_size=K))
def test_device_result_reads_each_flag_bit(flags):
    base = np.arange(K, dtype=float) + 20.0
    prox = np.linspace(0, 1, K)
    d = device_result(np.array(flags), base, prox)
    for i, f in enumerate(flags):
        assert bool(d.contact[i]) == bool(f & Flag.CONTACT)
        hardware = Flag.ERR_WD | Flag.ERR_AW | Flag.STALE | Flag.SATURATED
        assert bool(d.degraded[i]) == bool(f & hardware)
        assert bool(d.ref_degraded[i]) == bool(f & Flag.DEGRADED)
        if f & Flag.BASE_VALID:
            assert d.base_pf[i] == base[i]
        else:
            assert math.isnan(d.base_pf[i])  # no valid reference: none, never a stale number
    assert np.array_equal(d.proximity, prox)


@given(
    frames=st.lists(
        st.tuples(
            st.lists(st.integers(0, 0xFFFF), min_size=K, max_size=K),
            st.lists(
                st.one_of(st.floats(0, 100), st.just(math.nan), st.just(math.inf)), min_size=K, max_size=K
            ),
            st.lists(st.floats(0, 1), min_size=K, max_size=K),
        ),
        min_size=1,
        max_size=8,
    )
)
def test_the_device_answer_never_trusts_an_untrusted_sensor(frames):
    debounce = ProximityDebouncer(K, 2)
    untrusted = Flag.DEGRADED | Flag.ERR_WD | Flag.STALE | Flag.SATURATED
    for flags, c, prox in frames:
        base = np.full(K, 20.0)
        a = device_answer(np.array(flags), np.array(c), base, np.array(prox), debounce)
        for i, f in enumerate(flags):
            want = bool(f & Flag.BASE_VALID) and not f & untrusted and math.isfinite(c[i])
            assert bool(a.trusted[i]) == want
            assert bool(a.contact[i]) == bool(f & Flag.CONTACT)
            assert 0.0 <= a.proximity[i] <= 1.0
            if a.contact[i]:
                assert a.proximity[i] == 1.0  # contact is the nearest there is


@settings(max_examples=50, deadline=None)
@given(
    n=st.integers(2, 1000),
    window_step_us=st.integers(1000, 10_000_000),
    period_us=st.integers(1000, 200_000),
)
def test_settle_is_the_firmware_windows_refill_time(n, window_step_us, period_us):
    ss = import_firmware_module("standstill")
    tracker = ss.Channel(n=n, window_step_us=window_step_us, period_us=period_us)
    period_s = period_us * 1e-6
    params = {"n": n, "window_step_us": window_step_us, "period_us": period_us}
    assert window_settle_s(params, period_s) == tracker.n * tracker.wstep * period_s + 0.5


def _decisions(recalibrate, moving=False):
    return dataclasses.make_dataclass("D", ["moving", "recalibrate"])(moving, np.asarray(recalibrate))


@given(
    steps=st.lists(
        st.tuples(st.floats(0.0, 0.7), st.lists(st.booleans(), min_size=K, max_size=K)),
        min_size=1,
        max_size=60,
    )
)
def test_recalibrate_at_most_once_per_interval_per_sensor(steps):
    policy = BoardPolicy(K, 1, None, None, window_settle=False)
    last = [-math.inf] * K  # oracle: when each sensor was last asked
    t = 0.0
    for dt, ask in steps:
        t += dt
        req = policy.requests(t, _decisions(ask), joints_known=True)
        want = tuple(i for i in range(K) if ask[i] and t - last[i] >= RECAL_MIN_INTERVAL_S)
        assert req.recalibrate == want
        for i in want:
            last[i] = t


def test_motion_is_told_on_change_only_and_again_after_a_new_hello():
    p = BoardPolicy(K, 1, None, None, window_settle=False)
    none = [False] * K
    assert p.requests(0.0, None, joints_known=False).motion is None  # the board starts unknown
    assert p.requests(0.0, _decisions(none, moving=True), joints_known=True).motion == MotionMode.MOVING
    assert p.requests(0.1, _decisions(none, moving=True), joints_known=True).motion == MotionMode.MOVING
    p.motion_told(MotionMode.MOVING)  # sent: not asked again until it changes
    assert p.requests(0.2, _decisions(none, moving=True), joints_known=True).motion is None
    assert p.requests(0.3, _decisions(none), joints_known=False).motion == MotionMode.UNKNOWN
    assert p.requests(0.4, None, joints_known=False).motion == MotionMode.UNKNOWN
    p.link_restarted()
    assert p.requests(0.5, _decisions(none, moving=True), joints_known=True).motion == MotionMode.MOVING


@settings(max_examples=15, deadline=None)
@given(
    n=st.integers(2, 400),
    window_step_us=st.integers(1000, 1_000_000),
    period_us=st.sampled_from([5000, 10_000, 20_000, 150_000]),
    settle_from_config=st.booleans(),
)
def test_live_and_offline_set_up_the_same_fusion(n, window_step_us, period_us, settle_from_config):
    """The daemon (a board whose hello reports its parameters) and CSV replay / the scorer (the
    firmware tracker in process with the same parameters) get the same FusionConfig."""
    params = {"n": n, "window_step_us": window_step_us, "debounce": 3, "hysteresis_ff": 200}
    cfg = default_config()
    cfg = dataclasses.replace(cfg, joints=JointsConfig(source="udp", names=("j1",), max_age_s=0.1))
    cfg = dataclasses.replace(cfg, boards=(dataclasses.replace(cfg.boards[0], params={}),))  # the hello's
    if settle_from_config:
        cfg = dataclasses.replace(cfg, model={**cfg.model, "settle_s": 2.25})
    ss = import_firmware_module("standstill")
    board_params = ss.Channel(period_us=period_us, **params).params()
    h = hello(period_us=period_us, params={int(Param[k.upper()]): v for k, v in board_params.items()})
    board = cfg.boards[0].name
    pipe = Pipeline(cfg, Fanout(), JointInput(("j1",), 0.1))
    pipe.on_device(DeviceMessage(board, encode(h), h, 1_000_000_000))
    live = pipe.boards[board].fusion
    assert live is not None
    model, fusion = configs_from_mapping(cfg.model)
    offline = OfflinePipeline(
        ["a", "b", "c", "d"],
        ["j1"],
        period_us * 1e-6,
        model=model,
        fusion=fusion,
        window_settle=not settle_from_config,
        standstill_params=params,
    )
    assert live.config == offline.fusion.config
    if settle_from_config:
        assert live.config.settle_s == 2.25
    else:
        assert live.config.settle_s == window_settle_s({**params, "period_us": period_us}, period_us * 1e-6)
