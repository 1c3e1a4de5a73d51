"""Local cells and direction terms of the pose model (issue 12 items 1 and 3).

Oracles: a naive loop over the samples the window holds (the cells' sums), numpy's lstsq (the
direction terms' fit), and a play operator written out sample by sample (the direction state).
"""

from __future__ import annotations

import math

import numpy as np
from capskin.model import ModelConfig, PoseModelBank
from hypothesis import given, settings
from hypothesis import strategies as st
from test_model_fits import NO_TRIGGER, ridge_oracle, runs


def naive_cells(bank: PoseModelBank, angles: np.ndarray, c: np.ndarray, xs: list[np.ndarray], k: int):
    """Per local cell key of sensor k: (n, sum centred c, sum x) over its valid samples, by a loop."""
    h = bank.config.local_cell_rad
    mask = bank.basis.joint_masks[k]
    out: dict[tuple[int, ...], list] = {}
    for q, ck, x in zip(angles, c[:, k], xs, strict=True):
        if not math.isfinite(ck) or not np.all(np.isfinite(q)):
            continue
        key = tuple(int(v) if m else 0 for v, m in zip(np.floor(q / h), mask, strict=True))
        e = out.setdefault(key, [0.0, 0.0, np.zeros(len(x))])
        e[0] += 1
        e[1] += ck - bank.c0_pf[k]
        e[2] = e[2] + x
    return out


@settings(max_examples=40, deadline=None)
@given(runs(), st.sampled_from([0.02, 0.1, 0.5]), st.booleans())
def test_local_cell_sums_equal_a_naive_loop(run, cell_rad, direction):
    cfg = ModelConfig(degree=run["degree"], local_cell_rad=cell_rad, direction_terms=direction, **NO_TRIGGER)
    n_sensors = run["c"].shape[1]
    bank = PoseModelBank(n_sensors, run["angles"].shape[1], cfg, sensor_links=run["links"])
    states = []
    for q, c in zip(run["angles"], run["c"], strict=True):
        bank.update(c, q)
        states.append(bank.direction.copy() if direction else np.zeros(0))
    b = bank.basis  # the cells' summed inputs are in the final fit range's basis (carried over exactly)
    xs = [np.concatenate([b.fit_u(q), s]) for q, s in zip(run["angles"], states, strict=True)]
    for k in range(n_sensors):
        want = naive_cells(bank, run["angles"], run["c"], xs, k)
        g = next(i for i, (m, sensors) in enumerate(b._local_groups) if k in sensors)
        assert int(b.local_used[g]) >= len(want)  # every visited cell has a slot (few cells here)
        for key, (n, sc, sx) in want.items():
            slot = b._local_index[g][key]
            assert bank.fits.lc_n[k, slot] == n
            assert abs(bank.fits.lc_c[k, slot] - sc) <= 1e-4 * max(1.0, n)
            np.testing.assert_allclose(bank.fits.lc_x[k, slot], sx, atol=1e-4 * max(1.0, n))
        seen_slots = {b._local_index[g][key] for key in want}
        others = [s for s in range(int(b.local_used[g])) if s not in seen_slots]
        assert np.all(bank.fits.lc_n[k, others] == 0)  # cells visited only by invalid samples


def test_the_old_fit_at_a_split_has_the_cells_up_to_i_e_minus():
    """eq. (12): the frozen fit's local cells hold the samples up to i - epsilon, no later ones."""
    cfg = ModelConfig(local_cell_rad=0.05, min_samples=10, epsilon=5, gamma=10**6)
    bank = PoseModelBank(1, 1, cfg)
    q = np.sin(np.arange(400) * 0.05)
    c = 60 + 0.3 * q
    for i in range(300):
        bank.update([c[i]], [q[i]])
    trig_at = bank.i
    st_ = bank.update([c[300] + 5.0], [q[300]])  # a jump far above beta: the split opens
    assert st_.arbitrating[0] is np.False_ and bank.split[0]
    want = np.zeros(bank.basis.local_cells)
    for i in range(trig_at - cfg.epsilon + 1):
        s = bank.basis._local_index[0][(int(math.floor(q[i] / 0.05)),)]
        want[s] += 1
    np.testing.assert_array_equal(bank.old.lc_n[0], want)


