"""pF <-> counts for all of a board's channels in one compiled call (numba): OfflinePipeline's rows
and the live DeviceView's frames.

`protocol.units.pf_to_counts` / `counts_to_pf` on arrays cost ~10 µs a frame each at 4 channels
(about ten numpy calls, `np.clip` alone ~3 µs); OfflinePipeline calls both every row, DeviceView
one every frame. These kernels are the same IEEE operations in the same order (no fast-math: LLVM
fuses nothing), so the counts and capacitances are the numpy functions' bit for bit
(tests/host/pipeline/test_counts_kernel.py, test_device_view.py).
"""

from __future__ import annotations

import numba
import numpy as np

from capskin.protocol.messages import ChannelConfig
from capskin.protocol.units import RAW_FULL_SCALE

_TWO_28 = float(1 << 28)


def channel_table(channels: ChannelConfig) -> np.ndarray:
    """(4, K) int64: rows l_nh, c_tank_ff, f_ref_hz, fin_sel of `device_view.channel_arrays`' result
    (the kernels' one `consts` argument: each argument costs numba's dispatch ~0.1 us a call)."""
    return np.stack((channels.l_nh, channels.c_tank_ff, channels.f_ref_hz, channels.fin_sel)).astype(np.int64)


@numba.njit(cache=True, error_model="numpy")
def to_counts(c_pf, consts, raw, fresh):  # noqa: ANN001, ANN201
    """Per channel: `fresh` where c_pf is finite and above -c_tank (a conversion this period), and
    there raw = pf_to_counts(c_pf); elsewhere raw keeps its last count. Returns False if a fresh
    capacitance gives no positive total (pf_to_counts raises then; the caller does). `consts`:
    `channel_table`."""
    l_nh, c_tank_ff, f_ref_hz, fin_sel = consts[0], consts[1], consts[2], consts[3]
    ok = True
    for j in range(c_pf.shape[0]):
        c = c_pf[j]
        fresh[j] = np.isfinite(c) and c + c_tank_ff[j] * 1e-3 > 0
        if not fresh[j]:
            continue
        c_total_f = (c + c_tank_ff[j] * 1e-3) * 1e-12
        if c_total_f <= 0:
            ok = False
            continue
        l_h = l_nh[j] * 1e-9
        f_hz = 1.0 / (2.0 * np.pi * np.sqrt(l_h * c_total_f))
        r = np.rint(f_hz * _TWO_28 / float(fin_sel[j] * f_ref_hz[j]))
        raw[j] = int(min(max(r, 0.0), float(RAW_FULL_SCALE)))
    return ok


@numba.njit(cache=True, error_model="numpy")
def _pf(count, l_nh, c_tank_ff, f_ref_hz, fin_sel):  # noqa: ANN001, ANN202
    """counts_to_pf of one count > 0 (its array path, one element)."""
    w = 2.0 * np.pi * (float(fin_sel * f_ref_hz) * float(count) / _TWO_28)
    return 1e12 / (l_nh * 1e-9 * w * w) - c_tank_ff * 1e-3


@numba.njit(cache=True, error_model="numpy")
def to_pf(raw, base, fresh, l_nh, c_tank_ff, f_ref_hz, fin_sel, seen_pf, base_pf):  # noqa: ANN001, ANN201
    """seen_pf = counts_to_pf(raw) where fresh and raw > 0, base_pf = counts_to_pf(base) where
    base > 0; NaN elsewhere (no conversion, no reference)."""
    for j in range(raw.shape[0]):
        seen_pf[j] = base_pf[j] = np.nan
        if fresh[j] and raw[j] > 0:
            seen_pf[j] = _pf(raw[j], l_nh[j], c_tank_ff[j], f_ref_hz[j], fin_sel[j])
        if base[j] > 0:
            base_pf[j] = _pf(base[j], l_nh[j], c_tank_ff[j], f_ref_hz[j], fin_sel[j])


@numba.njit(cache=True, error_model="numpy")
def _flag_rows(flag, masks, bits, s):  # noqa: ANN001, ANN202
    """bits[r, s] = flag & masks[r] != 0 (policy.device_result's flag rows, one sensor); bits[0, s]."""
    for r in range(masks.shape[0]):
        bits[r, s] = (flag & masks[r]) != 0
    return bits[0, s]


@numba.njit(cache=True, error_model="numpy")
def view(frame, idx, l_nh, c_tank_ff, f_ref_hz, fin_sel, prox_scale, masks, out, flags, bits):  # noqa: ANN001, ANN201
    """DeviceView of one frame (rows raw, base, prox, flags per channel) for the sensors' channels
    `idx` (constants per sensor): out rows c_pf (inf for raw <= 0: no oscillation), base_pf (NaN for
    base <= 0: no reference yet), prox 0..1 (the wire allows up to 0xFFFF), base_pf where flag bit
    masks[0] is set (NaN elsewhere); flags as sent; bits[r] = flags & masks[r] != 0 (the flag rows
    policy.device_result makes, here with the frame instead of in numpy calls)."""
    for s in range(idx.shape[0]):
        ch = idx[s]
        raw, base = frame[0, ch], frame[1, ch]
        out[0, s] = _pf(raw, l_nh[s], c_tank_ff[s], f_ref_hz[s], fin_sel[s]) if raw > 0 else np.inf
        out[1, s] = _pf(base, l_nh[s], c_tank_ff[s], f_ref_hz[s], fin_sel[s]) if base > 0 else np.nan
        out[2, s] = min(frame[2, ch], prox_scale) / prox_scale
        flags[s] = frame[3, ch]
        out[3, s] = out[1, s] if _flag_rows(flags[s], masks, bits, s) else np.nan


@numba.njit(cache=True, error_model="numpy")
def device_frame(state, fresh, consts, prox_scale, masks, seen_pf, dev, bits):  # noqa: ANN001, ANN201
    """OfflinePipeline's device result of one row in one pass, from the trackers' `state` rows
    (raw, base where valid else 0, prox, flags per channel): seen_pf and dev[0] = to_pf(raw, base),
    dev[1] = prox / prox_scale, bits[r] = flags & masks[r] != 0, and dev[0] NaN where bits[0] is
    not set: what to_pf, the division and policy.device_result make in numpy calls (tested equal).
    `consts`: `channel_table`."""
    to_pf(state[0], state[1], fresh, consts[0], consts[1], consts[2], consts[3], seen_pf, dev[0])
    for j in range(state.shape[1]):
        dev[1, j] = state[2, j] / prox_scale
        if not _flag_rows(state[3, j], masks, bits, j):
            dev[0, j] = np.nan
