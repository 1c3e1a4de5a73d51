"""FusedJson writes the decision record's JSON text without building it: the same text as json.dumps."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from capskin.pipeline.decisions import FusedJson, decision_record, fused_sensors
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
    assert FusedJson(sensor_names)(t, c, d, flags, **extra) == want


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
        FusedJson(["a"])(0.0, [1.0], d)
