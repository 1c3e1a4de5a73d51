"""Device time -> host time: unwrap the 2^30 µs tick, estimate offset and drift from arrivals.

A frame stamped `t_us` on the board arrives at host time `t_host_s` = offset + (1 + drift) * t_dev_s
+ delay, with delay >= 0 and jittery (USB polling, scheduling). The drift is a least-squares slope
over a window of recent arrivals; the offset is the window's lower envelope (the least-delayed
frames), so the mapped time is when the frame was sampled, not when it was read.
"""

from __future__ import annotations

from collections import deque

import numpy as np

T_WRAP_US = 1 << 30  # device time wraps here (protocol/keys.toml t_wrap_us)
MAX_DRIFT = 2e-3  # crystals are good to ~100 ppm; anything past 2000 ppm is noise in the fit


class TickUnwrapper:
    """Turns wrapping `t_us` ticks into a continuous µs count (steps up to half the wrap either way)."""

    def __init__(self, wrap: int = T_WRAP_US) -> None:
        self.wrap = wrap
        self._last: int | None = None
        self._total = 0

    def reset(self) -> None:
        self._last = None
        self._total = 0

    def unwrap(self, t_us: int) -> int:
        if not 0 <= t_us < self.wrap:
            raise ValueError(f"t_us {t_us} is outside [0, {self.wrap})")
        if self._last is None:
            self._last, self._total = t_us, t_us
            return t_us
        step = (t_us - self._last) % self.wrap
        if step >= self.wrap // 2:
            step -= self.wrap  # a small step backwards (reordered or repeated stamp)
        self._last = t_us
        self._total += step
        return self._total

    @property
    def total_us(self) -> int:
        return self._total

    def peek(self, t_us: int) -> int | None:
        """What `unwrap(t_us)` would give, without moving on (None before the first tick)."""
        if self._last is None or not 0 <= t_us < self.wrap:
            return None
        step = (t_us - self._last) % self.wrap
        return self._total + (step - self.wrap if step >= self.wrap // 2 else step)


class DeviceClock:
    """Maps one board's device ticks onto host seconds; `reset()` after the board restarts.

    `own_time` True: the board's own time, anchored at its first frame's arrival, without the fit
    (a simulated board whose time is the simulation's, e.g. faster than the wall clock)."""

    def __init__(
        self, window: int = 256, refit_every: int = 16, wrap: int = T_WRAP_US, own_time: bool = False
    ) -> None:
        self.own_time = own_time
        self.unwrapper = TickUnwrapper(wrap)
        self._pairs: deque[tuple[float, float]] = deque(maxlen=window)
        self._refit_every = refit_every
        self._since_fit = 0
        self._dev0_s = 0.0  # the fit is centred here for numerical range
        self.offset_s = 0.0  # host time at device time dev0
        self.drift = 0.0  # host seconds per device second, minus 1
        self.n_updates = 0
        self._last_total: int | None = None
        self._last_out = 0.0

    def reset(self) -> None:
        self.unwrapper.reset()
        self._pairs.clear()
        self._since_fit = 0
        self.n_updates = 0
        self._last_total = None

    def update(self, t_us: int, t_host_s: float) -> float:
        """Record one arrival and return the frame's time in host seconds."""
        dev_s = self.unwrapper.unwrap(t_us) * 1e-6
        if self.own_time:
            if not self.n_updates:  # anchored once (and again after reset): no drift, no fit
                self._dev0_s, self.offset_s, self.drift = dev_s, t_host_s, 0.0
            self.n_updates += 1
            self._last_total = self.unwrapper.total_us
            return self.map_us(self._last_total)
        if not self._pairs:
            self._dev0_s = dev_s
        self._pairs.append((dev_s - self._dev0_s, t_host_s))
        self.n_updates += 1
        self._since_fit += 1
        if self.n_updates <= 8 or self._since_fit >= self._refit_every:
            self._fit()
        else:  # cheap envelope update between fits: a less-delayed frame lowers the offset
            d = dev_s - self._dev0_s
            self.offset_s = min(self.offset_s, t_host_s - (1.0 + self.drift) * d)
        total = self.unwrapper.total_us
        t = self.map_us(total)
        # a less-delayed frame lowers the offset; frames stay in order all the same (1 µs apart at least)
        if self._last_total is not None and total > self._last_total:
            t = max(t, self._last_out + 1e-6)
        self._last_total, self._last_out = total, t
        return t

    def _fit(self) -> None:
        self._since_fit = 0
        arr = np.asarray(self._pairs, dtype=np.float64)
        dev, host = arr[:, 0], arr[:, 1]
        drift = 0.0
        span = dev.max() - dev.min()
        if len(arr) >= 16 and span > 0.5:
            dc, hc = dev - dev.mean(), host - host.mean()
            slope = float(np.dot(dc, hc) / np.dot(dc, dc))
            drift = min(max(slope - 1.0, -MAX_DRIFT), MAX_DRIFT)
        self.drift = drift
        self.offset_s = float(np.min(host - (1.0 + drift) * dev))

    def peek(self, t_us: int) -> float | None:
        """Host seconds for a device time stamped on another message (e.g. reference_update), without
        adding it to the fit; None before the first sample frame."""
        total = self.unwrapper.peek(t_us)
        return None if total is None or not self.n_updates else self.map_us(total)

    def map_us(self, total_us: int) -> float:
        """Host seconds for an unwrapped device time in µs."""
        return self.offset_s + (1.0 + self.drift) * (total_us * 1e-6 - self._dev0_s)
