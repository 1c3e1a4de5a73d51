"""A reconnected board whose parameters changed gets a new Fusion: its learnt pose model carries
over (it used to restart), unless the change alters the model itself (then fresh, logged)."""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
from capskin.config import JointsConfig, default_config
from capskin.joints.sources import JointInput
from capskin.outputs.base import Fanout
from capskin.pipeline.live import Pipeline
from support.fake_board import FakeBoard
from support.fake_frames import feed_fake_board

T0_NS = 1_000_000_000_000


def _pipe(model=None, sent=None) -> Pipeline:
    cfg = default_config()
    b = cfg.boards[0] if sent is None else dataclasses.replace(cfg.boards[0], params=sent)
    joints = JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    cfg = dataclasses.replace(cfg, boards=(b,), joints=joints, model=dict(model or {}))
    return Pipeline(cfg, Fanout(), JointInput(("j1",), 0.1))


def _board(params: dict, period_s: float = 0.01) -> FakeBoard:
    """The arm sweeps joint 1 back and forth over 1.2 rad every 4 s; nothing touches the skin."""
    fb = FakeBoard(
        c_pf=lambda t: (20.0 + 0.3 * math.sin(0.6 * math.sin(t * math.pi / 2)), 20.0, 20.5, 20.0),
        joints=lambda t: (0.6 * math.sin(t * math.pi / 2),),
        params=params,
        period_s=period_s,
    )
    fb.close()
    return fb


def _connect_and_run(pipe: Pipeline, fb: FakeBoard, seconds: float, t0_ns: int) -> list[dict]:
    out = feed_fake_board(pipe, fb, seconds, t0_ns)
    assert all(d is not None for d in out)
    return out  # type: ignore[return-value]


def test_new_contact_parameters_keep_the_learnt_pose_model(caplog):
    pipe = _pipe()
    first = _connect_and_run(pipe, _board({"debounce": 2}), 8.0, T0_NS)
    assert {d["sensors"]["s0"]["mode"] for d in first[1:10]} == {"learning"}  # frame 0: not moving yet
    before = pipe.boards["board0"].fusion
    learnt = before.bank.state()
    with caplog.at_level(logging.WARNING):
        again = _connect_and_run(pipe, _board({"debounce": 5}), 0.5, T0_NS + 20 * 10**9)  # restarted board
    after = pipe.boards["board0"].fusion
    assert after is not before and after.config.debounce_samples == 5
    assert after.bank.i == learnt["i"] + len(again)  # it went on from the learnt model
    assert pipe.model_store.restored["board0"] == "carried over"
    assert "host fusion restarts" in caplog.text
    # the same poses as at the first start: known now, the pose model is in charge at once
    assert {d["sensors"]["s0"]["mode"] for d in again[1:50]} == {"moving"}


def test_a_change_that_alters_the_model_starts_it_fresh(caplog):
    pipe = _pipe(model={"gamma_s": 0.5}, sent={})  # the hello's period converts gamma_s to samples
    _connect_and_run(pipe, _board({}, period_s=0.01), 8.0, T0_NS)
    with caplog.at_level(logging.WARNING):
        again = _connect_and_run(pipe, _board({}, period_s=0.02), 0.5, T0_NS + 20 * 10**9)
    assert pipe.model_store.restored["board0"] == "fresh"
    assert "pose model restarts" in caplog.text and "model_config.gamma" in caplog.text
    assert again[1]["sensors"]["s0"]["mode"] == "learning"
    assert np.all(pipe.boards["board0"].fusion.bank.fits.n <= len(again))
