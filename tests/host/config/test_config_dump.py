"""dumps_config: the configuration a run used, written so that loads_config reads it back unchanged."""

from __future__ import annotations

import dataclasses

from capskin.config import EXAMPLE_TOML, JointMap, SensorConfig, dumps_config, loads_config
from hypothesis import given, settings
from hypothesis import strategies as st

NAMES = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,10}", fullmatch=True)


def _same(a, b) -> bool:
    return dataclasses.replace(a, source="x") == dataclasses.replace(b, source="x")


def test_example_round_trips():
    cfg = loads_config(EXAMPLE_TOML)
    assert _same(loads_config(dumps_config(cfg)), cfg)


@settings(max_examples=40, deadline=None)
@given(
    names=st.lists(NAMES, min_size=1, max_size=4, unique=True),
    joints=st.lists(NAMES, min_size=1, max_size=3, unique=True),
    port=st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=20),
    scale=st.floats(-1e5, 1e5, allow_nan=False),
    max_age=st.floats(0.001, 60.0),
    settle=st.floats(0.0, 100.0),
)
def test_any_valid_config_round_trips(names, joints, port, scale, max_age, settle):
    base = loads_config(EXAMPLE_TOML)
    sensors = tuple(SensorConfig(n, i, l_nh=10000 + i) for i, n in enumerate(names))
    board = dataclasses.replace(base.boards[0], port=port, sensors=sensors, params={"n": 50})
    j = dataclasses.replace(
        base.joints,
        source="sim",
        names=tuple(joints),
        max_age_s=max_age,
        mapping=(JointMap(joints[0], "src field", scale, 0.25),),
    )
    cfg = dataclasses.replace(base, boards=(board,), joints=j, model={"settle_s": settle})
    back = loads_config(dumps_config(cfg))
    assert _same(back, cfg)
