"""The incremental fits equal a batch ridge least-squares oracle over the same window.

Tolerance: coefficients agree to 1e-6 of the oracle's largest coefficient (plus 1e-9 absolute), and
predictions to 1e-7 pF; the oracle solves the augmented system with numpy's lstsq (SVD), an
independent route from the bank's recursive updates and periodic exact re-solves.
"""

from __future__ import annotations

import math

import numpy as np
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.basis import exponents, legendre_table
from hypothesis import given, settings
from hypothesis import strategies as st

NO_TRIGGER = dict(beta_pf=1e9, rise_band_pf=0.0)  # the window is then simply every valid sample


def ridge_oracle(rows: np.ndarray, y: np.ndarray, ridge: float) -> np.ndarray:
    p = rows.shape[1]
    a = np.vstack([rows, math.sqrt(ridge) * np.eye(p)])
    return np.linalg.lstsq(a, np.concatenate([y, np.zeros(p)]), rcond=None)[0]


def feature_rows(bank: PoseModelBank, angles: np.ndarray, t_s: np.ndarray | None = None) -> np.ndarray:
    b = bank.basis
    rows = []
    for j, q in enumerate(angles):
        v = None
        if b.velocity_terms:
            v = np.zeros(b.n_joints) if j == 0 else (q - angles[j - 1]) / (t_s[j] - t_s[j - 1])
        rows.append(b.features(b.fit_u(q), v))  # in the final fit range's basis
    return np.array(rows)


def assert_matches_oracle(bank, angles, c, valid, t_s=None):
    rows = feature_rows(bank, angles, t_s)
    theta = bank.active_coefficients()
    for k in range(bank.n_sensors):
        sel = valid[:, k]
        y = c[sel, k] - bank.c0_pf[k]
        want = ridge_oracle(rows[sel] * bank.fits.tmask[k], y, bank.config.ridge)
        tol = 1e-6 * max(1.0, np.max(np.abs(want))) + 1e-9
        np.testing.assert_allclose(theta[k], want, rtol=0, atol=tol)
        pred = rows[-1] * bank.fits.tmask[k] @ theta[k]
        assert abs(pred - rows[-1] * bank.fits.tmask[k] @ want) < 1e-7 + 1e-9 * abs(pred)


@st.composite
def runs(draw):
    n_joints = draw(st.integers(1, 3))
    n_sensors = draw(st.integers(1, 5))
    n = draw(st.integers(1, 300))
    seed = draw(st.integers(0, 2**32 - 1))
    kind = draw(st.sampled_from(["smooth", "random", "constant", "repeated", "one_joint_still"]))
    degree = draw(st.integers(0, 4))
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    if kind == "smooth":
        angles = np.sin(np.outer(t, rng.uniform(0.2, 3, n_joints)) + rng.uniform(0, 6, n_joints))
    elif kind == "random":
        angles = rng.uniform(-3, 3, (n, n_joints))
    elif kind == "constant":
        angles = np.tile(rng.uniform(-3, 3, n_joints), (n, 1))
    elif kind == "repeated":
        poses = rng.uniform(-3, 3, (3, n_joints))
        angles = poses[rng.integers(0, 3, n)]
    else:
        angles = np.sin(np.outer(t, rng.uniform(0.2, 3, n_joints)))
        angles[:, 0] = 0.7
    c = 60 + rng.normal(0, 1, n_sensors) + np.sin(angles @ rng.normal(0, 1, (n_joints, n_sensors)))
    c += rng.normal(0, 0.01, c.shape)
    holes = rng.random(c.shape) < draw(st.sampled_from([0.0, 0.1]))
    c[holes] = np.nan
    links = rng.integers(1, n_joints + 1, n_sensors)
    return dict(angles=angles, c=c, t=t, degree=degree, links=links)


@settings(max_examples=40, deadline=None)
@given(runs())
def test_incremental_equals_batch_oracle(run):
    cfg = ModelConfig(degree=run["degree"], **NO_TRIGGER)
    n_sensors = run["c"].shape[1]
    bank = PoseModelBank(n_sensors, run["angles"].shape[1], cfg, sensor_links=run["links"])
    for q, c in zip(run["angles"], run["c"], strict=True):
        bank.update(c, q)
    assert_matches_oracle(bank, run["angles"], run["c"], np.isfinite(run["c"]))


