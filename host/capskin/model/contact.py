"""Host-side eqs. (1)-(4) with (23)-(24), and the firmware's contact debounce/hysteresis, for K sensors.

Where the host decides contact itself (moving, or its pose model in charge) it must not be more
trigger-happy than the device: a one-conversion interference spike would otherwise become a
contact. `ContactDebouncer` is the vectorised twin of `firmware/standstill.py` (DESIGN.md (b)):
contact needs `debounce` consecutive samples above touch, and clears only at or below
touch - hysteresis; a sample that is not usable holds the state (as the firmware does on STALE).
"""

from __future__ import annotations

import numpy as np

from capskin.model.arena import slots
from capskin.model.config import FusionConfig


def proximity_contact(
    c_pf: np.ndarray, base_pf: np.ndarray, cfg: FusionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (1)-(4) with (23)-(24), one sample: contact if c > base + touch, else proximity in 0..1."""
    with np.errstate(invalid="ignore"):
        contact = c_pf > base_pf + cfg.touch_offset_pf
        prox = np.clip((c_pf - base_pf) / cfg.max_offset_pf, 0.0, 1.0)
    prox = np.where(np.isfinite(prox), prox, 0.0)
    return contact, np.where(contact, 1.0, prox)


class ProximityDebouncer:
    """Proximity entry debounce (the field's "prox debounce in" / detect integration, 1-2 samples in
    CapTIvate, 2 in the STM32 touch library and ESP's proximity component): the reported level is
    the smallest of the last `samples` levels, so a one-conversion spike reads as nothing and a real
    rise is reported one sample later; a fall is reported at once."""

    def __init__(self, n_sensors: int, samples: int) -> None:
        self._last = np.zeros((max(samples - 1, 0), n_sensors))  # the previous samples' levels
        self._pos = 0

    def reset(self) -> None:
        """As built: no earlier levels (they read as 0)."""
        self._last[:] = 0.0
        self._pos = 0

    def update(self, prox: np.ndarray) -> np.ndarray:
        """Levels are clipped to 0..1; one that is not finite says nothing, so it is reported as 1
        (unknown is never "nothing near") and does not lower the levels after it."""
        lo, hi = prox.min(), prox.max()
        if 0.0 <= lo and hi <= 1.0:  # the usual case (NaN fails both): the levels as they are
            level, unknown = prox, None
        else:
            finite = np.isfinite(prox)
            level, unknown = np.where(finite, np.clip(prox, 0.0, 1.0), 1.0), ~finite
        if not self._last.shape[0]:
            return level
        out = np.minimum(level, self._last.min(axis=0))
        self._last[self._pos] = level
        self._pos = (self._pos + 1) % self._last.shape[0]
        return out if unknown is None else np.where(unknown, 1.0, out)


class ContactDebouncer:
    """Contact state per sensor with the device's debounce (samples) and hysteresis (pF)."""

    def __init__(self, n_sensors: int, cfg: FusionConfig) -> None:
        self.debounce = cfg.debounce_samples
        self.touch_pf = cfg.touch_offset_pf
        self.clear_pf = cfg.touch_offset_pf - cfg.hysteresis_pf_used
        self.run = np.zeros(n_sensors, dtype=np.int64)  # consecutive samples above touch (capped)
        self.state = np.zeros(n_sensors, dtype=bool)

    def reset(self) -> None:
        """As built: no contact, no run."""
        self.run[:] = 0
        self.state[:] = False

    def update(self, c_pf: np.ndarray, base_pf: np.ndarray, usable: np.ndarray) -> np.ndarray:
        """Contact after this sample; `usable` False, or a difference that is not finite, holds run
        and state (the sample says nothing)."""
        with np.errstate(invalid="ignore"):
            dc = c_pf - base_pf
            usable = usable & np.isfinite(dc)
            above = usable & (dc > self.touch_pf)
            clear = usable & ~(dc > self.touch_pf) & ~(dc > self.clear_pf)
        below = usable & ~above
        self.run = np.where(above, np.minimum(self.run + 1, self.debounce), np.where(below, 0, self.run))
        self.state = (self.state | (above & (self.run >= self.debounce))) & ~clear
        return self.state.copy()


# the compiled Fusion keeps these in its arena (capskin.model.arena): an assignment copies into them
slots(ContactDebouncer, ("run", "state"))
slots(ProximityDebouncer, ("_last",))
