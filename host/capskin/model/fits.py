"""Batched incremental ridge least squares: one growing fit per sensor, updated for all K at once.

Each sensor has one fit that grows with new samples (the active fit f_{k;i_s,i} of eq. (10), or
the candidate f_{k;i_e^+,i} of eq. (15) while arbitrating). Two forms are kept:

* sufficient statistics (the truth): G = sum phi phi^T and r = sum phi (c - c0) over the window.
  phi is shared by all sensors (same pose), so G is one cumulative P x P sum `Gc` minus a
  per-sensor offset `S`; r is a per-sensor cumulative sum minus an offset. Memory does not grow
  with history, and any window is "cumulative now minus offset".
* the recursive (Sherman-Morrison) inverse Pinv = (G + ridge I)^-1 and coefficients theta, so that
  a frame costs O(K P^2) with no solve. A few sensors per frame are re-solved exactly from the
  statistics (round robin) so rounding in the recursion cannot drift.

A ring of the last epsilon-1 samples' contributions lets `split_off` return the statistics of the
window ending at i_e^- = i - epsilon (eq. 12) without any raw history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class FitStats:
    """Sufficient statistics of one fit per listed sensor (rows follow the index they came from)."""

    gd: np.ndarray  # (m, P, P) sum of phi phi^T, unmasked
    r: np.ndarray  # (m, P) sum of phi_k (c - c0), masked
    n: np.ndarray  # (m,) samples
    hist: np.ndarray  # (m, L, B) samples per coverage bin per joint


class GrowingFits:
    """The growing fit of every sensor; all methods act on all K sensors or on an index subset."""

    def __init__(
        self, term_mask: np.ndarray, n_joints: int, bins: int, ridge: float, ring_len: int, refresh: int
    ) -> None:
        self.tmask = term_mask.astype(np.float64)  # (K, P)
        k, p = self.tmask.shape
        self.k, self.p, self.n_joints, self.bins = k, p, n_joints, bins
        self.ridge = ridge
        self.eye = np.eye(p)
        self.gc = np.zeros((p, p))  # cumulative sum phi phi^T since start (shared)
        self.rc = np.zeros((k, p))  # cumulative sum phi_k (c - c0) since start
        self.s = np.zeros((k, p, p))  # window G = gc - s
        self.rs = np.zeros((k, p))  # window r = rc - rs
        self.pinv = np.broadcast_to(self.eye / ridge, (k, p, p)).copy()
        self.theta = np.zeros((k, p))
        self.n = np.zeros(k)
        self.hist = np.zeros((k, n_joints, bins))
        self._buf = np.empty((k, p, p))
        self._cols = np.arange(n_joints)
        self.ring_len = ring_len
        self._ring_phi = np.zeros((ring_len, p))
        self._ring_w = np.zeros((ring_len, k))
        self._ring_c = np.zeros((ring_len, k))
        self._ring_bin = np.zeros((ring_len, n_joints), dtype=np.int64)
        self._ring_pos = 0
        self.refresh = refresh if refresh > 0 else max(1, math.ceil(k / 256))
        self._cursor = 0
        self._tick = 0

    def predict(self, phik: np.ndarray) -> np.ndarray:
        """phi_k . theta_k per sensor (centred: add c0 for pF)."""
        return np.einsum("kp,kp->k", phik, self.theta)

    def add(self, phi: np.ndarray, phik: np.ndarray, bins: np.ndarray, cc: np.ndarray, w: np.ndarray) -> None:
        """Add one frame's sample (centred c `cc`) to the fits with weight w (1 learn, 0 skip)."""
        if np.any(w):
            outer = np.outer(phi, phi)
            self.gc += outer
            skip = np.flatnonzero(w == 0)
            if skip.size:
                self.s[skip] += outer  # excluded samples: keep them out of G = gc - s
            self.rc += phik * (w * cc)[:, None]
            u = np.matmul(self.pinv, phik[:, :, None])[:, :, 0]
            scale = w / (1.0 + np.einsum("kp,kp->k", phik, u))
            err = cc - np.einsum("kp,kp->k", phik, self.theta)  # a priori error (recursive LS)
            self.theta += u * (scale * err)[:, None]
            us = u * scale[:, None]
            np.einsum("kp,kq->kpq", us, u, out=self._buf)  # faster than a broadcast multiply here
            self.pinv -= self._buf
            self.n += w
            self.hist[:, self._cols, bins] += w[:, None]
        if self.ring_len:
            j = self._ring_pos
            self._ring_phi[j] = phi
            self._ring_w[j] = w
            self._ring_c[j] = cc
            self._ring_bin[j] = bins
            self._ring_pos = (j + 1) % self.ring_len
        self._refresh_some()

    def window(self, idx: np.ndarray) -> FitStats:
        """Sufficient statistics of the current growing window of sensors idx."""
        return FitStats(self.gc[None] - self.s[idx], self.rc[idx] - self.rs[idx], self.n[idx], self.hist[idx])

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
            for j in range(self.ring_len):
                st.hist[:, self._cols, self._ring_bin[j]] -= w[j][:, None]
        return st

    def solve(self, idx: np.ndarray, st: FitStats) -> tuple[np.ndarray, np.ndarray]:
        """Exact ridge solution theta = (G + ridge I)^-1 r and the inverse, for sensors idx."""
        tm = self.tmask[idx]
        g = st.gd * tm[:, :, None] * tm[:, None, :] + self.ridge * self.eye
        inv = np.linalg.inv(g)
        return np.einsum("mpq,mq->mp", inv, st.r), inv

    def reset(self, idx: np.ndarray) -> None:
        """Start empty fits for sensors idx at this frame (the next `add` is their first sample)."""
        self.s[idx] = self.gc
        self.rs[idx] = self.rc[idx]
        self.pinv[idx] = self.eye / self.ridge
        self.theta[idx] = 0.0
        self.n[idx] = 0.0
        self.hist[idx] = 0.0
        self._ring_w[:, idx] = 0.0

    def restore(self, idx: np.ndarray, st: FitStats, theta: np.ndarray, inv: np.ndarray) -> None:
        """Make the given statistics the growing fits of sensors idx (the kept fit resumes)."""
        self.s[idx] = self.gc[None] - st.gd
        self.rs[idx] = self.rc[idx] - st.r
        self.pinv[idx] = inv
        self.theta[idx] = theta
        self.n[idx] = st.n
        self.hist[idx] = st.hist
        self._ring_w[:, idx] = 0.0

    def _refresh_some(self) -> None:
        """Re-solve a few sensors exactly from the statistics (bounds drift of the recursion).

        Every 16th frame, 16 x `refresh` sensors: one batched inverse amortises numpy's call overhead.
        """
        self._tick = (self._tick + 1) % 16
        if self._tick:
            return
        lo = self._cursor
        step = 16 * self.refresh
        idx = np.arange(lo, min(lo + step, self.k))
        self._cursor = 0 if lo + step >= self.k else lo + step
        theta, inv = self.solve(idx, self.window(idx))
        self.theta[idx] = theta
        self.pinv[idx] = inv


def seen(hist: np.ndarray, bins: np.ndarray, joint_masks: np.ndarray, inside: np.ndarray, min_seen: int):
    """Whether each sensor's fit has seen this pose: per joint, >= min_seen samples in the pose's bin,
    or in both neighbouring bins (interpolation is trusted, extrapolation past the data is not).

    Joints that do not move a sensor are ignored; a joint outside its range is never seen.
    """
    nb = hist.shape[2]
    cols = np.arange(hist.shape[1])
    own = hist[:, cols, bins] >= min_seen
    left = hist[:, cols, np.maximum(bins - 1, 0)] >= min_seen
    right = hist[:, cols, np.minimum(bins + 1, nb - 1)] >= min_seen
    between = left & right & (bins > 0)[None, :] & (bins < nb - 1)[None, :]
    ok = (own | between) & inside[None, :]
    return np.all(ok | ~joint_masks, axis=1)
