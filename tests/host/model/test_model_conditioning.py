"""The fit follows the poses seen: as good as least squares on any swing, range and centre.

Oracle: numpy lstsq of the same degree (the same polynomial space) on the same window, in the same
run, with monomials of the angles scaled to the window's range. For one joint it is plain lstsq
(rcond None). For 2-3 joints a path is a curve in joint space, and the degree-4 space restricted
to it has directions the data excites by singular values 1e-8..1e-13 of the largest: plain lstsq
uses them and its reference is off by 1e4-1e7 pF 3 mrad off the path (measured, docs/daemon.md
"pose model basis"); the model, like any method on memory-flat statistics (G squares the
condition number), cannot and must not resolve them. There the oracle is lstsq with rcond 1e-3:
least squares on every direction the window excites by at least 1e-3 of its strongest.
"""

from __future__ import annotations

import numpy as np
import pytest
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.basis import affine_legendre, exponents, legendre_table
from capskin.model.fusion import Fusion
from hypothesis import given, settings
from hypothesis import strategies as st
from support.pose_curves import Bump, CurveSpec, random_spec

NO_TRIGGER = dict(beta_pf=1e9)  # the window is every sample of the sweep


def model_after(q: np.ndarray, c: np.ndarray, cfg: ModelConfig | None = None) -> np.ndarray:
    """The bank's reference at every pose of the sweep, with the fit it has after the sweep."""
    bank = PoseModelBank(1, q.shape[1], cfg or ModelConfig(**NO_TRIGGER))
    for qi, ci in zip(q, c, strict=True):
        bank.update([ci], qi)
    b, theta = bank.basis, bank.active_coefficients()[0]
    return np.array([bank.c0_pf[0] + b.features(b.fit_u(qi)) @ theta for qi in q])


def lstsq_oracle(q: np.ndarray, c: np.ndarray, degree: int, rcond: float | None) -> np.ndarray:
    lo, hi = q.min(axis=0), q.max(axis=0)
    x = 2 * (q - lo) / np.maximum(hi - lo, 1e-12) - 1
    e = exponents(q.shape[1], degree)
    rows = np.prod(x[:, None, :] ** e[None], axis=2)
    return rows @ np.linalg.lstsq(rows, c, rcond=rcond)[0]


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_joints=st.integers(1, 3))
def test_after_one_sweep_the_fit_is_as_good_as_least_squares(seed, n_joints):
    """Within 5 % (+ 1 fF) of the oracle's RMS error (to the noise-free truth, at the poses seen).
    One joint: never more than 0.3 pF below the truth where a degree-4 fit can follow the curve;
    where it cannot (a 0.1 rad bump on a +-pi swing: the oracle itself is more than 0.3 pF below),
    no further below than the oracle + 0.05 pF."""
    rng = np.random.default_rng(seed)
    spec = random_spec(rng, n_joints)
    q = spec.path(1.0)
    truth = spec.truth_pf(q)
    c = truth + rng.normal(0, spec.noise_pf, truth.size)
    got = model_after(q, c)
    want = lstsq_oracle(q, c, 4, None if n_joints == 1 else 1e-3)
    # + 1 fF: at noise level (2 joints, seed 185031: 9.7 vs 9.0 fF) the ridge's share is visible
    assert rms(got, truth) <= 1.05 * rms(want, truth) + 1e-3, (rms(got, truth), rms(want, truth))
    if n_joints == 1:  # 2-3 joints: known, see the strict xfail below
        under, under_oracle = float(np.max(truth - got)), float(np.max(truth - want))
        assert under <= max(0.3, under_oracle + 0.05), (under, under_oracle)


@pytest.mark.xfail(strict=True, reason="2 joints: reads 0.37 pF low where lstsq (rcond 1e-3) reads 0.30")
def test_two_joints_never_read_further_below_than_least_squares():
    """Known (found by hypothesis, seed 884): on a 2-joint path the ridge's share in weakly excited
    directions leaves the fit 0.07 pF further below the truth at its worst pose than the oracle."""
    rng = np.random.default_rng(884)
    spec = random_spec(rng, 2)
    q = spec.path(1.0)
    truth = spec.truth_pf(q)
    c = truth + rng.normal(0, spec.noise_pf, truth.size)
    got, want = model_after(q, c), lstsq_oracle(q, c, 4, 1e-3)
    under, under_oracle = float(np.max(truth - got)), float(np.max(truth - want))
    assert under <= max(0.3, under_oracle + 0.05), (under, under_oracle)


