"""The direction effect (cable and fabric hysteresis): a pose reads differently going up and down."""

from __future__ import annotations

import math

import numpy as np
from capskin.sim.physics import SkinSource, record
from capskin.sim.physics_paths import DirectionState, JointPath, joint_path, sweep
from capskin.sim.physics_world import Drift, PoseBump, two_link_one_joint
from capskin.sim.scenarios_base import paper_world
from hypothesis import given, settings
from hypothesis import strategies as st


def _sweeping(direction_frac: float, lo: float = -0.8, hi: float = 0.8) -> SkinSource:
    keys = sweep(2.0, 62.0, lo, hi, 12.0, 0.0)
    world = [*paper_world(), PoseBump(1, (1.0,), 0.3 * hi, 0.5, 1.2)]
    return SkinSource(
        "dir",
        two_link_one_joint(),
        world,
        [joint_path(keys)],
        noise_pf=0.0,
        tremor_mm=0.0,
        period_s=0.05,
        duration_s=64.0,
        direction_frac=direction_frac,
        drift=Drift(wobble_pf=0.0),  # nothing but the pose and the direction changes the reference
    )


def _up_down_gap(source: SkinSource) -> tuple[np.ndarray, np.ndarray]:
    """Per electrode: the largest |up - down| at one pose over the inner poses (each sweep
    interpolated at the same poses), and the pose swing of the reference."""
    tr = record(source)
    later = tr.t_s > 10.0
    q, ref = tr.angles_rad[later, 0], tr.ref_pf[later]
    dq = np.gradient(q)
    grid = np.linspace(q.min() + 0.2 * np.ptp(q), q.max() - 0.2 * np.ptp(q), 50)
    gap = np.zeros(ref.shape[1])
    for k in range(ref.shape[1]):
        curves = []
        for way in (dq > 1e-6, dq < -1e-6):
            order = np.argsort(q[way])
            curves.append(np.interp(grid, q[way][order], ref[way, k][order]))
        gap[k] = np.abs(curves[0] - curves[1]).max()
    return gap, np.ptp(ref, axis=0)


def test_up_and_down_sweeps_differ_by_the_stated_fraction_of_the_swing() -> None:
    gap, swing = _up_down_gap(_sweeping(0.15))
    assert np.all(gap / swing > 0.12) and np.all(gap / swing < 0.17), gap / swing  # about 15 %


def test_direction_effect_is_off_by_default() -> None:
    src = _sweeping(0.15)
    plain = SkinSource(
        src.name,
        src.arm,
        src.world,
        src.joints,
        noise_pf=0.0,
        period_s=0.05,
        duration_s=64.0,
        drift=src.drift,
    )
    gap, swing = _up_down_gap(plain)
    assert np.all(gap / swing < 0.03)  # only the sampling of a curve within a bin


def test_direction_effect_is_part_of_the_true_reference_not_of_the_hand() -> None:
    src = _sweeping(0.2)
    bare = _sweeping(0.0)
    t = np.arange(0.0, 40.0, 0.05)
    diff = record(src, t).ref_pf - record(bare, t).ref_pf
    assert np.abs(diff).max() > 0.05  # present, in the reference the scorer compares with
    assert np.all(record(src, t).human_pf == 0.0)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-math.pi, math.pi), min_size=2, max_size=8),
    st.floats(0.01, 1.0),
    st.lists(st.floats(0.0, 40.0), min_size=1, max_size=20),
)
def test_direction_state_is_bounded_and_a_pure_function_of_time(
    angles: list[float], relax_rad: float, times: list[float]
) -> None:
    path = JointPath(tuple(5.0 * i for i in range(len(angles))), tuple(angles))
    state = DirectionState(path, relax_rad)
    s = state.at_many(np.array(times))
    assert np.all(np.abs(s) <= 1.0)
    assert [state.at(t) for t in reversed(times)] == list(s[::-1])  # no history: order does not matter
    for i in range(len(angles) - 1):  # after a move the state points the way the joint went
        if abs(angles[i + 1] - angles[i]) > 5 * relax_rad:
            assert state.at(5.0 * (i + 1)) * np.sign(angles[i + 1] - angles[i]) > 1 - 2 * math.exp(-5) - 1e-9
