"""Counts <-> capacitance for one FDC2214 channel, from the constants the device sends in hello.

f_sensor = fin_sel * f_ref * raw / 2^28 (FDC2214 datasheet, DATA_CHx), c_total = 1 / (L (2 pi f)^2),
c_pf = c_total - c_tank: the electrode's capacitance, which the thresholds (paper eqs. 23-24) are on.
Capacitance rises as the count falls. Scalars give floats/ints, numpy arrays give arrays.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
import numpy.typing as npt

from capskin.protocol.messages import ChannelConfig

RAW_FULL_SCALE = (1 << 28) - 1
_TWO_28 = float(1 << 28)


def _f_sensor_hz(raw: float | np.ndarray, channel: ChannelConfig) -> float | np.ndarray:
    return channel.fin_sel * channel.f_ref_hz * raw / _TWO_28


@overload
def counts_to_pf(raw: int | float, channel: ChannelConfig) -> float: ...
@overload
def counts_to_pf(raw: npt.ArrayLike, channel: ChannelConfig) -> np.ndarray: ...
def counts_to_pf(raw, channel):
    """Electrode capacitance in pF of a raw 28-bit count (inf for raw 0: no oscillation)."""
    l_h = channel.l_nh * 1e-9
    c_tank_pf = channel.c_tank_ff * 1e-3
    if np.ndim(raw) == 0 and not isinstance(raw, np.ndarray):
        if raw <= 0:
            return math.inf
        w = 2.0 * math.pi * _f_sensor_hz(float(raw), channel)
        return 1e12 / (l_h * w * w) - c_tank_pf
    r = np.asarray(raw, dtype=np.float64)
    oscillating = r > 0
    # counts <= 0 computed as 1 then replaced by inf: no division by zero, so no np.errstate block
    w = 2.0 * np.pi * _f_sensor_hz(np.where(oscillating, r, 1.0), channel)
    return np.where(oscillating, 1e12 / (l_h * w * w), np.inf) - c_tank_pf


@overload
def pf_to_counts(c_pf: int | float, channel: ChannelConfig) -> int: ...
@overload
def pf_to_counts(c_pf: npt.ArrayLike, channel: ChannelConfig) -> np.ndarray: ...
def pf_to_counts(c_pf, channel):
    """The raw count (rounded, clipped to 0..2^28-1) the chip reports for electrode capacitance c_pf.

    Inverse of counts_to_pf: counts_to_pf(pf_to_counts(c)) is within one count's worth of c,
    i.e. |dc/draw| = 2 * c_total / raw.
    """
    l_h = channel.l_nh * 1e-9
    if isinstance(c_pf, (int, float)) and not isinstance(c_pf, bool):
        return _pf_to_counts_scalar(float(c_pf), l_h, channel)
    scalar = np.ndim(c_pf) == 0 and not isinstance(c_pf, np.ndarray)
    c_total_f = (np.asarray(c_pf, dtype=np.float64) + channel.c_tank_ff * 1e-3) * 1e-12
    if np.any(c_total_f <= 0):
        raise ValueError("pf_to_counts: electrode + tank capacitance must be positive")
    f_hz = 1.0 / (2.0 * np.pi * np.sqrt(l_h * c_total_f))
    raw = np.clip(np.rint(f_hz * _TWO_28 / (channel.fin_sel * channel.f_ref_hz)), 0, RAW_FULL_SCALE)
    return int(raw) if scalar else raw.astype(np.int64)


def _pf_to_counts_scalar(c_pf: float, l_h: float, channel: ChannelConfig) -> int:
    """pf_to_counts of one float in math instead of numpy (about 10x cheaper per call), the same
    IEEE operations in the same order: sqrt is correctly rounded and round() is half-to-even like
    np.rint, so the counts are identical (tested)."""
    c_total_f = (c_pf + channel.c_tank_ff * 1e-3) * 1e-12
    if c_total_f <= 0:
        raise ValueError("pf_to_counts: electrode + tank capacitance must be positive")
    f_hz = 1.0 / (2.0 * math.pi * math.sqrt(l_h * c_total_f))
    raw = round(f_hz * _TWO_28 / (channel.fin_sel * channel.f_ref_hz))
    return min(max(raw, 0), RAW_FULL_SCALE)


def pf_per_count(raw: int, channel: ChannelConfig) -> float:
    """Capacitance step of one count at raw (the resolution): |dc/draw| = 2 c_total / raw."""
    c_total_pf = counts_to_pf(raw, channel) + channel.c_tank_ff * 1e-3
    return 2.0 * c_total_pf / raw