def test_the_issue_case_a_sharp_bump_on_a_09_rad_swing_reads_right_at_the_ends():
    """Issue 12: +-0.9 rad with a ~1 pF bump over a narrow part of the swing. Over -pi..pi with the
    old ridge the reference read up to 4 pF low at the ends; following the poses seen it is within
    the noise of least squares everywhere, and the fusion reports no contact over five sweeps."""
    spec = CurveSpec(
        half_swing_rad=np.array([0.9]),
        centre_rad=np.array([0.3]),
        phase=np.array([0.0]),
        slope_pf_rad=np.array([0.4]),
        bumps=(Bump((0,), (0.55,), (0.25,), 1.0),),
        noise_pf=0.01,
    )
    q = spec.path(1.0)
    truth = spec.truth_pf(q)
    c = truth + np.random.default_rng(0).normal(0, 0.01, truth.size)
    got = model_after(q, c)
    assert rms(got, truth) <= 1.05 * rms(lstsq_oracle(q, c, 4, None), truth) + 1e-4
    ends = np.abs(q[:, 0] - 0.3) > 0.8
    assert np.max(np.abs(got - truth)[ends]) < 0.3
    fusion = Fusion(1, 1)
    q5 = spec.path(5.0)
    c5 = spec.truth_pf(q5) + np.random.default_rng(1).normal(0, 0.01, q5.shape[0])
    t = np.arange(q5.shape[0]) * 0.01
    contact = [bool(fusion.step(t[i], [c5[i]], q5[i]).contact[0]) for i in range(t.size)]
    assert not any(contact)


@settings(max_examples=50, deadline=None)
@given(
    a=st.floats(0.01, 1.0),
    b=st.floats(-0.99, 0.99),
    degree=st.integers(0, 6),
    u=st.lists(st.floats(-1, 1), min_size=1, max_size=8),
)
def test_growing_the_range_is_an_exact_change_of_basis(a, b, degree, u):
    """P_n(a u + b) = sum_m M[n, m] P_m(u): the statistics can follow the basis exactly."""
    u = np.array(u)
    m = affine_legendre(a, b, degree)
    np.testing.assert_allclose(
        legendre_table(a * u + b, degree), legendre_table(u, degree) @ m.T, atol=1e-10 * 4**degree
    )
    assert np.allclose(np.triu(m, 1), 0)


@pytest.mark.parametrize("centre", [-2.9, 0.0, 3.0])
def test_any_swing_anywhere_is_conditioned_alike(centre):
    """A +-0.05 rad swing at 3 rad and the same swing at 0 give the same fit to the same curve (the
    fit range follows the data; the old fixed -pi..pi scale lost the higher orders to the ridge)."""
    half = 0.05
    q = (centre + half * np.sin(np.linspace(0, 2 * np.pi, 400)))[:, None]
    x = (q[:, 0] - centre) / half
    c = 68 + 0.5 * x**4 - 0.3 * x**3 + 0.2 * x
    got = model_after(q, c)
    assert rms(got, c) < 1e-3  # the ridge (1e-4) leaves ~1e-5 pF; the old fixed scale left 0.19


def test_seen_is_not_more_generous_after_the_range_grows():
    """Coverage bins in radians on the fixed grid: a pose never visited stays unseen when a later
    rebase changes the fit's scale."""
    bank = PoseModelBank(1, 1, ModelConfig(**NO_TRIGGER))
    for x in np.linspace(0.0, 0.2, 200):
        bank.update([68.0 + x], [x])
    assert not bank.update([68.0], [0.6]).seen[0]
    before = bank.basis.n_rebases
    for x in np.linspace(-2.0, -1.0, 200):  # far away: the fit range grows
        bank.update([68.0 + x], [x])
    assert bank.basis.n_rebases > before
    assert not bank.update([68.0], [0.6]).seen[0]
    assert bank.update([68.1], [0.1]).seen[0]


def test_a_pose_past_the_data_reads_the_fit_at_the_data_edge():
    """A priori predictions beyond the poses seen are the fit at the edge of the seen box, not a
    degree-4 extrapolation (which would be what the learning fallback and hold use)."""
    bank = PoseModelBank(1, 1, ModelConfig(**NO_TRIGGER))
    for x in np.linspace(0.0, 0.4, 100):
        bank.update([68.0 + 3 * x + 5 * x**4], [x])
    edge = bank.update([0.0], [0.4], learn=False).ref_pf[0]
    far = bank.update([0.0], [-3.0], learn=False).ref_pf[0]
    assert abs(edge - (68 + 1.2 + 5 * 0.4**4)) < 1e-3
    assert abs(far - 68.0) < 0.02  # the fit at 0.0, the nearest seen pose (ridge: 0.011 off at the edge)
