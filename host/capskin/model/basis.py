"""The fitted function's basis: Legendre products of joint angles scaled to the poses seen so far.

The paper fits a 4th-order polynomial of the pose (Table I, section IV.A). Raw monomials of angles
in radians are badly conditioned at degree 4 (and worse away from 0), so each angle is mapped to
u in [-1, 1] over a *fit range* and the terms are products of Legendre polynomials P_n(u), bounded
by 1 and near-orthogonal for poses spread over that range.

The fit range follows the poses the model has actually seen (`observe`, issue 12 item 1): it
starts a little around the first pose and, when a pose leaves it, grows to cover it plus a quarter
of the new span, so it changes a few times during the first sweep and then stays. Growing it is an
exact change of basis: per joint P_n(u_new) is a combination of P_0..P_n(u_old)
(`affine_legendre`), so the whole basis maps by one matrix, phi_new = A phi_old, and the
sufficient statistics follow exactly (G -> A G A^T, r -> A r; `GrowingFits.rebase`). A +-0.05 rad
swing at 3 rad and a +-pi swing are conditioned alike; `[joints] range_rad` is only a hint.

The ridge (ModelConfig.ridge) is the same penalty in whatever basis is current, so after a growth
the fits are re-solved and equal a batch ridge fit in the new basis. In this basis a direction the
data excites carries of the order of n / (2 d + 1) per sample count n; the ridge is far below that
after a few dozen samples, and it keeps a direction the data has not excited (a joint that has not
moved, two joints never moved together) at 0 instead of extrapolating noise.

Coverage never uses the fit range: `scale` maps onto a fixed grid (the configured
`joint_range_rad`, default -pi..pi) on which the coverage bins and combination cells count, so
"seen" can never become more generous when the fit range grows; a pose off the grid is never seen
and is fitted at the grid's edge.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

NEAR_CELL = 0.25  # combination bins: a pose this close to a cell boundary may use the cell across
FIT_GROWTH = 0.25  # a pose outside the fit range: the range grows to it plus this fraction of the new span
INITIAL_SPAN = 1 / 64  # the first fit range: the first pose +- half this fraction of the grid span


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
    """M with P_n(a u + b) = sum_m M[n, m] P_m(u) for n, m = 0..degree (lower triangular).

    By the three-term recurrence on coefficient rows, with u P_m = ((m + 1) P_{m+1} + m P_{m-1}) /
    (2 m + 1) for the product by u in the Legendre basis."""
    out = np.zeros((degree + 1, degree + 1))
    out[0, 0] = 1.0
    m = np.arange(degree + 1, dtype=np.float64)
    up, down = (m + 1) / (2 * m + 1), m / (2 * m + 1)  # u P_m -> P_{m+1}, P_{m-1}

    def times_x(v: np.ndarray) -> np.ndarray:  # the row of (a u + b) * sum v_m P_m (degree < deg)
        w = b * v
        w[1:] += a * (v * up)[:-1]
        w[:-1] += a * (v * down)[1:]
        return w

    for n in range(degree):
        nxt = (2 * n + 1) * times_x(out[n])
        if n:
            nxt -= n * out[n - 1]
        out[n + 1] = nxt / (n + 1)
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
    """Feature vector phi(angles[, velocities]) shared by all sensors, and each sensor's term mask."""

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
        local_cell_rad: float = 0.0,
        local_cells: int = 4096,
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
        self.n_extra = self.n_joints * (int(velocity_terms) + int(direction_terms))
        self.n_terms = self.n_poly + self.n_extra
        self.velocity_scale_rad_s = velocity_scale_rad_s
        self.bins = coverage_bins
        self.lo_rad, self.span_rad = _ranges(joint_range_rad, self.n_joints)  # the fixed grid
        self.fit_lo_rad = np.full(self.n_joints, np.nan)  # the fit range: NaN until the first pose
        self.fit_span_rad = np.full(self.n_joints, np.nan)
        self.n_rebases = 0
        uses = np.zeros((self.n_terms, self.n_joints), dtype=bool)
        uses[: self.n_poly] = self.exps > 0
        for e in range(int(velocity_terms) + int(direction_terms)):  # one term per joint each
            a = self.n_poly + e * self.n_joints
            uses[a : a + self.n_joints] = np.eye(self.n_joints, dtype=bool)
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
        # local cells (see local_slots): one exact table per distinct joint mask, slots 0..local_cells-1
        self.local_cell_rad = local_cell_rad
        self.local_cells = local_cells if local_cell_rad > 0 else 0
        uniq, which = np.unique(masks, axis=0, return_inverse=True)
        self._local_groups = [(uniq[g], np.flatnonzero(which.reshape(-1) == g)) for g in range(uniq.shape[0])]
        self.local_keys = np.zeros((uniq.shape[0], self.local_cells, self.n_joints), dtype=np.int64)
        self.local_used = np.zeros(uniq.shape[0], dtype=np.int64)
        self._local_index: list[dict[tuple[int, ...], int]] = [{} for _ in self._local_groups]

    def scale(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position on the fixed coverage grid, u in [-1, 1] per joint (clipped), and whether each
        joint was inside the grid. Coverage and cells use it, never the fit (`fit_u`)."""
        with np.errstate(over="ignore", invalid="ignore"):  # absurd angles: clipped, marked outside
            u = 2.0 * (angles_rad - self.lo_rad) / self.span_rad - 1.0
        inside = np.abs(u) <= 1.0
        return np.clip(u, -1.0, 1.0), inside

    def observe(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """A finite pose: if it leaves the fit range, grow the range and return (A, a, b): A (P, P)
        with phi_new = A phi_old at every pose, and per joint u_new = a u_old + b (else None)."""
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
        grid_lo, grid_hi = self.lo_rad, self.lo_rad + self.span_rad
        new_lo = np.where(q < lo, np.maximum(new_lo - grow, grid_lo), lo)
        new_hi = np.where(q > hi, np.minimum(new_hi + grow, grid_hi), hi)
        span = new_hi - new_lo
        while np.any(new_lo + span < q):  # lo + span is what `kernel.leaves_fit_range` compares
            span = np.where(new_lo + span < q, np.nextafter(span, np.inf), span)
        a = self.fit_span_rad / span  # u_new = a u_old + b per joint
        b = 2.0 * (lo - new_lo) / span + a - 1.0
        self.fit_lo_rad, self.fit_span_rad = new_lo, span
        self.n_rebases += 1
        return self._basis_map(a, b), a, b

    def _basis_map(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """A[j, i] = prod over joints of M_l[e_jl, e_il]: term i's weight in new term j (the extra
        velocity and direction terms do not depend on the range)."""
        mats = [affine_legendre(float(a[j]), float(b[j]), self.degree) for j in range(self.n_joints)]
        big = np.ones((self.n_poly, self.n_poly))
        for j, m in enumerate(mats):
            big *= m[self.exps[:, j][:, None], self.exps[:, j][None, :]]
        out = np.eye(self.n_terms)
        out[: self.n_poly, : self.n_poly] = big
        return out

    def on_grid(self, angles_rad: np.ndarray) -> np.ndarray:
        """The angles clipped into the grid: a pose off it is fitted at the grid's edge."""
        with np.errstate(invalid="ignore"):
            return np.clip(angles_rad, self.lo_rad, self.lo_rad + self.span_rad)

    def fit_u(self, angles_rad: np.ndarray) -> np.ndarray:
        """u over the fit range (on the grid, clipped to [-1, 1]), for `features`."""
        u = 2.0 * (self.on_grid(angles_rad) - self.fit_lo_rad) / self.fit_span_rad - 1.0
        return np.clip(u, -1.0, 1.0)

    def features(
        self, u: np.ndarray, velocity_rad_s: np.ndarray | None = None, direction: np.ndarray | None = None
    ) -> np.ndarray:
        """phi for one pose: products of P_e(u_l) over joints, then the velocity terms (scaled joint
        speed), then the direction terms (each joint's direction state in [-1, 1])."""
        table = legendre_table(u, self.degree)
        phi = np.empty(self.n_terms)
        phi[: self.n_poly] = np.prod(table[self._cols, self.exps], axis=1)
        phi[self.n_poly :] = self.extra(velocity_rad_s, direction)
        return phi

    def extra(self, velocity_rad_s: np.ndarray | None, direction: np.ndarray | None) -> np.ndarray:
        """The non-polynomial inputs of phi (velocity, then direction terms), as they enter it."""
        parts = []
        if self.velocity_terms:
            v = np.zeros(self.n_joints) if velocity_rad_s is None else velocity_rad_s
            parts.append(np.clip(v / self.velocity_scale_rad_s, -1.0, 1.0))
        if self.direction_terms:
            parts.append(np.zeros(self.n_joints) if direction is None else np.asarray(direction, float))
        return np.concatenate(parts) if parts else np.zeros(0)

    def features_many(self, x: np.ndarray) -> np.ndarray:
        """phi at N points x = (u, extra) given as (N, L + n_extra): e.g. local-cell centroids."""
        u = x[:, : self.n_joints]
        table = np.stack([legendre_table(u[:, j], self.degree) for j in range(self.n_joints)], axis=1)
        phi = np.empty((x.shape[0], self.n_terms))
        phi[:, : self.n_poly] = np.prod(table[:, self._cols, self.exps], axis=2)
        phi[:, self.n_poly :] = x[:, self.n_joints :]
        return phi

    def local_slots(self, angles_rad: np.ndarray) -> np.ndarray:
        """Each sensor's local cell for this pose (K,), -1 where there is none.

        A local cell is a box of `local_cell_rad` per joint in radians (absolute: the arm's
        environment has a physical scale, not a fraction of the range), over the sensor's masked
        joints. Cells are numbered in the order they are first visited, exactly (no hashing: two
        poses never share a cell by accident); once `local_cells` are in use, new poses have none
        and the fit reads the polynomial alone there.
        """
        out = np.full(self.n_sensors, -1, dtype=np.int64)
        if not self.local_cells:
            return out
        key = np.floor(np.clip(angles_rad, -1e6, 1e6) / self.local_cell_rad).astype(np.int64)
        for g, (jmask, sensors) in enumerate(self._local_groups):
            kk = tuple(int(x) for x in np.where(jmask, key, 0))
            index = self._local_index[g]
            slot = index.get(kk)
            if slot is None and self.local_used[g] < self.local_cells:
                slot = index[kk] = int(self.local_used[g])
                self.local_keys[g, slot] = kk
                self.local_used[g] += 1
            if slot is not None:
                out[sensors] = slot
        return out

    def rebuild_local_index(self) -> None:
        """The lookup dicts from `local_keys`/`local_used` (after these arrays were restored)."""
        self._local_index = [
            {tuple(int(x) for x in self.local_keys[g, s]): s for s in range(int(self.local_used[g]))}
            for g in range(len(self._local_groups))
        ]

    def bin_of(self, u: np.ndarray) -> np.ndarray:
        """Coverage bin per joint for scaled angles u."""
        return np.minimum((0.5 * (u + 1.0) * self.bins).astype(np.int64), self.bins - 1)

    def cell_of(self, u: np.ndarray) -> np.ndarray:
        """Joint-combination cell of scaled angles u for each sensor (its masked joints only), (K,).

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
