"""Methods the scorer compares: capskin (the paper's method as built, through OfflinePipeline)
and two baselines: a fixed reference and a commercial-style long-term average with freeze.

Every method has `step(t_s, c_pf, angles_rad) -> Step`, one sample of every electrode at a time
(causal: no method sees the future or the truth).
"""

from __future__ import annotations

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


class PipelineMethod:
    """capskin itself: `capskin.model.offline.OfflinePipeline` (firmware standstill tracker in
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
    """The capskin method for a source; ImportError until the pose-model room's pipeline exists."""
    from capskin.model.offline import OfflinePipeline  # the pose-model room's module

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
}
