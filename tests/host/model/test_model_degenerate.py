"""Degenerate and bad input: clear errors for wrong shapes/config, clear states (never NaN) for bad data."""

from __future__ import annotations

import numpy as np
import pytest
from capskin.model import FusionConfig, ModelConfig, PoseModelBank, configs_from_mapping
from capskin.model.fusion import MODE_LEARNING, Fusion
from hypothesis import given, settings
from hypothesis import strategies as st

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")  # bad input: no numpy overflow noise either

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e300, 1e300),
    st.sampled_from([0.0, 68.0, 1e4, -1e4, 1e5]),
)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.lists(values, min_size=3, max_size=3), st.lists(values, min_size=2, max_size=2)),
        max_size=60,
    ),
    st.sampled_from(["constant", "raw"]),
)
def test_any_values_give_finite_outputs_and_clear_states(frames, angle_mode):
    fusion = Fusion(3, 2, ModelConfig(min_samples=2, gamma=3, epsilon=2))
    for i, (c, q) in enumerate(frames):
        q = [0.3, 0.3] if angle_mode == "constant" else q
        d = fusion.step(0.01 * i, c, q)
        assert np.all(np.isfinite(d.base_pf)) and np.all(np.isfinite(d.model.ref_pf))
        assert np.all((d.proximity >= 0) & (d.proximity <= 1))
        bad = ~np.isfinite(np.asarray(c)) | (np.abs(np.nan_to_num(np.asarray(c), nan=0, posinf=1e9)) > 1e4)
        if not np.all(np.isfinite(q)):
            bad[:] = True
        assert np.all(d.degraded[bad]), "an unusable sample must be marked degraded"
        assert not np.any(d.all_clear[bad])
        for m, ok in zip(d.mode, d.base_valid, strict=True):
            assert (m == MODE_LEARNING) != bool(ok)


def test_constant_angles_and_a_joint_that_never_moves():
    bank = PoseModelBank(2, 3, ModelConfig())
    for i in range(500):
        q = np.array([0.5, np.sin(0.02 * i), -1.0])  # joints 1 and 3 never move
        step = bank.update([68 + 0.3 * q[1], 70.0], q)
    assert np.all(np.isfinite(bank.active_coefficients()))
    assert step.ok.all()
    moved = bank.update([68.0, 70.0], [2.5, 0.0, -1.0])  # joint 1 leaves the only pose it was seen at
    assert not moved.seen.any() and not moved.ok.any()
    assert np.all(np.isfinite(moved.ref_pf)) and np.all(np.abs(moved.ref_pf - [68, 70]) < 5)


def test_repeated_poses_do_not_break_the_fit():
    bank = PoseModelBank(1, 1, ModelConfig(degree=4))
    for i in range(2000):
        q = [(-1.0, 1.0)[i % 2]]  # only two poses: a degree-4 fit is underdetermined
        step = bank.update([68 + 0.5 * q[0]], q)
    assert np.all(np.isfinite(bank.active_coefficients()))
    assert abs(step.ref_pf[0] - 68.5) < 1e-3
    assert np.max(np.abs(bank.active_coefficients())) < 100  # ridge keeps the null space at zero


def test_short_candidate_cannot_extrapolate_absurdly():
    bank = PoseModelBank(1, 1, ModelConfig())
    for i in range(40):
        q = [0.01 * i]  # a short stretch
        bank.update([68 + 3.0 * q[0] + 0.5 * (i % 2)], q)
    far = bank.update([68.0], [-3.0])
    assert abs(far.ref_pf[0] - 68) < 20 and not far.seen[0]


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"beta_pf": 0}, "beta_pf"),
        ({"gamma": 0}, "gamma"),
        ({"epsilon": 0}, "epsilon"),
        ({"degree": -1}, "degree"),
        ({"ridge": float("nan")}, "ridge"),
        ({"coverage_bins": 0}, "coverage_bins"),
    ],
)
def test_bad_model_config_names_the_field(kw, needle):
    with pytest.raises(ValueError, match=needle):
        ModelConfig(**kw)


def test_bad_fusion_config_and_mapping_name_the_field():
    with pytest.raises(ValueError, match="touch_offset_pf"):
        FusionConfig(touch_offset_pf=-1)
    with pytest.raises(ValueError, match="model.nonsense"):
        configs_from_mapping({"nonsense": 1.0})
    with pytest.raises(ValueError, match="model.gamma"):
        configs_from_mapping({"gamma": 2.5})
    model, fusion = configs_from_mapping({"gamma": 20, "beta_pf": 0.3, "settle_s": 2})
    assert model.gamma == 20 and model.beta_pf == 0.3 and fusion.settle_s == 2.0


def test_wrong_shapes_and_masks_are_named():
    bank = PoseModelBank(2, 2)
    with pytest.raises(ValueError, match="c_pf"):
        bank.update([1.0, 2.0, 3.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="angles_rad"):
        bank.update([1.0, 2.0], [0.0])
    with pytest.raises(ValueError, match="sensor_links"):
        PoseModelBank(2, 2, sensor_links=[1, 3])
    with pytest.raises(ValueError, match="joint_range_rad"):
        PoseModelBank(2, 2, joint_range_rad=[[0, 1], [1, 0]])
    with pytest.raises(ValueError, match="velocity_terms needs t_s"):
        PoseModelBank(1, 1, ModelConfig(velocity_terms=True)).update([1.0], [0.0])


def test_absurd_joint_angles_read_as_fast_without_overflow_warnings():
    from capskin.model.fusion import MotionDetector

    det = MotionDetector(FusionConfig())
    det.update(0.0, np.array([1.5e308]))
    assert det.update(0.01, np.array([-1.5e308]))  # the difference overflows to inf: fast, so moving
