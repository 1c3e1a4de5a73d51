"""Batched incremental ridge least squares: one growing fit per sensor, updated for all K at once.

Each sensor has one fit that grows with new samples (the active fit f_{k;i_s,i} of eq. (10), or
the candidate f_{k;i_e^+,i} of eq. (15) while arbitrating). Two forms are kept:

* sufficient statistics (the truth): G = sum phi phi^T and r = sum phi (c - c0) over the window.
  phi is shared by all sensors (same pose), so G is one cumulative P x P sum `Gc` minus an
  offset `S` per group of sensors with the same window; r is a per-sensor cumulative sum minus an
  offset. Memory does not grow with history, and any window is "cumulative now minus offset".
* the recursive (Sherman-Morrison) inverse Pinv = (G + ridge I)^-1 (one per group) and coefficients
  theta (one per sensor), so that a frame costs O(groups P^2 + K P) with no solve. A few sensors
  per frame are re-solved exactly from the statistics (round robin) so rounding cannot drift.

A ring of the last epsilon-1 samples' contributions lets `split_off` return the statistics of the
window ending at i_e^- = i - epsilon (eq. 12) without any raw history.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from capskin.model import kernel
from capskin.model.arena import slots
from capskin.model.state import StateValue, load_object_state, object_state


@dataclass
class FitStats:
    """Sufficient statistics of one fit per listed sensor (rows follow the index they came from)."""

    gd: np.ndarray  # (m, P, P) sum of phi phi^T, unmasked
    r: np.ndarray  # (m, P) sum of phi_k (c - c0), masked
    n: np.ndarray  # (m,) samples
    hist: np.ndarray  # (m, L, B) samples per coverage bin per joint
    cells: np.ndarray  # (m, C) samples per joint-combination cell (float32 counts)
    lc_n: np.ndarray  # (m, M) samples per local cell (float32)
    lc_c: np.ndarray  # (m, M) sum of centred c per local cell (float32)
    lc_x: np.ndarray  # (m, M, X) sum of the basis inputs (u, extra) per local cell (float32)


class GrowingFits:
    """The growing fit of every sensor; all methods act on all K sensors or on an index subset.

    Sensors whose windows hold the same samples (same start, same term mask, learnt the same
    frames: e.g. every sensor of a link while none arbitrates) have the same G and so the same
    (G + ridge I)^-1: they form a group that shares one offset S and one recursive inverse, so a
    frame costs O(groups P^2 + K P) instead of O(K P^2). A sensor leaves its group when its weight
    differs from its group's (invalid sample, not learning) or its window restarts; sensors
    restarting at the same frame with the same mask start one new group.
    """

    def __init__(
        self,
        term_mask: np.ndarray,
        n_joints: int,
        bins: int,
        ridge: float,
        ring_len: int,
        refresh: int,
        n_cells: int = 1,
        n_local: int = 0,
        n_inputs: int = 0,
    ) -> None:
        self.tmask = term_mask.astype(np.float64)  # (K, P)
        k, p = self.tmask.shape
        self.k, self.p, self.n_joints, self.bins = k, p, n_joints, bins
        self.ridge = ridge
        self.eye = np.eye(p)
        self.gc = np.zeros((p, p))  # cumulative sum phi phi^T since start (shared)
        self.rc = np.zeros((k, p))  # cumulative sum phi_k (c - c0) since start
        self.rs = np.zeros((k, p))  # window r = rc - rs
        self.theta = np.zeros((k, p))
        self.n = np.zeros(k)
        self.hist = np.zeros((k, n_joints, bins))
        self.cells = np.zeros((k, n_cells), dtype=np.float32)
        self.n_local = n_local
        self.lc_n = np.zeros((k, n_local), dtype=np.float32)
        self.lc_c = np.zeros((k, n_local), dtype=np.float32)
        self.lc_x = np.zeros((k, n_local, n_inputs), dtype=np.float32)
        self._rows = np.arange(k)
        # the box of the poses each fit has learnt, in the fit's u: [0] lo, [1] hi (empty: inf > -inf)
        self.box = np.stack([np.full((k, n_joints), np.inf), np.full((k, n_joints), -np.inf)])
        # groups: sensor k uses offset gs[g[k]] (window G = gc - gs) and inverse gpinv[g[k]]
        masks, first = np.unique(self.tmask, axis=0, return_inverse=True)
        self.g = first.reshape(k).astype(np.int64)
        self.gs = np.zeros((k, p, p))
        self.gpinv = np.broadcast_to(self.eye / ridge, (k, p, p)).copy()
        self.gmask = np.zeros((k, p))
        self.gmask[: masks.shape[0]] = masks
        self._dirty = True
        self._ng = 0
        self._identity = False
        self._buf = np.empty((k, p, p))
        self._cols = np.arange(n_joints)
        self.ring_len = ring_len
        self._ring_phi = np.zeros((ring_len, p))
        self._ring_w = np.zeros((ring_len, k))
        self._ring_c = np.zeros((ring_len, k))
        self._ring_bin = np.zeros((ring_len, n_joints), dtype=np.int64)
        self._ring_cell = np.zeros((ring_len, k), dtype=np.int64)
        self._ring_slot = np.full((ring_len, k), -1, dtype=np.int64)
        self._ring_wl = np.zeros((ring_len, k))
        self._ring_x = np.zeros((ring_len, n_inputs))
        self._ring_pos = 0
        self.refresh = refresh if refresh > 0 else max(1, math.ceil(k / 256))
        self._cursor = 0
        self._tick = 0

    @property
    def n_groups(self) -> int:
        return int(np.unique(self.g).size)

    def _index(self) -> int:
        """Renumber groups 0..n-1 after membership changes (so the per-frame work is on views)."""
        if self._dirty:
            act, pos = np.unique(self.g, return_inverse=True)
            n = act.size
            if act[-1] != n - 1:  # not compact: move the groups' state down
                self.gs[:n], self.gpinv[:n], self.gmask[:n] = self.gs[act], self.gpinv[act], self.gmask[act]
            self.g = pos.reshape(self.k).astype(np.int64)
            self._ng = n
            self._identity = n == self.k and bool(np.all(self.g == np.arange(self.k)))
            self._dirty = False
        return self._ng

    def _regroup(self, idx: np.ndarray, by_mask: bool) -> np.ndarray:
        """Move sensors idx to new groups (one per distinct mask, or one each); returns their group ids."""
        idx = np.asarray(idx, dtype=np.int64)
        keep = np.ones(self.k, dtype=bool)
        keep[idx] = False
        taken = np.zeros(self.k, dtype=bool)
        taken[self.g[keep]] = True
        free = np.flatnonzero(~taken)  # group ids no other sensor uses, ascending
        if by_mask:
            masks, which = _unique_rows(self.tmask[idx])
            ids = free[: masks.shape[0]]
            new = ids[which.reshape(idx.size)]
            self.gmask[ids] = masks
        else:
            new = free[: idx.size]
            self.gmask[new] = self.tmask[idx]
        self.g[idx] = new
        self._dirty = True
        return new

    def predict(self, phik: np.ndarray) -> np.ndarray:
        """phi_k . theta_k per sensor (centred: add c0 for pF)."""
        return np.einsum("kp,kp->k", phik, self.theta)

    def add(
        self,
        phi: np.ndarray,
        phik: np.ndarray,
        bins: np.ndarray,
        cell: np.ndarray,
        cc: np.ndarray,
        w: np.ndarray,
        slot: np.ndarray | None = None,
        x: np.ndarray | None = None,
        w_local: np.ndarray | None = None,
        pose_u: np.ndarray | None = None,
    ) -> None:
        """Add one frame's sample (centred c `cc`, pose bins, combination cell per sensor) with weight
        w (1 learn, 0 skip); `slot` (K,) is each sensor's local cell (-1: none) and `x` the basis
        inputs (u, extra) of the pose, summed per local cell for its centroid; `pose_u` (the pose in
        the fit's u) widens the learning sensors' boxes."""
        if slot is None or not self.n_local:
            slot = np.full(self.k, -1, dtype=np.int64)
        if x is None:
            x = np.zeros(self._ring_x.shape[1])
        wl = (
            w if w_local is None else w_local
        )  # the local cells' weight (bank: a reading above the fit counts less)
        if np.any(w):
            has = np.flatnonzero((slot >= 0) & (wl != 0))
            if has.size:
                s_, w_ = slot[has], wl[has]
                self.lc_n[has, s_] += w_
                self.lc_c[has, s_] += w_ * cc[has]
                self.lc_x[has, s_] += w_[:, None] * x[None, :]
            self._split_mixed(w)
            ng, pos = self._index(), self.g
            outer = np.outer(phi, phi)
            self.gc += outer
            wg = np.zeros(ng)
            wg[pos] = w  # uniform within a group
            skip = np.flatnonzero(wg == 0)
            if skip.size:
                self.gs[skip] += outer  # excluded samples: keep them out of G = gc - gs
            self.rc += phik * (w * cc)[:, None]
            phig = phi * self.gmask[:ng]
            pinv = self.gpinv[:ng]
            u = np.matmul(pinv, phig[:, :, None])[:, :, 0]  # (groups, P)
            scale = wg / (1.0 + np.einsum("gp,gp->g", phig, u))
            err = cc - np.einsum("kp,kp->k", phik, self.theta)  # a priori error (recursive LS)
            if self._identity:  # sensor k is group k: no gather needed
                self.theta += u * (scale * err)[:, None]
            else:
                self.theta += u[pos] * (scale[pos] * err)[:, None]
            buf = self._buf[:ng]
            np.einsum("gp,gq->gpq", u * scale[:, None], u, out=buf)  # faster than a broadcast multiply
            pinv -= buf
            self.n += w
            if pose_u is not None:
                learnt = np.broadcast_to((w > 0)[:, None], self.box[0].shape)
                np.minimum(self.box[0], pose_u, out=self.box[0], where=learnt)
                np.maximum(self.box[1], pose_u, out=self.box[1], where=learnt)
            self.hist[:, self._cols, bins] += w[:, None]
            self.cells[self._rows, cell] += w
        if self.ring_len:
            j = self._ring_pos
            self._ring_phi[j] = phi
            self._ring_w[j] = w
            self._ring_c[j] = cc
            self._ring_bin[j] = bins
            self._ring_cell[j] = cell
            self._ring_slot[j] = slot
            self._ring_wl[j] = wl
            self._ring_x[j] = x
            self._ring_pos = (j + 1) % self.ring_len
        self._refresh_some()

    def _split_mixed(self, w: np.ndarray) -> None:
        """Sensors not learning this frame leave groups whose other members learn (same G no more)."""
        size = np.bincount(self.g, minlength=self.k)
        wsum = np.bincount(self.g, weights=w, minlength=self.k)
        mixed = (wsum > 0) & (wsum < size)
        if not mixed.any():
            return
        out = np.flatnonzero(mixed[self.g] & (w == 0))
        old = self.g[out].copy()
        new = self._regroup(out, by_mask=False)
        self.gs[new] = self.gs[old]
        self.gpinv[new] = self.gpinv[old]
        # members of one old group stay together: merge each old group's leavers into one new group
        _, first = np.unique(old, return_index=True)
        _, which = np.unique(old, return_inverse=True)
        self.g[out] = new[first][which.reshape(out.size)]
        self._dirty = True

    def window(self, idx: np.ndarray) -> FitStats:
        """Sufficient statistics of the current growing window of sensors idx."""
        gd = self.gc[None] - self.gs[self.g[idx]]
        return FitStats(
            gd,
            self.rc[idx] - self.rs[idx],
            self.n[idx],
            self.hist[idx],
            self.cells[idx],
            self.lc_n[idx],
            self.lc_c[idx],
            self.lc_x[idx],
        )

    def split_off(self, idx: np.ndarray) -> FitStats:
        """Statistics of the window without its last ring_len samples (eq. 12: up to i_e^- = i - eps)."""
        st = self.window(idx)
        if self.ring_len and idx.size:
            w = self._ring_w[:, idx]  # (R, m)
            outer = self._ring_phi[:, :, None] * self._ring_phi[:, None, :]
            st.gd = st.gd - np.einsum("jm,jpq->mpq", w, outer)
            st.r = st.r - np.einsum("jm,jp->mp", w * self._ring_c[:, idx], self._ring_phi) * self.tmask[idx]
            st.n = st.n - w.sum(axis=0)
            st.hist = st.hist.copy()
            st.cells = st.cells.copy()
            rows = np.arange(idx.size)
            for j in range(self.ring_len):
                st.hist[:, self._cols, self._ring_bin[j]] -= w[j][:, None]
                st.cells[rows, self._ring_cell[j, idx]] -= w[j]
                sl = self._ring_slot[j, idx]
                wlj = self._ring_wl[j, idx]
                has = np.flatnonzero((sl >= 0) & (wlj != 0))
                if has.size:  # fancy indexing copied lc_*: these rows are this split's own
                    wj = wlj[has]
                    st.lc_n[has, sl[has]] -= wj
                    st.lc_c[has, sl[has]] -= wj * self._ring_c[j, idx[has]]
                    st.lc_x[has, sl[has]] -= wj[:, None] * self._ring_x[j][None, :]
        return st

    def solve(self, idx: np.ndarray, st: FitStats) -> tuple[np.ndarray, np.ndarray]:
        """Exact ridge solution theta = (G + ridge I)^-1 r and the inverse, for sensors idx."""
        tm = self.tmask[idx]
        g = st.gd * tm[:, :, None] * tm[:, None, :] + self.ridge * self.eye
        inv = np.linalg.inv(g)
        return np.einsum("mpq,mq->mp", inv, st.r), inv

    def cholesky(self, idx: np.ndarray, st: FitStats) -> np.ndarray:
        """Lower Cholesky factors of the masked G + ridge I of sensors idx (as `solve` builds it)."""
        tm = self.tmask[idx]
        return np.linalg.cholesky(st.gd * tm[:, :, None] * tm[:, None, :] + self.ridge * self.eye)

    def reset(self, idx: np.ndarray) -> None:
        """Start empty fits for sensors idx at this frame (the next `add` is their first sample)."""
        if not idx.size:
            return
        new = np.unique(self._regroup(idx, by_mask=True))  # same start, same mask: one group
        self.gs[new] = self.gc
        self.gpinv[new] = self.eye / self.ridge
        self.rs[idx] = self.rc[idx]
        self.theta[idx] = 0.0
        self.n[idx] = 0.0
        self.hist[idx] = 0.0
        self.cells[idx] = 0.0
        self.lc_n[idx] = 0.0
        self.lc_c[idx] = 0.0
        self.lc_x[idx] = 0.0
        self.box[0, idx], self.box[1, idx] = np.inf, -np.inf
        self._ring_w[:, idx] = 0.0
        self._ring_wl[:, idx] = 0.0

    def restore(
        self, idx: np.ndarray, st: FitStats, theta: np.ndarray, inv: np.ndarray, box: np.ndarray
    ) -> None:
        """Make the given statistics (and box (2, m, L)) the growing fits of sensors idx (the kept
        fit resumes)."""
        if not idx.size:
            return
        new = self._regroup(idx, by_mask=False)
        self.gs[new] = self.gc[None] - st.gd
        self.gpinv[new] = inv
        self.rs[idx] = self.rc[idx] - st.r
        self.theta[idx] = theta
        self.n[idx] = st.n
        self.hist[idx] = st.hist
        self.cells[idx] = st.cells
        self.lc_n[idx] = st.lc_n
        self.lc_c[idx] = st.lc_c
        self.lc_x[idx] = st.lc_x
        self.box[:, idx] = box
        self._ring_w[:, idx] = 0.0
        self._ring_wl[:, idx] = 0.0

    def rebase(self, a: np.ndarray, u_map: tuple[np.ndarray, np.ndarray]) -> None:
        """The basis changed to phi_new = A phi_old (`PoseBasis.observe`): carry the statistics over
        exactly (G -> A G A^T, r_k -> mask_k (A r_k): A maps a term only to terms on its own joints,
        so a sensor's masked terms stay its own), then re-solve every fit from them. `u_map` = (a, b)
        per joint, u_new = a u_old + b, for the local cells' summed inputs."""
        at = a.T
        self.gc = a @ self.gc @ at
        self.gs = a @ self.gs @ at
        self.rc = (self.rc @ at) * self.tmask
        self.rs = (self.rs @ at) * self.tmask
        self._ring_phi = self._ring_phi @ at
        nj = self.n_joints
        if self.n_local:
            ua, ub = u_map
            x = self.lc_x[:, :, :nj].astype(np.float64)
            self.lc_x[:, :, :nj] = x * ua + self.lc_n[:, :, None].astype(np.float64) * ub
        if self._ring_x.shape[1]:
            self._ring_x[:, :nj] = self._ring_x[:, :nj] * u_map[0] + u_map[1]
        self.box = self.box * u_map[0] + u_map[1]  # a > 0: the map keeps the order (inf stays inf)
        ng = self._index()
        rep = np.unique(self.g, return_index=True)[1]  # one member per group (groups are 0..ng-1)
        _, inv = self.solve(rep, self.window(rep))
        self.gpinv[:ng] = inv
        self.theta = np.einsum("kpq,kq->kp", self.gpinv[self.g], self.rc - self.rs)

    def _refresh_some(self, compiled: bool = False) -> None:
        """Re-solve a few sensors exactly from the statistics (bounds drift of the recursion).

        Every 16th frame, 16 x `refresh` sensors: one batched inverse per group among them amortises
        numpy's call overhead; the group's shared inverse is replaced by the exact one. `compiled`:
        by Cholesky in model/kernel.py (numpy's `inv` where a matrix is not positive definite).
        """
        self._tick = (self._tick + 1) % 16
        if self._tick:
            return
        lo = self._cursor
        step = 16 * self.refresh
        hi = min(lo + step, self.k)
        self._cursor = 0 if lo + step >= self.k else lo + step
        if compiled and kernel.refresh(lo, hi, self.g, self.gc, self.gs, self.tmask, self.ridge, self.gpinv):
            return
        idx = np.arange(lo, hi)
        groups, rep, pos = np.unique(self.g[idx], return_index=True, return_inverse=True)
        _, inv = self.solve(idx[rep], self.window(idx[rep]))
        self.gpinv[groups] = inv
        r = self.rc[idx] - self.rs[idx]
        self.theta[idx] = np.einsum("mpq,mq->mp", inv[pos.reshape(idx.size)], r)

    def state(self) -> dict[str, StateValue]:
        """Every array and scalar attribute (capskin.model.state; the scratch buffer left out)."""
        return object_state(self, skip=("_buf",))

    def load_state(self, state: Mapping[str, StateValue]) -> None:
        """Restore a `state()` of fits built alike; checked whole first (ValueError), then assigned."""
        load_object_state(self, state, skip=("_buf",))


# the arrays the compiled kernels read from the bank's arena (capskin.model.arena): assigning one
# (rebase, _index, load_state) copies into its storage, so the arena's view of it stays the state
slots(
    GrowingFits,
    (
        "tmask", "gc", "rc", "rs", "theta", "n", "hist", "cells", "box", "g", "gs", "gpinv", "gmask",
        "_ring_phi", "_ring_w", "_ring_c", "_ring_bin", "_ring_cell", "_ring_slot", "_ring_wl", "_ring_x",
    ),
)  # fmt: skip


def _unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """np.unique(rows, axis=0, return_inverse=True) for rows of 0/1 term masks, by one integer key
    per row (the first column most significant, so the same sorted order): the axis=0 form sorts a
    structured view, ~2 ms for 1024 sensors at a restart of all their candidates."""
    m, p = rows.shape
    if p > 52 or not np.all((rows == 0) | (rows == 1)):
        masks, which = np.unique(rows, axis=0, return_inverse=True)
        return masks, which.reshape(m)
    keys = rows @ 2.0 ** np.arange(p - 1, -1, -1)  # exact: distinct powers of two below 2^53
    _, first, which = np.unique(keys, return_index=True, return_inverse=True)
    return rows[first], which.reshape(m)


def seen(
    hist: np.ndarray,
    bins: np.ndarray,
    joint_masks: np.ndarray,
    inside: np.ndarray,
    min_seen: int,
    cells: np.ndarray,
    cell: np.ndarray,
) -> np.ndarray:
    """Whether each sensor's fit has seen this pose. Per joint: >= min_seen samples in the pose's
    bin, or in both neighbouring bins (interpolation is trusted, extrapolation past the data is not);
    and together: >= min_seen samples in the pose's joint-combination cell, or in one of its near
    cells (`PoseBasis.near_cells`; a pose whose joint values were each seen, but never at the same
    time, is not seen).

    Joints that do not move a sensor are ignored; a joint outside its range is never seen.
    """
    nb = hist.shape[2]
    cols = np.arange(hist.shape[1])
    own = hist[:, cols, bins] >= min_seen
    left = hist[:, cols, np.maximum(bins - 1, 0)] >= min_seen
    right = hist[:, cols, np.minimum(bins + 1, nb - 1)] >= min_seen
    between = left & right & (bins > 0)[None, :] & (bins < nb - 1)[None, :]
    ok = (own | between) & inside[None, :]
    near = cell.reshape(cells.shape[0], -1)  # (K,) the pose's cell, or (K, M) it and its near cells
    together = np.any(cells[np.arange(cells.shape[0])[:, None], near] >= min_seen, axis=1)
    return np.all(ok | ~joint_masks, axis=1) & together
