"""The decision record's JSON text written from the arrays (FusedRecords: the text alone, and with
the dict) and the joint record's (JointsJson) is the text json.dumps writes for the dict."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from capskin.pipeline.decisions import FusedRecords, decision_record, fused_sensors
from capskin.pipeline.json_text import JointsJson
from hypothesis import given, settings
from hypothesis import strategies as st

floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, -0.0, 1e-320, 1e300, 68.1234])
unit = st.floats(0.0, 1.0) | st.sampled_from([0.0, -0.0, 1.0])
names = st.text(min_size=1, max_size=6)  # quotes, backslashes, non-ASCII: escaped as json.dumps does


@st.composite
def frames(draw):
    k = draw(st.integers(1, 6))
    col = lambda s: draw(st.lists(s, min_size=k, max_size=k))  # noqa: E731
    d = SimpleNamespace(
        base_pf=np.array(col(floats)),
        proximity=np.array(col(unit)),
        contact=np.array(col(st.booleans())),
        mode=tuple(col(st.sampled_from(["still", "moving", "learning"]))),
        degraded=np.array(col(st.booleans())),
        disagree=np.array(col(st.booleans())),
    )
    flags = np.array(col(st.integers(0, 0xFFFF)), dtype=np.int64) if draw(st.booleans()) else None
    extra = {
        "board": draw(st.none() | names),
        "seq": draw(st.none() | st.integers(0, 0xFFFF)),
        "joints_stale": draw(st.none() | st.booleans()),
    }
    t = draw(st.floats(-1e12, 1e12) | st.integers(0, 10**6))
    return col(names), t, col(floats), d, flags, extra


@settings(max_examples=300, deadline=None)
@given(frames())
def test_the_text_is_json_dumps_of_the_record(frame):
    sensor_names, t, c, d, flags, extra = frame
    if len(set(sensor_names)) < len(sensor_names):
        return  # a record keys sensors by name: names are unique in every config
    record = decision_record(t, fused_sensors(sensor_names, c, d, flags), **extra)
    want = json.dumps(record, separators=(",", ":"), allow_nan=False)
    assert FusedRecords(sensor_names).text(t, c, d, flags, **extra) == want


def test_a_value_json_cannot_write_is_refused_as_json_dumps_does():
    d = SimpleNamespace(
        base_pf=np.array([1.0]),
        proximity=np.array([np.nan]),
        contact=np.array([False]),
        mode=("moving",),
        degraded=np.array([False]),
        disagree=np.array([False]),
    )
    with pytest.raises(ValueError, match="not JSON compliant"):
        json.dumps(decision_record(0.0, fused_sensors(["a"], [1.0], d)), allow_nan=False)
    with pytest.raises(ValueError, match="not JSON compliant"):
        FusedRecords(["a"]).text(0.0, [1.0], d)


@settings(max_examples=300, deadline=None)
@given(frames())
def test_fused_records_give_the_record_and_its_json_dumps_text(frame):
    """The live pipeline's FusedRecords: the dict decision_record(fused_sensors(...)) builds, and
    json.dumps of it as the text (None only where json.dumps refuses the record)."""
    sensor_names, t, c, d, flags, extra = frame
    if len(set(sensor_names)) < len(sensor_names):
        return
    want = decision_record(t, fused_sensors(sensor_names, c, d, flags), **extra)
    msg, text = FusedRecords(sensor_names)(t, c, d, flags, **extra)
    assert msg == want and json.dumps(msg) == json.dumps(want)  # the same keys in the same order
    try:
        want_text = json.dumps(want, separators=(",", ":"), allow_nan=False)
    except ValueError:
        assert text is None
        return
    assert text == want_text


def test_fused_records_leave_what_they_cannot_write_to_the_encoder():
    """Values json.dumps writes otherwise (a numpy float time, a numpy bool) or refuses: no text."""
    d = SimpleNamespace(
        base_pf=np.array([1.0]),
        proximity=np.array([0.5]),
        contact=np.array([False]),
        mode=("moving",),
        degraded=np.array([False]),
        disagree=np.array([False]),
    )
    records = FusedRecords(["a"])
    assert records(0.5, [1.0], d)[1] == json.dumps(records(0.5, [1.0], d)[0], separators=(",", ":"))
    assert records(np.float64(0.5), [1.0], d)[1] is None
    assert records(0.5, [1.0], d, joints_stale=np.True_)[1] is None
    assert records(math.inf, [1.0], d)[1] is None
    d.proximity = np.array([np.nan])
    assert records(0.5, [1.0], d)[1] is None


angles = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(10**20), 10**20) | st.booleans()


@settings(max_examples=300, deadline=None)
@given(st.lists(names, min_size=1, max_size=4, unique=True), st.data())
def test_joints_text_is_json_dumps_of_the_joint_record(joint_names, data):
    t = data.draw(st.floats(allow_nan=True, allow_infinity=True) | st.integers(0, 10**12))
    values = data.draw(st.lists(angles, min_size=len(joint_names), max_size=len(joint_names)))
    record = {"timestamp": t, "angles_rad": dict(zip(joint_names, values, strict=True))}
    text = JointsJson(joint_names)(t, values)
    try:
        want = json.dumps(record, separators=(",", ":"), allow_nan=False)
    except ValueError:
        assert text is None
        return
    assert text is None or text == want
    if all(type(v) is float for v in values) and type(t) in (float, int):
        assert text == want  # what the pipeline passes (floats from JointInput.push): always written


finite = st.floats(-1e6, 1e6) | st.sampled_from([0.0, -0.0, 1e-320, 68.1234])
modes = st.sampled_from(["still", "moving", "learning"])


@st.composite
def blocks(draw):
    """Rows of one replay block; mostly finite (the one-format path), sometimes a value that is not."""
    k, n = draw(st.integers(1, 5)), draw(st.integers(1, 12))
    rare = draw(st.booleans())
    value = (floats if rare else finite, unit if rare else st.floats(0.0, 1.0) | st.just(-0.0))
    ts, cs, ds = [], [], []
    for i in range(n):
        col = lambda s: draw(st.lists(s, min_size=k, max_size=k))  # noqa: E731
        ts.append(draw(st.integers(0, 10**6)) if rare and draw(st.booleans()) else i * 0.01 + draw(finite))
        cs.append(col(value[0]))
        ds.append(
            SimpleNamespace(
                base_pf=np.array(col(value[0])),
                proximity=np.array(col(value[1])),
                contact=np.array(col(st.booleans())),
                mode=tuple(col(modes | st.just("other") if rare else modes)),
                degraded=np.array(col(st.booleans())),
                disagree=np.array(col(st.booleans())),
            )
        )
    return draw(st.lists(names, min_size=k, max_size=k, unique=True)), ts, cs, ds


@settings(max_examples=300, deadline=None)
@given(blocks())
def test_block_text_is_the_rows_text_joined(block):
    """Replay's block of rows: one format over all of them, or `text` row by row; the same text
    (or the same refusal) either way, once the modes are known and before."""
    sensor_names, ts, cs, ds = block
    records = FusedRecords(sensor_names)
    for _ in range(2):  # the first call learns the modes' text (row by row), the second may not need to
        try:
            want = "\n".join(records.text(t, c, d) for t, c, d in zip(ts, cs, ds, strict=True))
        except ValueError:
            with pytest.raises(ValueError):
                records.block_text(ts, cs, ds)
            continue
        assert records.block_text(ts, cs, ds) == want
    plain = all(type(t) is float and math.isfinite(t) for t in ts) and all(
        np.isfinite(c).all() and np.isfinite(d.base_pf).all() and np.isfinite(d.proximity).all()
        for c, d in zip(cs, ds, strict=True)
    )
    if plain and all(m in records._strings for d in ds for m in d.mode):
        assert records._block_values(ts, cs, ds) is not None  # the one-format path was taken
