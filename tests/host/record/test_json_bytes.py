"""The recorder's JSON (one cached encoder) is byte for byte what json.dumps with the same options
writes, and refuses what it refuses (NaN, infinities)."""

from __future__ import annotations

import json

import pytest
from capskin.record.mcap_writer import _JSON
from hypothesis import given, settings
from hypothesis import strategies as st

scalars = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8)
messages = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.text(max_size=8), messages, max_size=6))
def test_recorder_json_equals_json_dumps(obj):
    try:
        want = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    except ValueError:
        with pytest.raises(ValueError):
            _JSON.encode(obj)
        return
    assert _JSON.encode(obj) == want
