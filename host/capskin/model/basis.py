"""The fitted function's basis: Legendre products of joint angles scaled to the poses seen so far.

The paper fits a 4th-order polynomial of the pose (Table I, section IV.A). Raw monomials of angles
in radians are badly conditioned at degree 4 (and worse away from 0), so each angle is mapped to
u in [-1, 1] over a *fit range* and the terms are products of Legendre polynomials P_n(u), bounded
by 1 and near-orthogonal for poses spread over that range.

The fit range follows the poses the model has actually seen (`observe`): it starts a little around
the first pose and, when a pose leaves it, grows to cover it plus a quarter of the new span, so it
changes a few times during the first sweep and then never again. Growing it is exact: per joint,
P_n(u_new) is a combination of P_0..P_n(u_old) (`affine_legendre`), so the whole basis maps by one
matrix, phi_new = A phi_old, and the sufficient statistics follow exactly (G -> A G A^T,
r -> A r); the fits are then re-solved from them (`GrowingFits.rebase`). Nothing depends on where
the arm happens to start or how far it swings: a +-0.05 rad swing at 3 rad and a +-pi swing are
conditioned alike, and `[joints] range_rad` is only a hint (below).

The concerns that once kept the scale fixed, and how each is met:
* the ridge penalty is ridge * |theta|^2 in the current basis, so a rescale changes the problem;
  the ridge is now tiny (ModelConfig.ridge 1e-6 of one sample whose features are O(1) over the
  data, far below what any excited direction carries), and after a rescale the fits are re-solved,
  so they equal a batch ridge fit in the current basis (the oracle tests) and least squares to
  within rounding on any well-excited window;
* coverage histograms and the combination grid never bin in the fit's u: they bin in radians over
  a fixed grid (`grid_u`: the configured `joint_range_rad`, default -pi..pi), which never changes,
  so "seen" cannot become more generous by a rescale; poses outside that grid are never seen;
* the scale changes while the model learns: it only ever grows (at most about
  log(grid span / initial span) / log(1.25) times per joint, ~15 for -pi..pi), and each change is
  an exact change of basis.
Which terms (measured over generated curves, docs/daemon.md "Pose model basis"): total degree 4
with all joint products, each sensor on the joints that move its link. Products are needed where a
link's environment depends on two joints together (additive terms read 0.5 pF low there); degree 3
is worse everywhere and degree 6 with pairwise products overfits one sweep of a multi-joint path.
Direction terms (`DirectionState`) are optional: better at the median on curves with hysteresis,
much worse on their worst seed, so off by default.

Without the old ridge a fit is no longer shrunk towards 0 away from its data, so a priori
predictions are made at the pose clipped to the box of poses that fit has learnt (bank.py): a pose
past the data reads the fit at the data's edge instead of a degree-4 extrapolation.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

NEAR_CELL = 0.25  # combination bins: a pose this close to a cell boundary may use the cell across
FIT_GROWTH = 0.25  # a pose outside the fit range: the range grows to it plus this fraction of the new span
INITIAL_SPAN = 1 / 64  # first fit range: the first pose +- half this fraction of the grid span


def exponents(n_joints: int, degree: int, max_interaction: int | None = None) -> np.ndarray:
    """All exponent tuples with total degree <= `degree`, constant term first, as an (P, L) array."""
    limit = n_joints if max_interaction is None else min(max_interaction, n_joints)
    rows = [
        e
        for e in itertools.product(range(degree + 1), repeat=n_joints)
        if sum(e) <= degree and sum(1 for x in e if x) <= limit
    ]
    rows.sort(key=lambda e: (sum(e), tuple(-x for x in e)))
    return np.array(rows, dtype=np.int64).reshape(len(rows), n_joints)


def legendre_table(u: np.ndarray, degree: int) -> np.ndarray:
    """P_0..P_degree at each u: an (L, degree+1) array, by the three-term recurrence."""
    table = np.empty((u.shape[0], degree + 1))
    table[:, 0] = 1.0
    if degree >= 1:
        table[:, 1] = u
    for n in range(1, degree):
        table[:, n + 1] = ((2 * n + 1) * u * table[:, n] - n * table[:, n - 1]) / (n + 1)
    return table


def affine_legendre(a: float, b: float, degree: int) -> np.ndarray:
    """M with P_n(a u + b) = sum_m M[n, m] P_m(u) for n, m = 0..degree (lower triangular)."""
    leg = np.polynomial.legendre
    out = np.zeros((degree + 1, degree + 1))
    inner = np.polynomial.Polynomial([b, a])
    for n in range(degree + 1):
        unit = np.zeros(n + 1)
        unit[n] = 1.0
        composed = np.polynomial.Polynomial(leg.leg2poly(unit))(inner)
        coef = leg.poly2leg(composed.coef)
        out[n, : coef.size] = coef
    return out


def default_masks(n_sensors: int, n_joints: int, sensor_links: Sequence[int] | None) -> np.ndarray:
    """Joints that move each sensor: a sensor on link k depends on joints 1..k (all if no links)."""
    if sensor_links is None:
        return np.ones((n_sensors, n_joints), dtype=bool)
    links = np.asarray(sensor_links)
    if links.shape != (n_sensors,):
        raise ValueError(f"sensor_links has {links.size} entries, expected one per sensor ({n_sensors})")
    if np.any(links < 1) or np.any(links > n_joints) or not np.all(links == np.round(links)):
        raise ValueError(f"sensor_links must be whole link numbers 1..{n_joints}, got {links.tolist()}")
    return np.arange(n_joints)[None, :] < links[:, None]


class PoseBasis:
    """Feature vector phi(angles[, velocities][, directions]) shared by all sensors, and each
    sensor's term mask. Velocity and direction terms are one per joint after the polynomial."""

    def __init__(
        self,
        joint_masks: np.ndarray,
        degree: int,
        joint_range_rad: np.ndarray | None = None,
        max_interaction: int | None = None,
        velocity_terms: bool = False,
        velocity_scale_rad_s: float = 1.0,
        coverage_bins: int = 32,
        combo_bins: int = 8,
        combo_cells: int = 4096,
        direction_terms: bool = False,
    ) -> None:
        masks = np.asarray(joint_masks, dtype=bool)
        if masks.ndim != 2 or masks.shape[1] < 1:
            raise ValueError(f"joint_masks must be (sensors, joints) with >= 1 joint, got {masks.shape}")
        self.n_sensors, self.n_joints = masks.shape
        self.degree = degree
        self.exps = exponents(self.n_joints, degree, max_interaction)
        self.n_poly = self.exps.shape[0]
        self.velocity_terms = velocity_terms
        self.direction_terms = direction_terms
        self.n_velocity = self.n_joints if velocity_terms else 0
        self.n_terms = self.n_poly + self.n_velocity + (self.n_joints if direction_terms else 0)
        self.velocity_scale_rad_s = velocity_scale_rad_s
        self.bins = coverage_bins
        self.lo_rad, self.span_rad = _ranges(joint_range_rad, self.n_joints)  # the fixed grid
        # fit range (conditioning); NaN until the first pose
        self.fit_lo_rad = np.full(self.n_joints, np.nan)
        self.fit_span_rad = np.full(self.n_joints, np.nan)
        self.n_rebases = 0
        uses = np.zeros((self.n_terms, self.n_joints), dtype=bool)
        uses[: self.n_poly] = self.exps > 0
        for start in range(self.n_poly, self.n_terms, self.n_joints):
            uses[start : start + self.n_joints] = np.eye(self.n_joints, dtype=bool)
        # term j belongs to sensor k iff every joint it uses moves sensor k
        self.term_mask = ~np.any(uses[None, :, :] & ~masks[:, None, :], axis=2)
        self.joint_masks = masks
        self._cols = np.arange(self.n_joints)
        # joint-combination grid: combo_bins per joint over each sensor's masked joints (see cell_of)
        self.combo_bins = combo_bins
        full = combo_bins**self.n_joints
        self.cells_exact = full <= combo_cells
        self.n_cells = full if self.cells_exact else _prime_at_most(combo_cells)
        stride = np.array([pow(combo_bins, j, self.n_cells) for j in range(self.n_joints)], dtype=np.int64)
        self._cell_w = masks.astype(np.int64) * stride[None, :]  # (K, L)

    def grid_u(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position on the fixed coverage grid, in [-1, 1] per joint (clipped), and whether each
        joint was inside the grid. Only coverage and cells use it, never the fit."""
        with np.errstate(over="ignore", invalid="ignore"):  # absurd angles: clipped, marked outside
            u = 2.0 * (angles_rad - self.lo_rad) / self.span_rad - 1.0
        inside = np.abs(u) <= 1.0
        return np.clip(u, -1.0, 1.0), inside

    def on_grid(self, angles_rad: np.ndarray) -> np.ndarray:
        """The angles clipped into the grid: a pose outside it is fitted at the grid's edge."""
        return np.clip(angles_rad, self.lo_rad, self.lo_rad + self.span_rad)

    def observe(self, angles_rad: np.ndarray) -> np.ndarray | None:
        """A finite pose: if it leaves the fit range, grow the range and return A (P, P) with
        phi_new = A phi_old for every pose (else None)."""
        q = self.on_grid(angles_rad)
        if np.isnan(self.fit_lo_rad[0]):
            half = 0.5 * INITIAL_SPAN * self.span_rad
            self.fit_lo_rad, self.fit_span_rad = q - half, 2.0 * half
            return None
        lo, hi = self.fit_lo_rad, self.fit_lo_rad + self.fit_span_rad
        if np.all((q >= lo) & (q <= hi)):
            return None
        new_lo, new_hi = np.minimum(lo, q), np.maximum(hi, q)
        grow = FIT_GROWTH * (new_hi - new_lo)
        new_lo = np.where(q < lo, new_lo - grow, lo)
        new_hi = np.where(q > hi, new_hi + grow, hi)
        # u_new = a u_old + b per joint (u = 2 (q - lo) / span - 1)
        a = self.fit_span_rad / (new_hi - new_lo)
        b = 2.0 * (lo - new_lo) / (new_hi - new_lo) + a - 1.0
        self.fit_lo_rad, self.fit_span_rad = new_lo, new_hi - new_lo
        self.n_rebases += 1
        return self._basis_map(a, b)

    def _basis_map(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """A[j, i] = prod over joints of M_l[e_jl, e_il]: term i's weight in new term j."""
        mats = [affine_legendre(float(a[j]), float(b[j]), self.degree) for j in range(self.n_joints)]
        big = np.ones((self.n_poly, self.n_poly))
        for j, m in enumerate(mats):
            big *= m[self.exps[:, j][:, None], self.exps[:, j][None, :]]
        out = np.eye(self.n_terms)
        out[: self.n_poly, : self.n_poly] = big
        return out

    def fit_u(self, angles_rad: np.ndarray) -> np.ndarray:
        """u over the fit range of the angles (on the grid; any leading shape), for `features`."""
        return 2.0 * (self.on_grid(angles_rad) - self.fit_lo_rad) / self.fit_span_rad - 1.0

    def features_rows(
        self, u: np.ndarray, velocity_rad_s: np.ndarray | None = None, direction: np.ndarray | None = None
    ) -> np.ndarray:
        """`features` of m poses at once: u (m, L) -> (m, P); velocity and direction shared."""
        m = u.shape[0]
        table = legendre_table(u.reshape(-1), self.degree).reshape(m, self.n_joints, self.degree + 1)
        out = np.empty((m, self.n_terms))
        out[:, : self.n_poly] = np.prod(table[:, self._cols, self.exps], axis=2)
        extra = self.features(np.zeros(self.n_joints), velocity_rad_s, direction)
        out[:, self.n_poly :] = extra[self.n_poly :]
        return out

    def features(
        self,
        u: np.ndarray,
        velocity_rad_s: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        """phi for one pose given u over the fit range: products of P_e(u_l), then the velocity
        terms (scaled, clipped to +-1), then the direction terms (each joint's state in [-1, 1])."""
        table = legendre_table(u, self.degree)
        phi = np.empty(self.n_terms)
        phi[: self.n_poly] = np.prod(table[self._cols, self.exps], axis=1)
        end = self.n_poly + self.n_velocity
        if self.velocity_terms:
            v = np.zeros(self.n_joints) if velocity_rad_s is None else velocity_rad_s
            phi[self.n_poly : end] = np.clip(v / self.velocity_scale_rad_s, -1.0, 1.0)
        if self.direction_terms:
            phi[end:] = 0.0 if direction is None else direction
        return phi

    def bin_of(self, u: np.ndarray) -> np.ndarray:
        """Coverage bin per joint for grid positions u (`grid_u`)."""
        return np.minimum((0.5 * (u + 1.0) * self.bins).astype(np.int64), self.bins - 1)

    def cell_of(self, u: np.ndarray) -> np.ndarray:
        """Joint-combination cell of grid positions u for each sensor (its masked joints only), (K,).

        Exact (one cell per combination) while combo_bins^L <= combo_cells; beyond, the full index
        is hashed modulo a prime, so two far-apart combinations can share a cell (an unseen pose can
        then pass as seen, with a chance of about the fraction of occupied cells).
        """
        cb = np.minimum((0.5 * (u + 1.0) * self.combo_bins).astype(np.int64), self.combo_bins - 1)
        return (self._cell_w @ cb) % self.n_cells

    def near_cells(self, u: np.ndarray) -> np.ndarray:
        """(K, 1 + L): the pose's cell, then per joint the cell across that joint's nearest cell
        boundary when the pose is within NEAR_CELL of a combination bin from it (else its own cell).

        A path that clips the corner of a cell leaves fewer than min_seen samples in it although its
        neighbours on the path are well seen; the same path again must not be "unseen" there. The
        margin (a quarter of a combination bin = one coverage bin at the defaults 8 / 32) is as
        generous as the per-joint rule, which trusts a bin between two seen ones.
        """
        x = 0.5 * (u + 1.0) * self.combo_bins
        cb = np.minimum(x.astype(np.int64), self.combo_bins - 1)
        frac = x - cb
        step = np.where((frac < NEAR_CELL) & (cb > 0), -1, 0)
        step = np.where((frac > 1.0 - NEAR_CELL) & (cb < self.combo_bins - 1), 1, step)
        own = (self._cell_w @ cb) % self.n_cells
        across = (own[:, None] + self._cell_w * step[None, :]) % self.n_cells
        return np.concatenate([own[:, None], across], axis=1)


class DirectionState:
    """Each joint's direction of travel as a cable or fabric remembers it (play-type hysteresis):
    +1 after moving up, -1 after moving down, turning over exponentially within `relax_rad` of
    travel after a turn. It depends on the path only (not on time or speed) and a standstill keeps
    it; encoder jitter of e rad moves it by about e / relax_rad, not by a sign flip."""

    def __init__(self, n_joints: int, relax_rad: float) -> None:
        self.relax_rad = relax_rad
        self.state = np.zeros(n_joints)
        self._last: np.ndarray | None = None

    def step(self, angles_rad: np.ndarray) -> np.ndarray:
        """The state after moving to these (finite) angles."""
        if self._last is not None:
            dq = angles_rad - self._last
            keep = np.exp(-np.abs(dq) / self.relax_rad) if self.relax_rad > 0 else (dq == 0) * 1.0
            self.state = np.sign(dq) + (self.state - np.sign(dq)) * keep
        self._last = angles_rad.copy()
        return self.state.copy()


def _prime_at_most(n: int) -> int:
    for m in range(max(n, 2), 1, -1):
        if all(m % d for d in range(2, math.isqrt(m) + 1)):
            return m
    return 2


def _ranges(joint_range_rad: np.ndarray | None, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    if joint_range_rad is None:
        return np.full(n_joints, -math.pi), np.full(n_joints, 2 * math.pi)
    r = np.asarray(joint_range_rad, dtype=np.float64)
    if r.shape != (n_joints, 2):
        raise ValueError(f"joint_range_rad must be (joints, 2) = ({n_joints}, 2), got {r.shape}")
    if not np.all(np.isfinite(r)) or np.any(r[:, 1] <= r[:, 0]):
        raise ValueError(f"joint_range_rad needs finite lo < hi for every joint, got {r.tolist()}")
    return r[:, 0].copy(), r[:, 1] - r[:, 0]