@settings(max_examples=15, deadline=None)
@given(runs())
def test_incremental_equals_oracle_with_velocity_terms(run):
    cfg = ModelConfig(degree=min(run["degree"], 2), velocity_terms=True, **NO_TRIGGER)
    bank = PoseModelBank(run["c"].shape[1], run["angles"].shape[1], cfg)
    for t, q, c in zip(run["t"], run["angles"], run["c"], strict=True):
        bank.update(c, q, t_s=t)
    assert_matches_oracle(bank, run["angles"], run["c"], np.isfinite(run["c"]), run["t"])


def test_fit_recovers_a_known_polynomial_of_the_pose():
    rng = np.random.default_rng(1)
    bank = PoseModelBank(1, 2, ModelConfig(**NO_TRIGGER))
    angles = rng.uniform(-3, 3, (400, 2))
    truth = 68 + 0.8 * angles[:, 0] - 0.3 * angles[:, 1] ** 2 + 0.05 * angles[:, 0] ** 2 * angles[:, 1]
    for q, c in zip(angles, truth, strict=True):
        bank.update([c], q)
    probe = np.array([1.1, -2.0])
    step = bank.update([0.0], probe)  # a priori prediction at an unseen-by-value pose inside the data
    want = 68 + 0.8 * 1.1 - 0.3 * 4.0 + 0.05 * 1.21 * -2.0
    assert abs(step.ref_pf[0] - want) < 1e-3


def test_legendre_table_and_exponent_count():
    u = np.linspace(-1, 1, 7)
    table = legendre_table(u, 4)
    for n in range(5):
        coef = np.zeros(n + 1)
        coef[n] = 1
        np.testing.assert_allclose(table[:, n], np.polynomial.legendre.legval(u, coef), atol=1e-12)
    for n_joints in range(1, 5):
        for degree in range(5):
            assert exponents(n_joints, degree).shape[0] == math.comb(n_joints + degree, degree)
    assert exponents(6, 4, max_interaction=1).shape[0] == 1 + 6 * 4


def test_sensor_on_link_k_ignores_later_joints():
    bank = PoseModelBank(2, 2, ModelConfig(**NO_TRIGGER), sensor_links=[1, 2])
    rng = np.random.default_rng(2)
    for q in rng.uniform(-3, 3, (200, 2)):
        bank.update([60 + np.sin(q[0]), 60 + np.sin(q[0]) * np.cos(q[1])], q)
    theta = bank.active_coefficients()
    uses_joint2 = bank.basis.exps[:, 1] > 0
    assert np.all(theta[0, uses_joint2] == 0.0)
    assert np.any(np.abs(theta[1, uses_joint2]) > 1e-3)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(5, 200), hole_rate=st.sampled_from([0.0, 0.02, 0.2]))
def test_sensors_with_one_window_share_one_inverse_and_still_match_the_oracle(seed, n, hole_rate):
    """Sensors of one link that learnt the same frames form one group; a sensor that skipped a frame
    leaves it. Either way every sensor's coefficients equal its own batch oracle."""
    rng = np.random.default_rng(seed)
    links = [1, 2, 1, 2, 2, 1]
    bank = PoseModelBank(len(links), 2, ModelConfig(degree=3, **NO_TRIGGER), sensor_links=links)
    assert bank.fits.n_groups == 2
    angles = rng.uniform(-3, 3, (n, 2))
    c = 60 + np.sin(angles @ rng.normal(0, 1, (2, len(links)))) + rng.normal(0, 0.01, (n, len(links)))
    c[rng.random(c.shape) < hole_rate] = np.nan
    for q, ci in zip(angles, c, strict=True):
        bank.update(ci, q)
    valid = np.isfinite(c)
    # sensors with the same mask and the same learnt frames are in one group, others are not
    for a in range(len(links)):
        for b in range(len(links)):
            same = links[a] == links[b] and np.array_equal(valid[:, a], valid[:, b])
            if same:
                assert bank.fits.g[a] == bank.fits.g[b]
            elif links[a] != links[b]:
                assert bank.fits.g[a] != bank.fits.g[b]
    assert_matches_oracle(bank, angles, c, valid)
