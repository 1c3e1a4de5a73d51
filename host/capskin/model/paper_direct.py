"""The paper's method implemented directly: keep all raw samples, refit every window every sample.

This is what eqs. (10)-(22) say read literally, with the same conventions as `PoseModelBank`
(a priori evaluation inside the box of the poses learnt, ridge in the current fit range's basis,
coverage, validity). It exists for two reasons: it is the oracle the incremental bank is tested
against (same decisions, same references), and the baseline the benchmark compares with. Memory
and time per sample grow with history; do not use it live.
"""

from __future__ import annotations

import numpy as np

from capskin.model.bank import EVENT_ADOPTED, EVENT_DRAW, EVENT_KEPT, EVENT_TRIGGER, ModelStep, PoseModelBank
from capskin.model.config import ModelConfig


class DirectPaperModel:
    """Same interface as PoseModelBank.update; windows are explicit lists of frame indices."""

    def __init__(self, n_sensors: int, n_joints: int, config: ModelConfig | None = None, **kw) -> None:
        probe = PoseModelBank(n_sensors, n_joints, config, **kw)  # same basis, masks, validation
        if probe.config.velocity_terms:
            raise ValueError("DirectPaperModel has no velocity terms; use the bank")
        self.config, self.basis, self.n_min = probe.config, probe.basis, probe.n_min
        self.k, self.p = n_sensors, probe.n_terms
        self.tmask = probe.fits.tmask
        self.q: list[np.ndarray | None] = []  # poses (phi is re-evaluated when the fit range grows)
        self.phi: list[np.ndarray] = []
        self.bins: list[np.ndarray] = []
        self.cells: list[np.ndarray] = []  # joint-combination cell per sensor per frame
        self.cc: list[np.ndarray] = []  # centred c per frame
        self.c0 = np.zeros(n_sensors)
        self.has_c0 = np.zeros(n_sensors, dtype=bool)
        # boxes of the poses learnt (on the grid, radians), as the bank keeps them: the growing fit's,
        # and the frozen fit's (the growing box when it was frozen; a kept fit resumes with it)
        self.box: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n_sensors
        self.old_box: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n_sensors
        self.win: list[list[int]] = [[] for _ in range(n_sensors)]  # growing window
        self.old: list[list[int]] = [[] for _ in range(n_sensors)]
        self.split = [False] * n_sensors
        self.gap = [0] * n_sensors
        self.scores = [[0, 0, 0] for _ in range(n_sensors)]
        self.i = 0

    def fit(self, k: int, window: list[int]) -> np.ndarray:
        """Ridge least squares over the raw samples of `window` (lstsq on the augmented system)."""
        lam = self.config.ridge
        rows = np.array([self.phi[j] for j in window]).reshape(len(window), self.p) * self.tmask[k]
        y = np.array([self.cc[j][k] for j in window])
        a = np.vstack([rows, np.sqrt(lam) * np.eye(self.p)])
        return np.linalg.lstsq(a, np.concatenate([y, np.zeros(self.p)]), rcond=None)[0]

    def _at(
        self, uf: np.ndarray | None, box: tuple[np.ndarray, np.ndarray] | None, phi: np.ndarray, k: int
    ) -> np.ndarray:
        """phi_k at the pose clipped to the box (phi_k if the box holds it on k's joints, or is None)."""
        if uf is None or box is None:
            return phi * self.tmask[k]
        lo, hi = self.basis.fit_u(box[0]), self.basis.fit_u(box[1])
        if not np.any(((uf < lo) | (uf > hi)) & self.basis.joint_masks[k]):
            return phi * self.tmask[k]
        return self.basis.features(np.clip(uf, lo, hi)) * self.tmask[k]

    def _low_leverage(self, k: int, window: list[int], phik: np.ndarray) -> bool:
        """n phi_k^T (G + ridge I)^-1 phi_k <= leverage_max * P_k over the window (off: True)."""
        cfg = self.config
        if cfg.leverage_max <= 0 or not window:
            return True
        rows = np.array([self.phi[j] for j in window]).reshape(len(window), self.p) * self.tmask[k]
        h = phik @ np.linalg.solve(rows.T @ rows + cfg.ridge * np.eye(self.p), phik)
        return bool(len(window) * h <= cfg.leverage_max * max(self.tmask[k].sum(), 1.0))

    def _seen(
        self, k: int, window: list[int], bins: np.ndarray, inside: np.ndarray, near: np.ndarray
    ) -> bool:
        nb = self.basis.bins
        counts = [sum(1 for j in window if self.cells[j][k] == c) for c in near[k]]
        if max(counts) < self.config.min_seen:
            return False  # the joints' values were never seen together (nor next to this cell)
        for joint in range(self.basis.n_joints):
            if not self.basis.joint_masks[k, joint]:
                continue
            here = int(bins[joint])
            count = [sum(1 for j in window if int(self.bins[j][joint]) == here + d) for d in (-1, 0, 1)]
            ok = [x >= self.config.min_seen for x in count]
            between = ok[0] and ok[2] and 0 < here < nb - 1
            if not inside[joint] or not (ok[1] or between):
                return False
        return True

    def update(
        self, c_pf, angles_rad, t_s: float | None = None, learn: bool | np.ndarray = True
    ) -> ModelStep:
        cfg, b, i = self.config, self.basis, self.i
        c = np.asarray(c_pf, dtype=np.float64)
        q = np.asarray(angles_rad, dtype=np.float64)
        pose_ok = bool(np.all(np.isfinite(q)))
        if pose_ok:
            u, inside = b.scale(q)
            bins, cell, near = b.bin_of(u), b.cell_of(u), b.near_cells(u)
            if b.observe(q) is not None:  # the fit range grew: every stored pose in the new basis
                self.phi = [np.zeros(self.p) if qj is None else b.features(b.fit_u(qj)) for qj in self.q]
            uf = b.fit_u(q)
            phi = b.features(uf)
        else:
            phi, bins, inside = np.zeros(self.p), np.zeros(b.n_joints, np.int64), np.zeros(b.n_joints, bool)
            uf = None
            cell = np.zeros(self.k, np.int64)
            near = cell[:, None]
        with np.errstate(invalid="ignore"):
            valid = pose_ok & np.isfinite(c) & (np.abs(c) <= cfg.c_limit_pf)
        first = valid & ~self.has_c0
        self.c0[first] = c[first]
        self.has_c0 |= first
        out = {n: np.zeros(self.k) for n in ("ref", "cand")}
        flags = {n: np.zeros(self.k, dtype=bool) for n in ("ready", "seen", "arb")}
        ints = {n: np.zeros(self.k, dtype=np.int64) for n in ("n_fit", "n_cand", "so", "sn", "sd")}
        event = np.zeros(self.k, dtype=np.int8)
        learnt = np.zeros(self.k, dtype=bool)
        learn_k = np.broadcast_to(np.asarray(learn, dtype=bool), (self.k,))
        for k in range(self.k):
            ck = c[k] if valid[k] else self.c0[k]
            # eq. (10), refitted from raw samples, a priori at the pose clipped to the fit's box
            g = self.c0[k] + self._at(uf, self.box[k], phi, k) @ self.fit(k, self.win[k])
            split = self.split[k]
            o = self.c0[k] + self._at(uf, self.old_box[k], phi, k) @ self.fit(k, self.old[k]) if split else g
            ref_win = self.old[k] if split else self.win[k]
            out["ref"][k] = o if split else g
            out["cand"][k] = g if (split and self.gap[k] == 0 and self.win[k]) else out["ref"][k]
            flags["ready"][k] = len(ref_win) >= self.n_min
            phik = phi * self.tmask[k]
            flags["seen"][k] = self._seen(k, ref_win, bins, inside, near) and self._low_leverage(
                k, ref_win, phik
            )
            flags["arb"][k] = split
            ints["n_fit"][k] = len(ref_win)
            ints["n_cand"][k] = len(self.win[k]) if split and self.gap[k] == 0 else 0
            sc = self.scores[k]
            if split and self.gap[k] == 0 and self.win[k] and valid[k]:
                d_old, d_new = abs(o - ck), abs(g - ck)  # eqs. (14), (15)
                if d_new > d_old and cfg.beta_pf > d_old:  # eqs. (16)-(18)
                    sc[0] += 1
                elif d_old > d_new and cfg.beta_pf > d_new:  # eqs. (19)-(21)
                    sc[1] += 1
                else:  # eq. (22)
                    sc[2] += 1
            ints["so"][k], ints["sn"][k], ints["sd"][k] = sc
            if split and self.gap[k] > 0:
                self.gap[k] -= 1
                if self.gap[k] == 0:
                    self.win[k], self.box[k] = [], None
            trig = (
                not split
                and valid[k]
                and len(self.win[k]) >= self.n_min
                and self._seen(k, self.win[k], bins, inside, near)
                and self._low_leverage(k, self.win[k], phi * self.tmask[k])
                and abs(ck - g) > cfg.beta_pf  # eq. (11)
            )
            if trig:  # eqs. (12)-(13)
                self.old[k] = [j for j in self.win[k] if j <= i - cfg.epsilon]
                self.old_box[k] = self.box[k]
                self.split[k], self.gap[k], self.scores[k] = True, cfg.epsilon, [0, 0, 0]
                event[k] = EVENT_TRIGGER
            elif sc[1] > cfg.gamma:
                self.split[k], self.scores[k], event[k] = False, [0, 0, 0], EVENT_ADOPTED
            elif sc[0] > cfg.gamma:
                self.win[k], self.split[k], self.scores[k] = list(self.old[k]), False, [0, 0, 0]
                self.box[k] = self.old_box[k]
                event[k] = EVENT_KEPT
            elif sc[2] > cfg.gamma:
                self.win[k], self.box[k], self.scores[k], event[k] = [], None, [0, 0, 0], EVENT_DRAW
            # a rise above the trusted fit is learnt on every rise_every-th frame only (bank.py)
            slow = (
                cfg.rise_band_pf > 0
                and cfg.rise_every > 1
                and i % cfg.rise_every != 0
                and not split
                and valid[k]
                and flags["ready"][k]
                and flags["seen"][k]
                and ck - g > cfg.rise_band_pf
            )
            learnt[k] = learn_k[k] and valid[k] and not (self.split[k] and self.gap[k] > 0) and not slow
        for k in np.flatnonzero(learnt):
            self.win[k].append(i)
            qg = b.on_grid(q)
            box = self.box[k]
            self.box[k] = (qg, qg) if box is None else (np.minimum(box[0], qg), np.maximum(box[1], qg))
        self.q.append(q.copy() if pose_ok else None)
        self.phi.append(phi)
        self.bins.append(bins)
        self.cells.append(cell)
        self.cc.append(np.where(valid, c - self.c0, 0.0))
        self.i += 1
        return ModelStep(
            ref_pf=out["ref"],
            candidate_pf=out["cand"],
            valid=valid,
            ready=flags["ready"],
            seen=flags["seen"],
            arbitrating=flags["arb"],
            n_fit=ints["n_fit"],
            n_candidate=ints["n_cand"],
            score_old=ints["so"],
            score_new=ints["sn"],
            score_draw=ints["sd"],
            event=event,
            pose_ok=pose_ok,
        )
