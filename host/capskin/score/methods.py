"""Methods the scorer compares: capskin (the paper's method as built, through OfflinePipeline)
and baselines: a fixed reference, a commercial-style long-term average with freeze, and the
paper's pose model read directly (`PaperDirect`).

Every method has `step(t_s, c_pf, angles_rad) -> Step`, one sample of every electrode at a time
(causal: no method sees the future or the truth).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

MAX_OFFSET_PF = 0.5  # paper eq. 23: c_max = base + 0.5 pF
TOUCH_OFFSET_PF = 1.0  # paper eq. 24: c_touch = base + 1.0 pF


@dataclass(frozen=True)
class Step:
    """One method's output for one sample; base_pf is NaN while it has no reference."""

    base_pf: np.ndarray
    proximity: np.ndarray  # level 0..1 (paper eq. 4)
    contact: np.ndarray  # bool
    mode: tuple[str, ...] = ()
    degraded: np.ndarray | None = None


class Method(Protocol):
    name: str

    def step(self, t_s: float, c_pf: np.ndarray, angles_rad: np.ndarray) -> Step: ...


def decide(c_pf: np.ndarray, base_pf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Paper eqs. (3)-(4) with the Table I offsets: contact above touch, else a clipped level."""
    with np.errstate(invalid="ignore"):
        contact = c_pf > base_pf + TOUCH_OFFSET_PF
        level = np.clip((c_pf - base_pf) / MAX_OFFSET_PF, 0.0, 1.0)
    level = np.where(np.isfinite(base_pf), level, 0.0)
    return level, contact & np.isfinite(base_pf)


class FixedReference:
    """The reference is the mean of the first `init_s` seconds and never changes."""

    name = "fixed"

    def __init__(self, k: int, init_s: float = 2.0) -> None:
        self.init_s = init_s
        self._sum = np.zeros(k)
        self._n = 0
        self._t0: float | None = None
        self._base = np.full(k, np.nan)

    def step(self, t_s: float, c_pf: np.ndarray, angles_rad: np.ndarray) -> Step:
        if self._t0 is None:
            self._t0 = t_s
        if t_s - self._t0 < self.init_s:
            self._sum += c_pf
            self._n += 1
        elif np.isnan(self._base[0]) and self._n:
            self._base = self._sum / self._n
        level, contact = decide(c_pf, self._base)
        return Step(self._base.copy(), level, contact, ("fixed",) * len(c_pf))


class LongTermAverage:
    """Commercial-style baseline (baseline survey: CapTIvate LTA, QTouch drift hold, STM ECS):

    - a first-order IIR `base += (c - base) / 2**beta` per sample, beta = 7 (CapTIvate's
      default and recommended strength);
    - frozen per electrode while it reports proximity (level >= freeze_level) or contact
      (CapTIvate element halt), and for `hold_s` after the last detection (QTouch drift hold 4 s);
    - initialised from the mean of the first `init_s` seconds.
    It knows nothing of the pose: that is what the comparison shows.
    """

    name = "lta"

    def __init__(
        self, k: int, beta: int = 7, freeze_level: float = 0.1, hold_s: float = 4.0, init_s: float = 2.0
    ) -> None:
        self.gain = 1.0 / 2**beta
        self.freeze_level = freeze_level
        self.hold_s = hold_s
        self._init = FixedReference(k, init_s)
        self._base = np.full(k, np.nan)
        self._last_detect_s = np.full(k, -np.inf)

    def step(self, t_s: float, c_pf: np.ndarray, angles_rad: np.ndarray) -> Step:
        if np.isnan(self._base[0]):
            self._base = self._init.step(t_s, c_pf, angles_rad).base_pf.copy()
        level, contact = decide(c_pf, self._base)
        detect = (level >= self.freeze_level) | contact
        self._last_detect_s[detect] = t_s
        frozen = detect | (t_s - self._last_detect_s < self.hold_s)
        out = Step(self._base.copy(), level, contact, tuple("frozen" if f else "tracking" for f in frozen))
        if np.all(np.isfinite(self._base)):
            self._base = np.where(frozen, self._base, self._base + (c_pf - self._base) * self.gain)
        return out


def monomials(n_joints: int, degree: int) -> np.ndarray:
    """Exponents (P x L) of every monomial of total degree <= degree in L variables."""
    combos = [e for e in itertools.product(range(degree + 1), repeat=n_joints) if sum(e) <= degree]
    return np.array(sorted(combos, key=lambda e: (sum(e), e)), dtype=np.int64).reshape(-1, n_joints)


class PaperDirect:
    """The paper's pose model read directly (eqs. (10)-(22)), as a new user would write it: plain
    least squares of the degree-4 polynomial in the joint angles in radians, no ridge, no
    conditioning, no coverage test, no standstill tracker; the reference is the fit of the window
    in charge, decisions by eqs. (3)-(4). The window's sums (G, r) make each refit exact and cheap;
    the minimum-norm solution where the poses do not determine the fit yet (`_fit`).
    gamma and epsilon keep the paper's times (7.5 s, 1.5 s: Table I at 0.15 s sampling)."""

    name = "paper"

    def __init__(
        self,
        k: int,
        n_joints: int,
        period_s: float,
        degree: int = 4,
        beta_pf: float = 0.5,
        gamma_s: float = 7.5,
        epsilon_s: float = 1.5,
    ) -> None:
        self.exps = monomials(n_joints, degree)
        self.p = len(self.exps)
        self.beta_pf = beta_pf
        self.gamma = max(1, round(gamma_s / period_s))
        self.epsilon = max(1, round(epsilon_s / period_s))
        self.n_min = 2 * self.p
        self.k = k
        self.c0 = np.full(k, np.nan)
        z = (k, self.p)
        self.g_win, self.r_win, self.n_win = np.zeros((*z, self.p)), np.zeros(z), np.zeros(k, np.int64)
        self.g_old, self.r_old, self.n_old = np.zeros((*z, self.p)), np.zeros(z), np.zeros(k, np.int64)
        self.theta_old = np.zeros(z)  # the old window is frozen while it is in charge: fitted once
        self.recent: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # last epsilon (phi, c, learnt)
        self.split = np.zeros(k, dtype=bool)
        self.gap = np.zeros(k, np.int64)
        self.scores = np.zeros((k, 3), np.int64)  # old, new, draw

    def _fit(self, g: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Least squares from the window sums, columns scaled to unit diagonal first (as a least
        squares solver scales them; the solution is the same where the poses determine the fit):
        the normal equations where they are positive definite, else the pseudo-inverse solution."""
        d = np.sqrt(np.maximum(np.einsum("kii->ki", g), 0.0))  # removing samples can leave -0
        d = np.where(d > 0, d, 1.0)
        gs, rs = g / (d[:, :, None] * d[:, None, :]), r / d
        try:
            np.linalg.cholesky(gs)
            theta = np.linalg.solve(gs, rs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            theta = np.einsum("kij,kj->ki", np.linalg.pinv(gs, rcond=1e-12, hermitian=True), rs)
        return theta / d

    def step(self, t_s: float, c_pf: np.ndarray, angles_rad: np.ndarray) -> Step:
        c = np.asarray(c_pf, dtype=float)
        q = np.asarray(angles_rad, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(c))):
            nan = np.full(self.k, np.nan)
            return Step(nan, np.zeros(self.k), np.zeros(self.k, dtype=bool), ("paused",) * self.k)
        first = np.isnan(self.c0)
        self.c0[first] = c[first]
        y = c - self.c0
        phi = np.prod(q[None, :] ** self.exps, axis=1)
        g = self._fit(self.g_win, self.r_win) @ phi  # eq. (10), a priori
        o = np.where(self.split, self.theta_old @ phi, g)
        ref = np.where(self.split, o, g)
        n_ref = np.where(self.split, self.n_old, self.n_win)
        base = np.where(n_ref >= self.n_min, ref + self.c0, np.nan)
        level, contact = decide(c, base)
        modes = tuple(
            "arbitrating" if s else ("moving" if n >= self.n_min else "learning")
            for s, n in zip(self.split, n_ref, strict=True)
        )
        scoring = self.split & (self.gap == 0) & (self.n_win > 0)
        d_old, d_new = np.abs(o - y), np.abs(g - y)  # eqs. (14), (15)
        old_wins = scoring & (d_new > d_old) & (self.beta_pf > d_old)  # eqs. (16)-(18)
        new_wins = scoring & ~old_wins & (d_old > d_new) & (self.beta_pf > d_new)  # eqs. (19)-(21)
        self.scores[:, 0] += old_wins
        self.scores[:, 1] += new_wins
        self.scores[:, 2] += scoring & ~old_wins & ~new_wins  # eq. (22)
        ending = self.split & (self.gap > 0)
        self.gap[ending] -= 1
        restart = ending & (self.gap == 0)  # the new window starts after the gap
        self.g_win[restart], self.r_win[restart], self.n_win[restart] = 0.0, 0.0, 0
        trig = ~self.split & (self.n_win >= self.n_min) & (np.abs(y - g) > self.beta_pf)  # eq. (11)
        for k in np.flatnonzero(trig):  # eqs. (12)-(13): the old window without the last epsilon
            self.g_old[k], self.r_old[k], self.n_old[k] = self.g_win[k], self.r_win[k], self.n_win[k]
            for p_j, c_j, l_j in self.recent[-self.epsilon :]:
                if l_j[k]:
                    self.g_old[k] -= np.outer(p_j, p_j)
                    self.r_old[k] -= p_j * c_j[k]
                    self.n_old[k] -= 1
        if trig.any():
            self.theta_old[trig] = self._fit(self.g_old[trig], self.r_old[trig])
        self.split |= trig
        self.gap[trig] = self.epsilon
        self.scores[trig] = 0
        adopted = ~trig & (self.scores[:, 1] > self.gamma)
        kept = ~trig & ~adopted & (self.scores[:, 0] > self.gamma)
        draw = ~trig & ~adopted & ~kept & (self.scores[:, 2] > self.gamma)
        self.split[adopted | kept] = False
        for k in np.flatnonzero(kept):
            self.g_win[k], self.r_win[k], self.n_win[k] = self.g_old[k], self.r_old[k], self.n_old[k]
        self.g_win[draw], self.r_win[draw], self.n_win[draw] = 0.0, 0.0, 0
        self.scores[adopted | kept | draw] = 0
        learnt = ~(self.split & (self.gap > 0))
        self.g_win[learnt] += np.outer(phi, phi)
        self.r_win[learnt] += phi[None, :] * y[learnt, None]
        self.n_win[learnt] += 1
        self.recent.append((phi, y, learnt))
        del self.recent[: -self.epsilon]
        return Step(base, level, contact, modes)


class PipelineMethod:
    """capskin itself: `capskin.pipeline.offline.OfflinePipeline` (firmware standstill tracker in
    process, then the host Fusion). Built from the source's metadata."""

    name = "capskin"

    def __init__(self, pipeline: Any) -> None:
        self._pipeline = pipeline

    def step(self, t_s: float, c_pf: np.ndarray, angles_rad: np.ndarray) -> Step:
        d = self._pipeline.step(t_s, c_pf, angles_rad)
        valid = np.asarray(getattr(d, "base_valid", np.ones(len(c_pf), dtype=bool)), dtype=bool)
        return Step(
            base_pf=np.where(valid, np.asarray(d.base_pf, dtype=float), np.nan),  # untrusted: none
            proximity=np.asarray(d.proximity, dtype=float),
            contact=np.asarray(d.contact, dtype=bool),
            mode=tuple(str(m) for m in getattr(d, "mode", ())),
            degraded=np.asarray(d.degraded, dtype=bool) if hasattr(d, "degraded") else None,
        )


def capskin_method(source: Any) -> Method:
    """The capskin method for a source: the OfflinePipeline (capskin.pipeline) on its metadata."""
    from capskin.pipeline.offline import OfflinePipeline

    pipeline = OfflinePipeline(
        sensor_names=list(source.electrode_names),
        joint_names=list(source.joint_names),
        period_s=source.period_s,
    )
    return PipelineMethod(pipeline)


MethodFactory = Callable[[Any], Method]
METHODS: dict[str, MethodFactory] = {
    "capskin": capskin_method,
    "fixed": lambda src: FixedReference(len(src.electrode_names)),
    "lta": lambda src: LongTermAverage(len(src.electrode_names)),
    "paper": lambda src: PaperDirect(len(src.electrode_names), len(src.joint_names), src.period_s),
}
