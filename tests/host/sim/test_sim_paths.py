"""Joint and hand scripts: bounded, continuous, holding outside their keyframes."""

from __future__ import annotations

import math

from capskin.sim.physics_paths import FAR_MM, JointPath, approach_touch, joint_path, sweep
from hypothesis import given
from hypothesis import strategies as st

angle = st.floats(-3.0, 3.0)


@given(st.lists(st.tuples(st.floats(0.0, 100.0), angle), min_size=1, max_size=8), st.floats(-10.0, 120.0))
def test_joint_path_stays_within_its_keyframes(keys: list[tuple[float, float]], t_s: float) -> None:
    path = joint_path(sorted(keys))
    a = path.at(t_s)
    assert min(path.angle_rad) - 1e-12 <= a <= max(path.angle_rad) + 1e-12


@given(st.floats(0.0, 50.0), st.floats(1.0, 20.0))
def test_joint_path_is_continuous(t0_s: float, dt_s: float) -> None:
    path = JointPath((t0_s, t0_s + dt_s), (0.0, 1.0))
    eps = 1e-6
    for t in (t0_s, t0_s + dt_s / 2, t0_s + dt_s):
        assert abs(path.at(t + eps) - path.at(t - eps)) < 1e-4
    assert path.moving(t0_s + dt_s / 2) and not path.moving(t0_s + dt_s + 1)


def test_sweep_reaches_both_limits_and_returns() -> None:
    path = joint_path(sweep(5.0, 65.0, -0.8, 0.8, 12.0, 0.0))
    assert max(path.angle_rad) == 0.8 and min(path.angle_rad) == -0.8
    assert path.at(0.0) == 0.0 and path.at(100.0) == 0.0


def test_approach_touch_timing() -> None:
    hand = approach_touch("link1", 10.0, 9.1, 5.0)
    assert hand.at(9.9) == FAR_MM
    assert 0 < hand.at(19.0) < 2.0
    assert hand.at(19.1) <= 0.0 and hand.at(24.0) <= 0.0
    assert hand.at(24.2) > 0.0
    assert math.isinf(hand.at(30.0))