def test_a_sharp_bump_is_read_right_where_it_was_seen():
    """A 0.15 rad wide, 2 pF bump on a +-1 rad swing: the polynomial alone is far off near the
    bump; with local cells the reference is right once the swing was seen twice."""
    q = 1.0 * np.sin(np.arange(6000) * 2 * math.pi / 1500)
    truth = 60 + 2.0 * np.exp(-4 * math.log(2) * ((q - 0.3) / 0.15) ** 2)
    rng = np.random.default_rng(1)
    c = truth + rng.normal(0, 0.01, q.size)
    errs = {}
    for name, cell in (("poly", 0.0), ("local", 0.02)):
        bank = PoseModelBank(1, 1, ModelConfig(beta_pf=1e9, rise_band_pf=0.0, local_cell_rad=cell))
        e = []
        for i in range(q.size):
            s = bank.update([c[i]], [q[i]])
            if i >= 3000 and s.ok[0]:
                e.append(s.ref_pf[0] - truth[i])
        errs[name] = np.abs(np.array(e))
    p95 = {n: np.percentile(e, 95) for n, e in errs.items()}
    assert p95["poly"] > 0.2  # the polynomial cannot follow the bump
    assert p95["local"] < 0.3 * p95["poly"]
    # inside a cell the polynomial's slope is used: at the bump's flanks (19 pF/rad) half a cell
    # (0.01 rad) of a wrong slope is the worst error left
    assert errs["local"].max() < 0.25


def play(angles: np.ndarray, relax: float) -> np.ndarray:
    s = np.zeros(angles.shape[1])
    out = []
    for i, q in enumerate(angles):
        if i:
            for j in range(len(q)):
                dq = q[j] - angles[i - 1][j]
                if dq:
                    d = 1.0 if dq > 0 else -1.0
                    s[j] = d + (s[j] - d) * math.exp(-abs(dq) / relax)
        out.append(s.copy())
    return np.array(out)


@settings(max_examples=30, deadline=None)
@given(runs(), st.sampled_from([0.05, 0.15, 0.5]))
def test_direction_terms_fit_equals_lstsq_with_the_play_operator(run, relax):
    deg = min(run["degree"], 3)
    cfg = ModelConfig(degree=deg, direction_terms=True, direction_relax_rad=relax, **NO_TRIGGER)
    n_sensors = run["c"].shape[1]
    bank = PoseModelBank(n_sensors, run["angles"].shape[1], cfg, sensor_links=run["links"])
    states = []
    for q, c in zip(run["angles"], run["c"], strict=True):
        bank.update(c, q)
        states.append(bank.direction.copy())
    want_states = play(run["angles"], relax)
    np.testing.assert_allclose(np.array(states), want_states, atol=1e-12)
    b = bank.basis
    pairs = zip(run["angles"], want_states, strict=True)
    rows = np.array([b.features(b.fit_u(q), None, s) for q, s in pairs])
    theta = bank.active_coefficients()
    for k in range(n_sensors):
        sel = np.isfinite(run["c"][:, k])
        want = ridge_oracle(rows[sel] * bank.fits.tmask[k], run["c"][sel, k] - bank.c0_pf[k], cfg.ridge)
        np.testing.assert_allclose(theta[k], want, rtol=0, atol=1e-6 * max(1.0, np.max(np.abs(want))) + 1e-9)


def test_direction_terms_read_the_up_and_down_sweeps_apart():
    """Hysteresis of +-0.2 pF between the up and the down sweep: without direction terms the
    reference is off by about that on both; with them it follows each sweep."""
    t = np.arange(8000)
    q = np.sin(t * 2 * math.pi / 1000)
    up = np.gradient(q) > 0
    truth = 60 + 0.5 * q + np.where(up, 0.2, -0.2)
    errs = {}
    for on in (False, True):
        bank = PoseModelBank(
            1, 1, ModelConfig(beta_pf=1e9, rise_band_pf=0.0, direction_terms=on, direction_relax_rad=0.02)
        )
        e = [abs(bank.update([truth[i]], [q[i]]).ref_pf[0] - truth[i]) for i in range(t.size)]
        errs[on] = np.median(e[4000:])
    assert errs[False] > 0.15
    assert errs[True] < 0.05
