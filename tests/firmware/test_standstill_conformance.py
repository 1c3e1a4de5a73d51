"""The firmware's standstill tracker through the estimators' conformance suite, on CPython and on
real MicroPython: bad samples (STALE, saturated counts) neither raise nor read clear and hold the
answer, two trackers fed alike agree, and both interpreters give the same outputs.

A Channel has no reset (a board that restarts builds new ones), so the suite's reset check is not
run for it. The runtime gets the whole run at once (one interpreter call), so the adapter replays
its outputs to the suite's per-frame checks.
"""

from __future__ import annotations

import json

import numpy as np
from capskin.paths import import_firmware_module
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.estimator_checks import (
    Frame,
    Verdict,
    check_bounded,
    check_never_clear_while_unsure,
    make_frames,
)

ss = import_firmware_module("standstill")
K, L = 2, 1
FAULTS = ss.STALE | ss.ERR_WD | ss.ERR_AW | ss.SATURATED
NOT_CLEAR = ss.CONTACT | ss.PROXIMITY | ss.DEGRADED | FAULTS
HELD = ss.CONTACT | ss.PROXIMITY | ss.BASE_VALID
PARAMS = {"n": 20, "absorb": 10, "window_step_us": 10000, "period_us": 10000}

RUN = """
import json, standstill
inputs = json.loads(%r)
params = json.loads(%r)
out = []
for copy in range(2):
    chans = [standstill.Channel(**params) for _ in range(len(inputs[0][1]))]
    rows = []
    for moving, samples in inputs:
        row = []
        for ch, (raw, in_flags) in zip(chans, samples):
            ch.set_moving(moving)
            base, prox, flags = ch.update(raw, in_flags)
            row.append([base, prox, flags])
        rows.append(row)
    out.append(rows)
print(json.dumps(out))
"""


def to_samples(frames: list[Frame]) -> list[tuple[bool, list[tuple[int, int]]]]:
    """Frames as a chip gives them: a count per channel, STALE for a conversion that is not a number,
    full-scale or zero counts for a capacitance beyond the range either side; motion from the angles."""
    ch = ss.Channel(**PARAMS)
    out, moving, last_q = [], False, None
    last_raw = [int(ch.count(20.0))] * K
    for f in frames:
        q = f.angles_rad
        if np.all(np.isfinite(q)):
            moving = last_q is not None and bool(np.any(np.abs(q - last_q) > 1e-6))
            last_q = q
        row = []
        for i, c in enumerate(f.c_pf.tolist()):
            if c != c:
                row.append((last_raw[i], ss.STALE))
            elif c > 1e4:
                row.append((0, 0))
            elif c < -1e4 or not np.isfinite(c):
                row.append((ss.FULL_SCALE, 0))
            else:
                last_raw[i] = int(ch.count(c))
                row.append((last_raw[i], 0))
        out.append((moving, row))
    return out


def cpython_run(inputs) -> list[list[list[int]]]:
    chans = [ss.Channel(**PARAMS) for _ in range(K)]
    rows = []
    for moving, samples in inputs:
        row = []
        for ch, (raw, in_flags) in zip(chans, samples, strict=True):
            ch.set_moving(moving)
            row.append(list(ch.update(raw, in_flags)))
        rows.append(row)
    return rows


class Replayed:
    """The suite's per-frame view of a run the runtime already made."""

    name = "firmware standstill.Channel"
    learns = True

    def __init__(self, inputs, rows) -> None:
        self.inputs, self.rows, self.i = inputs, rows, 0

    def update(self, frame: Frame) -> Verdict:
        row = np.array(self.rows[self.i], dtype=np.int64)
        self.i += 1
        base, prox, flags = row[:, 0], row[:, 1], row[:, 2]
        clear = ((flags & ss.BASE_VALID) != 0) & ((flags & NOT_CLEAR) == 0)
        values = {"base": base, "prox": prox, "flags": flags}
        return Verdict(
            clear, values, {"prox": (prox, 0, ss.PROX_SCALE)}, held=np.stack([flags & HELD, base], 1)
        )

    def reset(self) -> None:
        raise NotImplementedError("a Channel has no reset: a restarted board builds new ones")

    def invalid(self, frame: Frame) -> np.ndarray:
        samples = self.inputs[self.i - 1][1]  # the frame the last update replayed
        return np.array([raw <= 0 or raw >= ss.FULL_SCALE or bool(fl & FAULTS) for raw, fl in samples])


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**20), bad_rate=st.sampled_from([0.02, 0.2]))
def test_standstill_tracker_conforms_on_both_interpreters(runtime, seed, bad_rate):
    frames = make_frames(seed, 600, K, L, bad_rate)
    inputs = to_samples(frames)
    first, second = json.loads(runtime.run(RUN % (json.dumps(inputs), json.dumps(PARAMS)), timeout=300).text)
    assert first == second  # deterministic
    assert first == cpython_run(inputs)  # the same code gives the same answers on both interpreters
    check_bounded(Replayed(inputs, first), frames)
    check_never_clear_while_unsure(Replayed(inputs, first), frames)
    if bad_rate < 0.1:  # not vacuous: the tracker gets sure (at 20% bad samples it may never be)
        flags = np.array(first)[:, :, 2]
        assert np.any(((flags & ss.BASE_VALID) != 0) & ((flags & NOT_CLEAR) == 0)), "never clear"
