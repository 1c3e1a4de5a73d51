"""'Seen' means seen together: the reference is used only near joint combinations the fit has learnt."""

from __future__ import annotations

import numpy as np
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.basis import NEAR_CELL
from capskin.model.fusion import MODE_LEARNING, MODE_MOVING, Fusion
from hypothesis import given, settings
from hypothesis import strategies as st

NO_TRIGGER = dict(beta_pf=1e9, rise_band_pf=0.0)  # the window is every valid sample
SPAN_RAD = 2 * np.pi  # default joint range -pi..pi


def env_pf(q: np.ndarray) -> float:
    return 68 + 0.5 * np.sin(q[0]) * np.cos(q[1])


def test_each_joint_seen_but_never_together_is_not_seen():
    """Sweep joint 1 with joint 2 held, then joint 2 with joint 1 held: (2, 2) was never visited."""
    fusion = Fusion(1, 2, ModelConfig(**NO_TRIGGER))
    s = np.linspace(-3.0, 3.0, 600)
    path = [np.array([x, -2.5]) for x in s] + [np.array([-2.5, y]) for y in s]
    for i, q in enumerate(path + path):  # twice, so every visited cell has enough samples
        d = fusion.step(0.01 * i, [env_pf(q)], q)
    t = 0.01 * 2 * len(path)
    near = fusion.step(t, [env_pf(np.array([-2.5, -2.4]))], np.array([-2.5, -2.4]))
    assert near.model.seen[0] and near.mode[0] == MODE_MOVING
    apart = fusion.step(t + 0.01, [env_pf(np.array([2.0, 2.0]))], np.array([2.0, 2.0]))
    assert not apart.model.seen[0] and apart.mode[0] == MODE_LEARNING
    assert not apart.base_valid[0] and not apart.all_clear[0]
    # each joint's own histogram has seen 2.0 rad: only the combination check says no
    b = fusion.bank.basis
    bins = b.bin_of(b.scale(np.array([2.0, 2.0]))[0])
    assert np.all(fusion.bank.fits.hist[0, [0, 1], bins] >= 3)
    assert d.model.valid[0]


@st.composite
def visits(draw):
    n_joints = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-3, 3, (draw(st.integers(1, 4)), n_joints))
    n = draw(st.integers(10, 200))
    poses = centres[rng.integers(0, len(centres), n)] + rng.normal(0, 0.2, (n, n_joints))
    queries = rng.uniform(-3.2, 3.2, (20, n_joints))
    links = rng.integers(1, n_joints + 1, 2)
    return poses, queries, links, draw(st.integers(1, 3))


@settings(max_examples=60, deadline=None)
@given(visits())
def test_seen_implies_a_learnt_pose_in_the_same_coarse_cell(case):
    """Invariant: if a pose is seen, some learnt pose is within 1 + NEAR_CELL combination cells
    (span / combo_bins) of it on every joint that moves the sensor at once (not joint by joint): its
    own cell, or the cell across a boundary it is within NEAR_CELL of (basis.near_cells). The bound
    was one cell before, which the near-boundary rule never kept (hypothesis found 1.03 cells)."""
    poses, queries, links, min_seen = case
    cfg = ModelConfig(min_seen=min_seen, min_samples=1, **NO_TRIGGER)
    bank = PoseModelBank(2, poses.shape[1], cfg, sensor_links=links)
    for q in poses:
        bank.update([68.0, 70.0], q)
    cell_rad = (1 + NEAR_CELL) * SPAN_RAD / cfg.combo_bins
    for q in queries:
        step = bank.update([68.0, 70.0], q, learn=False)
        for k in range(2):
            joints = np.flatnonzero(bank.basis.joint_masks[k])
            gap = np.max(np.abs(poses[:, joints] - q[joints]), axis=1)  # Chebyshev distance
            if step.seen[k]:
                assert np.min(gap) <= cell_rad, (k, q, np.min(gap))
        assert np.all(np.isfinite(step.ref_pf))
    again = np.clip(poses[0], -3.1, 3.1)  # a pose learnt min_seen times (inside the range) is seen
    for _ in range(min_seen):
        bank.update([68.0, 70.0], again)
    assert bank.update([68.0, 70.0], again, learn=False).seen.all()


def test_many_joints_use_a_bounded_hashed_grid():
    cfg = ModelConfig(combo_cells=1000, degree=2)
    bank = PoseModelBank(3, 7, cfg)
    assert not bank.basis.cells_exact and bank.basis.n_cells <= 1000
    assert bank.fits.cells.shape == (3, bank.basis.n_cells)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-3, 3, (50, 7)):
        step = bank.update([68.0, 69.0, 70.0], q)
    assert np.all(np.isfinite(step.ref_pf))
    small = PoseModelBank(1, 2, ModelConfig())
    assert small.basis.cells_exact and small.basis.n_cells == 64


@settings(max_examples=20, deadline=None)
@given(corner=st.sampled_from([(-1, -1), (-1, 1), (1, -1), (1, 1)]), depth=st.floats(0.01, 0.08))
def test_a_path_clipping_a_cell_corner_is_seen_on_its_next_pass(corner, depth):
    """A straight path through the corner of a combination cell leaves < min_seen samples there;
    the same pose again is still seen (near_cells), while a pose deep inside that cell is not."""
    bank = PoseModelBank(1, 2, ModelConfig(**NO_TRIGGER, min_seen=3))
    b = bank.basis
    width = SPAN_RAD / b.combo_bins  # one combination bin in radians
    c = np.array([3 * width - np.pi, 3 * width - np.pi])  # a cell corner, away from the range's ends
    sgn = np.array(corner, dtype=float)
    # p(v) = corner + width * s * (depth/2 + v, depth/2 - v): inside the corner cell for |v| < depth/2
    path = [c + width * sgn * np.array([depth / 2 + v, depth / 2 - v]) for v in np.linspace(-1, 1, 41)]
    corner_pose = c + width * sgn * depth / 2
    own = b.cell_of(b.scale(corner_pose)[0])[0]
    for q in path:
        bank.update([68.0], q)
    assert bank.fits.cells[0, own] < 3  # a corner clip: too few samples in the corner cell itself
    assert bank.update([68.0], corner_pose).seen[0]
    assert not bank.update([68.0], c + width * sgn * 0.5).seen[0]  # the corner cell's middle
