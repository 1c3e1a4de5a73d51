"""The pose model bank's per-frame hot path, compiled (numba): one pass per stage over all sensors.

`PoseModelBank.update` with the numpy path costs ~100 small numpy calls per frame, almost all call
overhead at a few sensors. These kernels do the same arithmetic over the bank's preallocated state,
which lives in one buffer per dtype (capskin.model.arena): `_state` takes its views (STATE_FIELDS)
from the layout table at the start of the int64 buffer, so a call passes four buffers, not ~50
arrays (numba's dispatch costs ~0.055 us an array, tools/bench_dispatch.py):

* `evaluate`: pose scaling, Legendre-product features, predictions of both fits, the coverage
  `seen` check, eq. (11) trigger, eqs. (14)-(22) scores, the step's per-sensor fields;
* `learn_weights`: which sensors learn this frame, and whether a group's members disagree (then
  `GrowingFits._split_mixed`, numpy, regroups them first);
* `add`: the grouped recursive least-squares update (rank-1 update of each group's symmetric
  inverse, one pass over its upper half), statistics, coverage counts, and the ring;
* `split_off_packed`: the trigger's frozen fits (eqs. 12-13), Cholesky LANES sensors at a time,
  the frozen G left for the frames after (`old_gd_pending`);
* `reset_packed`: the candidates' restart at i_e^+ (`GrowingFits.reset`'s arrays);
* `refresh`: the exact re-solves of a few groups per frame.

The other transitions (kept/adopted/draw, regrouping) stay in numpy. The
opt-in inputs `local_cell_rad`, `velocity_terms` and `direction_terms` are not covered: the bank
uses its numpy path when any is on. Compiled on first call and cached on disk (`cache=True`, as
protocol/batch.py), so a fresh process pays the compile once per machine.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np
from numba import literal_unroll
from numba.core import cgutils, types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

# Rows of the step outputs: fout (2, K) floats, iout (5, K) integers, bout (7, K) flags
F_REF, F_CAND = range(2)
I_N_FIT, I_N_CAND, I_SCORE_OLD, I_SCORE_NEW, I_SCORE_DRAW = range(5)
# (B_SLOW: not learnt this frame, a rise above the trusted fit (rise_every) or a learning fit's
# first drop (hold_drop))
B_VALID, B_READY, B_SEEN, B_ARB, B_ABOVE, B_TRIG, B_SLOW = range(7)
# ipar: the kernels' integer parameters (PoseModelBank._ipar)
Q_DEGREE, Q_BINS, Q_COMBO_BINS, Q_CELLS, Q_MIN_SEEN, Q_N_MIN, Q_GAMMA, Q_RISE_EVERY, Q_HOLD_DROP = range(9)
N_IPAR = 9

# The bank's state as the kernels see it (capskin.model.arena): one field per array, in this order,
# each in the buffer of its dtype. The bank binds most to its own and its fits' attributes; phi, u,
# cc, w, bins and cell are one frame's scratch, exps, cell_w and joint_masks copies of the basis';
# dropped: the sensor's last frame was a learning fit's drop (ModelConfig.hold_drop).
STATE_FIELDS = (
    ("fpar", np.float64),
    ("tmask", np.float64),
    ("c0_pf", np.float64),
    ("theta_old", np.float64),
    ("old_n", np.float64),
    ("old_hist", np.float64),
    ("old_gd", np.float64),
    ("old_r", np.float64),
    ("theta", np.float64),
    ("n", np.float64),
    ("hist", np.float64),
    ("box", np.float64),
    ("rc", np.float64),
    ("rs", np.float64),
    ("old_box", np.float64),
    ("old_chol", np.float64),
    ("gc", np.float64),
    ("gs", np.float64),
    ("gpinv", np.float64),
    ("gmask", np.float64),
    ("ring_phi", np.float64),
    ("ring_w", np.float64),
    ("ring_c", np.float64),
    ("ring_wl", np.float64),
    ("ring_x", np.float64),
    ("phi", np.float64),
    ("u", np.float64),
    ("cc", np.float64),
    ("w", np.float64),
    ("scratch", np.float64),
    ("ipar", np.int64),
    ("exps", np.int64),
    ("cell_w", np.int64),
    ("gap", np.int64),
    ("score_old", np.int64),
    ("score_new", np.int64),
    ("score_draw", np.int64),
    ("g", np.int64),
    ("ring_bin", np.int64),
    ("ring_cell", np.int64),
    ("ring_slot", np.int64),
    ("bins", np.int64),
    ("cell", np.int64),
    ("iscratch", np.int64),
    ("joint_masks", np.bool_),
    ("has_c0", np.bool_),
    ("split", np.bool_),
    ("dropped", np.bool_),
    ("old_cells", np.float32),
    ("cells", np.float32),
)
State = namedtuple("State", [name for name, _ in STATE_FIELDS])  # noqa: PYI024 - numba builds it
N_FIELDS = len(STATE_FIELDS)


@intrinsic
def _borrow(typingctx, buf, off, shape):  # noqa: ANN001, ANN202
    """buf[off : off + prod(shape)] as a C-ordered array of that shape (shape: a tuple of intp),
    without a reference to buf's memory: a view of the arena that only lives inside one kernel call
    (the caller holds the buffers), so taking it costs no atomic reference count. numba's reshape
    (~25 ns) or as_strided with its counts (~17 ns) made the 47 views of the state ~0.8 us."""
    ndim = len(shape)
    ret = types.Array(buf.dtype, ndim, "C")

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        src = make_array(sig.args[0])(context, builder, args[0])
        dims = cgutils.unpack_tuple(builder, args[2], ndim)
        item = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(buf.dtype)))
        strides = [item]
        for d in reversed(dims[1:]):
            strides.insert(0, builder.mul(strides[0], d))
        out = make_array(ret)(context, builder)
        populate_array(
            out,
            data=builder.gep(src.data, [args[1]]),
            shape=cgutils.pack_array(builder, dims),
            strides=cgutils.pack_array(builder, strides),
            itemsize=item,
            meminfo=None,
        )
        return out._getvalue()

    return ret(buf, off, shape), codegen


@numba.njit(cache=True)
def _v1(buf, lay, i):  # noqa: ANN001, ANN202
    return _borrow(buf, lay[i, 0], (lay[i, 1],))


@numba.njit(cache=True)
def _v2(buf, lay, i):  # noqa: ANN001, ANN202
    return _borrow(buf, lay[i, 0], (lay[i, 1], lay[i, 2]))


@numba.njit(cache=True)
def _v3(buf, lay, i):  # noqa: ANN001, ANN202
    return _borrow(buf, lay[i, 0], (lay[i, 1], lay[i, 2], lay[i, 3]))


@numba.njit(cache=True)
def _state(sf, si, sb, s32):  # noqa: ANN001, ANN202
    """The views of STATE_FIELDS (positions as listed there; tests check them against the arena's)."""
    lay = _borrow(si, 0, (N_FIELDS, 4))
    return State(
        _v1(sf, lay, 0),
        _v2(sf, lay, 1),
        _v1(sf, lay, 2),
        _v2(sf, lay, 3),
        _v1(sf, lay, 4),
        _v3(sf, lay, 5),
        _v3(sf, lay, 6),
        _v2(sf, lay, 7),
        _v2(sf, lay, 8),
        _v1(sf, lay, 9),
        _v3(sf, lay, 10),
        _v3(sf, lay, 11),
        _v2(sf, lay, 12),
        _v2(sf, lay, 13),
        _v3(sf, lay, 14),
        _v3(sf, lay, 15),
        _v2(sf, lay, 16),
        _v3(sf, lay, 17),
        _v3(sf, lay, 18),
        _v2(sf, lay, 19),
        _v2(sf, lay, 20),
        _v2(sf, lay, 21),
        _v2(sf, lay, 22),
        _v2(sf, lay, 23),
        _v2(sf, lay, 24),
        _v1(sf, lay, 25),
        _v1(sf, lay, 26),
        _v1(sf, lay, 27),
        _v1(sf, lay, 28),
        _v1(sf, lay, 29),
        _v1(si, lay, 30),
        _v2(si, lay, 31),
        _v2(si, lay, 32),
        _v1(si, lay, 33),
        _v1(si, lay, 34),
        _v1(si, lay, 35),
        _v1(si, lay, 36),
        _v1(si, lay, 37),
        _v2(si, lay, 38),
        _v2(si, lay, 39),
        _v2(si, lay, 40),
        _v1(si, lay, 41),
        _v1(si, lay, 42),
        _v1(si, lay, 43),
        _v2(sb, lay, 44),
        _v1(sb, lay, 45),
        _v1(sb, lay, 46),
        _v1(sb, lay, 47),
        _v2(s32, lay, 48),
        _v2(s32, lay, 49),
    )


@numba.njit(cache=True)
def state_layout(sf, si, sb, s32):  # noqa: ANN001, ANN201
    """(N_FIELDS, 3): each `_state` view's data address, size and ndim, for the tests that hold
    `_state`'s positions to STATE_FIELDS and the arena's views."""
    return views_layout(_state(sf, si, sb, s32)[:])


@numba.njit(cache=True)
def views_layout(views):  # noqa: ANN001, ANN201
    """(len(views), 3): each view's data address, size and ndim (a tuple of an arena's views)."""
    out = np.empty((len(views), 3), dtype=np.int64)
    i = 0
    for v in literal_unroll(views):
        out[i, 0] = v.ctypes.data
        out[i, 1] = v.size
        out[i, 2] = v.ndim
        i += 1
    return out


def state_shapes(  # noqa: PLR0913
    k: int, p: int, nj: int, bins: int, n_cells: int, ring: int, nx: int, n_poly: int
) -> dict[str, tuple[int, ...]]:
    """The shape of every STATE_FIELDS entry for a bank of k sensors, p terms (n_poly of them the
    pose polynomial's), nj joints."""
    return {
        "fpar": (6 + 4 * nj,),
        "tmask": (k, p),
        "c0_pf": (k,),
        "theta_old": (k, p),
        "old_n": (k,),
        "old_hist": (k, nj, bins),
        "old_gd": (k, p, p),
        "old_r": (k, p),
        "theta": (k, p),
        "n": (k,),
        "hist": (k, nj, bins),
        "box": (2, k, nj),
        "rc": (k, p),
        "rs": (k, p),
        "old_box": (2, k, nj),
        "old_chol": (k, p, p),
        "gc": (p, p),
        "gs": (k, p, p),
        "gpinv": (k, p, p),
        "gmask": (k, p),
        "ring_phi": (ring, p),
        "ring_w": (ring, k),
        "ring_c": (ring, k),
        "ring_wl": (ring, k),
        "ring_x": (ring, nx),
        "phi": (p,),
        "u": (nj,),
        "cc": (k,),
        "w": (k,),
        # evaluate K + P + L (degree + 1) (degree + 1 <= P: every joint's powers are terms), then
        # learn_weights 2K, then add ng (P + 2) + P with ng <= K (`_sums`, `_add_scratch`)
        "scratch": (4 * k + k * (p + 2) + p * (nj + 2),),
        "ipar": (N_IPAR,),
        "exps": (n_poly, nj),
        "cell_w": (k, nj),
        "gap": (k,),
        "score_old": (k,),
        "score_new": (k,),
        "score_draw": (k,),
        "g": (k,),
        "ring_bin": (ring, nj),
        "ring_cell": (ring, k),
        "ring_slot": (ring, k),
        "bins": (nj,),
        "cell": (k,),
        "iscratch": (3 * nj + k * (nj + 1),),
        "joint_masks": (k, nj),
        "has_c0": (k,),
        "split": (k,),
        "dropped": (k,),
        "old_cells": (k, n_cells),
        "cells": (k, n_cells),
    }


@numba.njit(cache=True)
def _seen(hist, cells, k, bins, inside, joint_mask, min_seen, near, n_near):  # noqa: ANN001, ANN202
    """fits.seen for sensor k (same rules: own bin or both neighbours, and a near combination cell)."""
    nb = hist.shape[2]
    for j in range(bins.shape[0]):
        if not joint_mask[k, j]:
            continue
        b = bins[j]
        own = hist[k, j, b] >= min_seen
        left = hist[k, j, max(b - 1, 0)] >= min_seen
        right = hist[k, j, min(b + 1, nb - 1)] >= min_seen
        between = left and right and b > 0 and b < nb - 1
        if not ((own or between) and inside[j]):
            return False
    for m in range(n_near):
        if cells[k, near[k, m]] >= min_seen:
            return True
    return False


@numba.njit(cache=True)
def _n_terms(tmask, k):  # noqa: ANN001, ANN202
    """The number of terms in sensor k's mask (at least 1)."""
    m = 0.0
    for t in range(tmask.shape[1]):
        m += tmask[k, t]
    return max(m, 1.0)


@numba.njit(cache=True)
def _leverage_inv(phi, tmask, k, inv):  # noqa: ANN001, ANN202
    """phi_k^T inv phi_k (inv symmetric: the upper half read twice)."""
    p_n = tmask.shape[1]
    h = 0.0
    for a in range(p_n):
        fa = phi[a] * tmask[k, a]
        if fa == 0.0:
            continue
        h += fa * fa * inv[a, a]
        for b in range(a + 1, p_n):
            h += 2.0 * fa * phi[b] * tmask[k, b] * inv[a, b]
    return h


@numba.njit(cache=True)
def _leverage_chol(phi, tmask, k, low, y):  # noqa: ANN001, ANN202
    """phi_k^T (L L^T)^-1 phi_k = |L^-1 phi_k|^2 (y: scratch)."""
    p_n = tmask.shape[1]
    h = 0.0
    for i in range(p_n):
        v = phi[i] * tmask[k, i]
        for m in range(i):
            v -= low[i, m] * y[m]
        y[i] = v / low[i, i]
        h += y[i] * y[i]
    return h


@numba.njit(cache=True)
def _outside(u, box, k, joint_masks):  # noqa: ANN001, ANN202
    """Sensor k's fit has learnt poses (box[0] <= box[1]) and u leaves its box on a masked joint."""
    out = False
    for j in range(u.shape[0]):
        lo, hi = box[0, k, j], box[1, k, j]
        if lo > hi:
            return False  # nothing learnt yet: the fit (all zeros) reads c0 anywhere
        if joint_masks[k, j] and (u[j] < lo or u[j] > hi):
            out = True
    return out


@numba.njit(cache=True)
def _dot_in_box(u, box, k, exps, degree, tmask, theta, table):  # noqa: ANN001, ANN202, PLR0913
    """phi_k(u clipped to sensor k's box) . theta_k (table: (L, degree + 1) scratch)."""
    nj = u.shape[0]
    for j in range(nj):
        x = min(max(u[j], box[0, k, j]), box[1, k, j])
        table[j, 0] = 1.0
        if degree >= 1:
            table[j, 1] = x
        for d in range(1, degree):
            table[j, d + 1] = ((2 * d + 1) * x * table[j, d] - d * table[j, d - 1]) / (d + 1)
    dot = 0.0
    for t in range(exps.shape[0]):
        v = table[0, exps[t, 0]]
        for j in range(1, nj):
            v *= table[j, exps[t, j]]
        dot += v * tmask[k, t] * theta[k, t]
    return dot


@numba.njit(cache=True)
def learn_weights(valid, split, gap, learn, above, release, slow, g, w, sums):  # noqa: ANN001, ANN201
    """w = valid & not waiting for i_e^+ & learn & not (above & not release) & not slow, as 0/1 floats.

    Returns (any sensor learns, some group has members that learn and members that do not).
    sums: 2K floats of scratch."""
    k_n = valid.shape[0]
    for i in range(2 * k_n):
        sums[i] = 0.0
    size, wsum = sums[:k_n], sums[k_n : 2 * k_n]  # per group id: members, then their summed weight
    anyw = False
    for k in range(k_n):
        ok = valid[k] and not (split[k] and gap[k] > 0) and learn[k] and not (above[k] and not release[k])
        ok = ok and not slow[k]
        w[k] = 1.0 if ok else 0.0
        anyw = anyw or ok
        size[g[k]] += 1
        wsum[g[k]] += w[k]
    mixed = False
    for i in range(k_n):
        if wsum[i] > 0 and wsum[i] < size[i]:
            mixed = True
    return anyw, mixed


@numba.njit(cache=True)
def add(  # noqa: ANN201, PLR0913 - compiled, GrowingFits' state passed flat
    phi,
    tmask,
    bins,
    cell,
    cc,
    w,
    anyw,
    u,
    ng,
    g,
    gc,
    gs,
    gpinv,
    gmask,
    rc,
    theta,
    n,
    hist,
    cells,
    box,
    ring_phi,
    ring_w,
    ring_c,
    ring_bin,
    ring_cell,
    ring_slot,
    ring_wl,
    ring_x,
    ring_pos,
    scratch,
):
    """GrowingFits.add for one frame without local cells; groups must be compact (`_index`); scratch:
    at least ng (P + 2) + P floats.

    Per group: u = Pinv phi_g, Pinv -= u u^T / (1 + phi_g . u) over the upper half, mirrored; per
    sensor: theta += u * (c - phi_k . theta) / (1 + phi_g . u) (recursive ridge least squares).
    Returns the ring's next position.
    """
    k_n, p_n = tmask.shape
    if anyw:
        for a in range(p_n):
            for b in range(p_n):
                gc[a, b] += phi[a] * phi[b]
        for i in range(ng * (p_n + 2) + p_n):
            scratch[i] = 0.0
        wg, scale = scratch[:ng], scratch[ng : 2 * ng]  # then u per group, phi_g
        ug = _borrow(scratch, 2 * ng, (ng, p_n))
        ph = scratch[ng * (p_n + 2) :]
        for k in range(k_n):
            wg[g[k]] = w[k]
        for i in range(ng):
            if wg[i] == 0.0:  # excluded samples stay out of G = gc - gs
                for a in range(p_n):
                    for b in range(p_n):
                        gs[i, a, b] += phi[a] * phi[b]
                continue
            for a in range(p_n):
                ph[a] = phi[a] * gmask[i, a]
            for b in range(p_n):  # u = Pinv phi_g by rows of the symmetric Pinv: each u_a sums over b
                pb = ph[b]  # in the same order, without waiting on one chain of adds
                for a in range(p_n):
                    ug[i, a] += gpinv[i, b, a] * pb
            den = 1.0
            for a in range(p_n):
                den += ph[a] * ug[i, a]
            s = wg[i] / den
            scale[i] = s
            for a in range(p_n):
                ua = ug[i, a] * s
                for b in range(a, p_n):
                    d = ua * ug[i, b]
                    gpinv[i, a, b] -= d
                    if b != a:
                        gpinv[i, b, a] -= d
        for k in range(k_n):
            wk = w[k]
            gi = g[k]
            wc = wk * cc[k]
            err = cc[k]
            for a in range(p_n):
                f = phi[a] * tmask[k, a]
                rc[k, a] += f * wc
                err -= f * theta[k, a]
            if wg[gi] != 0.0:
                se = scale[gi] * err
                for a in range(p_n):
                    theta[k, a] += ug[gi, a] * se
            n[k] += wk
            if wk > 0.0:  # the box of the poses learnt, in the fit's u
                for j in range(u.shape[0]):
                    box[0, k, j] = min(box[0, k, j], u[j])
                    box[1, k, j] = max(box[1, k, j], u[j])
            for j in range(bins.shape[0]):
                hist[k, j, bins[j]] += wk
            cells[k, cell[k]] += wk
    r_n = ring_w.shape[0]
    if r_n:
        j = ring_pos
        for a in range(p_n):
            ring_phi[j, a] = phi[a]
        for k in range(k_n):
            ring_w[j, k] = w[k]
            ring_c[j, k] = cc[k]
            ring_cell[j, k] = cell[k]
            ring_slot[j, k] = -1
            ring_wl[j, k] = w[k]
        for a in range(bins.shape[0]):
            ring_bin[j, a] = bins[a]
        for a in range(ring_x.shape[1]):
            ring_x[j, a] = u[a]
        return (j + 1) % r_n
    return ring_pos


@numba.njit(cache=True)
def evaluate(  # noqa: ANN201, PLR0913, PLR0915 - compiled
    c,
    q,
    sf,
    si,
    sb,
    s32,
    hold_above_pf,
    use_hold_above,
    hold_candidate,
    learn,
    release,
    fout,
    iout,
    bout,
    frame,
    add_now,
    ng,
    ring_pos,
):
    """One frame's judgement for all sensors; updates c0, the scores and `dropped` in place.

    The bank's state is the arena's buffers sf, si, sb, s32 (`_state`). fpar = (c_limit_pf, beta_pf,
    then per joint: the grid's lo_rad and span_rad, the fit range's lo and span, then leverage_max,
    rise_band_pf, tie_margin_pf, ridge); ipar = Q_*. Writes phi, u, cc (centred learnt value), w,
    bins and cell (per sensor) into the state's scratch, the step outputs into fout, iout, bout
    (rows F_/I_/B_). With nothing for `_transitions` to do and no group to split (and `add_now`:
    groups compact, `ng` of them) the frame is learnt here too (`add`, ring at `ring_pos`); `frame`
    is the frame index (rise_every).

    Returns (pose_ok, whether `_transitions` has anything to do, `learn_weights`' two flags (valid
    only if not), the ring's next position if learnt here, else -1), or, before touching any
    state, ring position -2 when a finite pose leaves the fit range (`leaves_fit_range`: the bank
    grows the range, then calls again).
    """
    st = _state(sf, si, sb, s32)
    fpar, ipar = st.fpar, st.ipar
    if leaves_fit_range(q, fpar):
        return False, False, False, False, -2
    exps, tmask, cell_w, joint_masks = st.exps, st.tmask, st.cell_w, st.joint_masks
    c0_pf, has_c0, split, gap, dropped = st.c0_pf, st.has_c0, st.split, st.gap, st.dropped
    score_old, score_new, score_draw = st.score_old, st.score_new, st.score_draw
    theta_old, old_n, old_hist, old_cells = st.theta_old, st.old_n, st.old_hist, st.old_cells
    theta, n, hist, cells, box = st.theta, st.n, st.hist, st.cells, st.box
    old_box, old_chol = st.old_box, st.old_chol
    g, gpinv = st.g, st.gpinv
    phi, u, cc, w, bins, cell = st.phi, st.u, st.cc, st.w, st.bins, st.cell
    k_n, nj = c.shape[0], q.shape[0]
    p_n = tmask.shape[1]
    c_limit_pf, beta_pf = fpar[0], fpar[1]
    lo_rad, span_rad = fpar[2 : 2 + nj], fpar[2 + nj : 2 + 2 * nj]
    fit_lo, fit_span = fpar[2 + 2 * nj : 2 + 3 * nj], fpar[2 + 3 * nj : 2 + 4 * nj]
    leverage_max, rise_band_pf = fpar[2 + 4 * nj], fpar[3 + 4 * nj]
    tie = fpar[4 + 4 * nj]  # a tie within this is the old fit's point (0: the paper)
    every = ipar[Q_RISE_EVERY]
    rise_skip = every > 1 and frame % every != 0  # a rise above the trusted fit is not learnt now
    scratch, iscratch = st.scratch, st.iscratch  # preallocated (an allocation is ~50 ns)
    lev_group = scratch[:k_n]  # the growing fits' leverage, once per group (ids < K)
    for i in range(k_n):
        lev_group[i] = -1.0
    lev_y = scratch[k_n : k_n + p_n]
    degree, n_bins, combo_bins, n_cells = ipar[Q_DEGREE], ipar[Q_BINS], ipar[Q_COMBO_BINS], ipar[Q_CELLS]
    min_seen, n_min, gamma = ipar[Q_MIN_SEEN], ipar[Q_N_MIN], ipar[Q_GAMMA]
    hold_drop = use_hold_above and ipar[Q_HOLD_DROP] != 0
    pose_ok = True
    for j in range(nj):
        if not np.isfinite(q[j]):
            pose_ok = False
    inside, cb, step = iscratch[:nj], iscratch[nj : 2 * nj], iscratch[2 * nj : 3 * nj]
    for j in range(nj):
        inside[j] = 0
    near = _borrow(iscratch, 3 * nj, (k_n, nj + 1))
    n_near = 1
    table = _borrow(scratch, k_n + p_n, (nj, degree + 1))
    if pose_ok:
        n_near = nj + 1
        for j in range(nj):
            x = 2.0 * (q[j] - lo_rad[j]) / span_rad[j] - 1.0
            inside[j] = 1 if abs(x) <= 1.0 else 0
            x = min(max(x, -1.0), 1.0)
            # the fit's u over its own range (basis.py), at the pose clipped to the grid
            qc = min(max(q[j], lo_rad[j]), lo_rad[j] + span_rad[j])
            xf = 2.0 * (qc - fit_lo[j]) / fit_span[j] - 1.0
            xf = min(max(xf, -1.0), 1.0)
            u[j] = xf
            bins[j] = min(np.int64(0.5 * (x + 1.0) * n_bins), n_bins - 1)
            xc = 0.5 * (x + 1.0) * combo_bins
            cb[j] = min(np.int64(xc), combo_bins - 1)
            frac = xc - cb[j]
            s = 0
            if frac < 0.25 and cb[j] > 0:
                s = -1
            if frac > 0.75 and cb[j] < combo_bins - 1:
                s = 1
            step[j] = s
            table[j, 0] = 1.0
            if degree >= 1:
                table[j, 1] = xf
            for d in range(1, degree):
                table[j, d + 1] = ((2 * d + 1) * xf * table[j, d] - d * table[j, d - 1]) / (d + 1)
        for t in range(exps.shape[0]):
            v = table[0, exps[t, 0]]
            for j in range(1, nj):
                v *= table[j, exps[t, j]]
            phi[t] = v
        for k in range(k_n):
            own = 0
            for j in range(nj):
                own += cell_w[k, j] * cb[j]
            own %= n_cells
            near[k, 0] = own
            for j in range(nj):
                near[k, j + 1] = (own + cell_w[k, j] * step[j]) % n_cells
            cell[k] = own
    else:
        for t in range(p_n):
            phi[t] = 0.0
        for j in range(nj):
            u[j] = 0.0
            bins[j] = 0
        for k in range(k_n):
            cell[k] = 0
    busy = False
    for k in range(k_n):
        ck = c[k]
        valid = pose_ok and np.isfinite(ck) and abs(ck) <= c_limit_pf
        if valid and not has_c0[k]:
            c0_pf[k] = ck
            has_c0[k] = True
        c0 = c0_pf[k]
        cc[k] = ck - c0 if valid else 0.0
        c_safe = ck if valid else c0
        dot_g = 0.0
        dot_o = 0.0
        for t in range(p_n):
            f = phi[t] * tmask[k, t]
            dot_g += f * theta[k, t]
            dot_o += f * theta_old[k, t]
        if pose_ok:  # a priori at the pose clipped to the box of poses each fit has learnt
            if _outside(u, box, k, joint_masks):
                dot_g = _dot_in_box(u, box, k, exps, degree, tmask, theta, table)
            if split[k] and _outside(u, old_box, k, joint_masks):
                dot_o = _dot_in_box(u, old_box, k, exps, degree, tmask, theta_old, table)
        pred_g = c0 + dot_g + 0.0
        pred_o = c0 + dot_o
        seen_g = _seen(hist, cells, k, bins, inside, joint_masks, min_seen, near, n_near)
        sp = split[k]
        seen_o = sp and _seen(old_hist, old_cells, k, bins, inside, joint_masks, min_seen, near, n_near)
        if leverage_max > 0.0:
            if seen_g:
                gi = g[k]
                if lev_group[gi] < 0.0:
                    lev_group[gi] = _leverage_inv(phi, tmask, k, gpinv[gi])
                seen_g = n[k] * lev_group[gi] <= leverage_max * _n_terms(tmask, k)
            if seen_o:
                h = _leverage_chol(phi, tmask, k, old_chol[k], lev_y)
                seen_o = old_n[k] * h <= leverage_max * _n_terms(tmask, k)
        ready_g = n[k] >= n_min
        trig = (not sp) and valid and ready_g and seen_g and abs(c_safe - pred_g) > beta_pf
        slow = rise_skip and rise_band_pf > 0.0 and (not sp) and valid and ready_g and seen_g
        slow = slow and c_safe - pred_g > rise_band_pf
        above = False
        if use_hold_above:
            learning = (not sp) and valid and not (ready_g and seen_g) and n[k] > 0
            above = learning and (c_safe - pred_g > hold_above_pf[k])
            if hold_drop:  # a learning fit's first drop is not learnt now, a second in a row is
                drop = learning and (pred_g - c_safe > hold_above_pf[k])
                slow = slow or (drop and not dropped[k])
                dropped[k] = drop
        growing = sp and gap[k] == 0 and n[k] >= 1
        scoring = growing and valid and not hold_candidate[k]
        d_old = abs(pred_o - c_safe)
        d_new = abs(pred_g - c_safe)
        if scoring:
            inc_o = d_new + tie > d_old and beta_pf > d_old
            inc_n = d_old > d_new + tie and beta_pf > d_new
            if inc_o:
                score_old[k] += 1
            elif inc_n:
                score_new[k] += 1
            else:
                score_draw[k] += 1
        ref = pred_o if sp else pred_g
        fout[F_REF, k] = ref
        fout[F_CAND, k] = pred_g if growing else ref
        bout[B_VALID, k] = valid
        bout[B_READY, k] = (old_n[k] >= n_min) if sp else ready_g
        bout[B_SEEN, k] = seen_o if sp else seen_g
        bout[B_ARB, k] = sp
        bout[B_ABOVE, k] = above
        bout[B_TRIG, k] = trig
        bout[B_SLOW, k] = slow
        iout[I_N_FIT, k] = np.int64(old_n[k] if sp else n[k])
        iout[I_N_CAND, k] = np.int64(n[k]) if (sp and gap[k] == 0) else 0
        iout[I_SCORE_OLD, k] = score_old[k]
        iout[I_SCORE_NEW, k] = score_new[k]
        iout[I_SCORE_DRAW, k] = score_draw[k]
        won = score_old[k] > gamma or score_new[k] > gamma or score_draw[k] > gamma
        if trig or (sp and gap[k] > 0) or won:
            busy = True
    if busy:
        return pose_ok, busy, False, False, -1
    anyw, mixed = learn_weights(
        bout[B_VALID], split, gap, learn, bout[B_ABOVE], release, bout[B_SLOW], g, w, _sums(st)
    )
    if mixed or not add_now:
        return pose_ok, busy, anyw, mixed, -1
    return pose_ok, busy, anyw, mixed, _add_state(st, anyw, ng, ring_pos)


@numba.njit(cache=True)
def _add_state(s, anyw, ng, ring_pos):  # noqa: ANN001, ANN202
    return add(
        s.phi, s.tmask, s.bins, s.cell, s.cc, s.w, anyw, s.u, ng, s.g, s.gc, s.gs, s.gpinv, s.gmask, s.rc,
        s.theta, s.n, s.hist, s.cells, s.box, s.ring_phi, s.ring_w, s.ring_c, s.ring_bin, s.ring_cell,
        s.ring_slot, s.ring_wl, s.ring_x, ring_pos, s.scratch[_add_scratch(s) :],
    )  # fmt: skip


@numba.njit(cache=True)
def _add_scratch(s):  # noqa: ANN001, ANN202
    """Where `add`'s part of the float scratch starts (after evaluate's and learn_weights')."""
    k_n, p_n = s.tmask.shape
    return 3 * k_n + p_n + s.u.shape[0] * p_n


@numba.njit(cache=True)
def add_packed(sf, si, sb, s32, anyw, ng, ring_pos):  # noqa: ANN001, ANN201
    """`add` over the arena's state (the frame's phi, u, cc, w, bins, cell in its scratch)."""
    return _add_state(_state(sf, si, sb, s32), anyw, ng, ring_pos)


@numba.njit(cache=True)
def learn_weights_packed(sf, si, sb, s32, learn, release, bout):  # noqa: ANN001, ANN201
    """`learn_weights` over the arena's state and this frame's flags (bout rows B_*)."""
    s = _state(sf, si, sb, s32)
    return learn_weights(
        bout[B_VALID], s.split, s.gap, learn, bout[B_ABOVE], release, bout[B_SLOW], s.g, s.w, _sums(s)
    )


@numba.njit(cache=True)
def _sums(s):  # noqa: ANN001, ANN202
    """learn_weights' 2K floats of the scratch (after evaluate's)."""
    k_n, p_n = s.tmask.shape
    o = k_n + p_n + s.u.shape[0] * p_n
    return s.scratch[o : o + 2 * k_n]


@numba.njit(cache=True)
def _cholesky(a, low):  # noqa: ANN001, ANN202
    """low = L with a = L L^T (lower half of a read); False if a is not positive definite."""
    p_n = a.shape[0]
    for j in range(p_n):
        d = a[j, j]
        for m in range(j):
            d -= low[j, m] * low[j, m]
        if not d > 0.0:
            return False
        low[j, j] = np.sqrt(d)
        for i in range(j + 1, p_n):
            v = a[i, j]
            for m in range(j):
                v -= low[i, m] * low[j, m]
            low[i, j] = v / low[j, j]
            low[j, i] = 0.0
    return True


@numba.njit(cache=True)
def spd_inverse(a, out):  # noqa: ANN001, ANN201
    """out = a^-1 for a symmetric positive definite a, by Cholesky (a = L L^T, then L^-T L^-1).

    Returns False (out untouched) if a is not positive definite to working precision."""
    p_n = a.shape[0]
    low = np.zeros((p_n, p_n))
    if not _cholesky(a, low):
        return False
    inv_low = np.zeros((p_n, p_n))  # L^-1, lower triangular
    for j in range(p_n):
        inv_low[j, j] = 1.0 / low[j, j]
        for i in range(j + 1, p_n):
            v = 0.0
            for m in range(j, i):
                v -= low[i, m] * inv_low[m, j]
            inv_low[i, j] = v / low[i, i]
    for i in range(p_n):  # a^-1 = L^-T L^-1, upper half then mirrored
        for j in range(i, p_n):
            v = 0.0
            for m in range(j, p_n):
                v += inv_low[m, i] * inv_low[m, j]
            out[i, j] = v
            out[j, i] = v
    return True


@numba.njit(cache=True)
def spd_solve(a, r, low, y, out):  # noqa: ANN001, ANN201
    """out = a^-1 r by Cholesky (low, y: scratch); False (out untouched) if a is not positive definite."""
    p_n = a.shape[0]
    if not _cholesky(a, low):
        return False
    for i in range(p_n):  # L y = r
        v = r[i]
        for m in range(i):
            v -= low[i, m] * y[m]
        y[i] = v / low[i, i]
    for i in range(p_n - 1, -1, -1):  # L^T x = y
        v = y[i]
        for m in range(i + 1, p_n):
            v -= low[m, i] * out[m]
        out[i] = v / low[i, i]
    return True


LANES = 64  # sensors factored side by side in `split_off_packed` (the innermost, vectorised loop)


@numba.njit(cache=True)
def _cholesky_lanes(a, inv_d, nl):  # noqa: ANN001, ANN202
    """In place for lanes b < nl: the lower half of a[:, :, b] becomes L with a = L L^T, inv_d = 1 / diag L.

    Right-looking (column j scales, then updates the columns after it): every element gets
    `_cholesky`'s subtractions in its order (m = 0, 1, ..) and its scaling, so the factor is the same
    to the bit. The lanes are the innermost loop with a run-time count, so LLVM's loop vectoriser
    takes it (numba leaves the SLP vectoriser off, and fully unrolls a loop of constant count);
    a factor's small dot products would otherwise wait on each add. False if a lane's matrix is
    not positive definite."""
    p_n = a.shape[0]
    for j in range(p_n):
        ajj, dj = a[j, j], inv_d[j]
        ok = True
        for b in range(nl):
            ok &= ajj[b] > 0.0
        if not ok:
            return False
        for b in range(nl):
            d = np.sqrt(ajj[b])
            ajj[b] = d
            dj[b] = 1.0 / d
        for i in range(j + 1, p_n):
            x = a[i, j]
            for b in range(nl):
                x[b] = x[b] * dj[b]
        for i in range(j + 1, p_n):
            x = a[i, j]
            for c in range(j + 1, i + 1):
                y, o = a[c, j], a[i, c]
                for b in range(nl):
                    o[b] -= x[b] * y[b]
    return True


@numba.njit(cache=True)
def _solve_lanes(low, inv_d, r, v, nl):  # noqa: ANN001, ANN202
    """r[:, b] <- (L L^T)^-1 r[:, b] for lanes b < nl (`spd_solve`'s arithmetic in its order)."""
    p_n = low.shape[0]
    for m in range(p_n):  # L y = r by columns: each r[i] loses its terms in the order m = 0, 1, ..
        rm, dm = r[m], inv_d[m]
        for b in range(nl):
            rm[b] = rm[b] * dm[b]
        for i in range(m + 1, p_n):
            ri, x = r[i], low[i, m]
            for b in range(nl):
                ri[b] -= x[b] * rm[b]
    for i in range(p_n - 1, -1, -1):  # L^T x = y by rows: the terms in the order m = i + 1, ..
        ri = r[i]
        for b in range(nl):
            v[b] = ri[b]
        for m in range(i + 1, p_n):
            x, rm = low[m, i], r[m]
            for b in range(nl):
                v[b] -= x[b] * rm[b]
        di = inv_d[i]
        for b in range(nl):
            ri[b] = v[b] * di[b]


@numba.njit(cache=True)
def split_off_packed(t, epsilon, sf, si, sb, s32, base, pend):  # noqa: ANN001, ANN201, PLR0912, PLR0915
    """Eqs. (12)-(13) for the sensors t that trigger, over the arena's state: the window without its
    last ring samples (GrowingFits.split_off) becomes the frozen fit (old_*), theta_old its exact ridge
    solution by Cholesky, the factor kept in old_chol (lower, zeros above: the numpy path solves
    with it whole). Then the splits open: the frozen fit's box is the growing fit's, split set,
    gap = epsilon, scores 0.

    The all-trigger frame of 1024 sensors is mostly this, and mostly memory: the factors and solves
    run LANES sensors at a time (`_cholesky_lanes`). The frozen G (old_gd, 1.8 MB at 1024 sensors)
    is not needed until the fit is kept, rebased or saved: where every ring sample entered with
    weight 1 (G = base - gs[g[k]], base = gc less the ring's sum phi phi^T, returned in `base`),
    only its lower half is formed for the factor and pend[i] is set: the bank writes old_gd later
    (`old_gd_pending`), while gs[g[k]] still holds the trigger's value. Other sensors' old_gd is
    written here. Returns False if a matrix is not positive definite (the caller redoes t in
    numpy, all of it)."""
    st = _state(sf, si, sb, s32)
    g, gc, gs, rc, rs, n, tmask = st.g, st.gc, st.gs, st.rc, st.rs, st.n, st.tmask
    hist, cells, ring_phi, ring_w, ring_c = st.hist, st.cells, st.ring_phi, st.ring_w, st.ring_c
    ring_bin, ring_cell = st.ring_bin, st.ring_cell
    old_gd, old_r, old_n, old_hist, old_cells = st.old_gd, st.old_r, st.old_n, st.old_hist, st.old_cells
    theta_old, old_chol = st.theta_old, st.old_chol
    ridge = st.fpar[st.fpar.shape[0] - 1]
    p_n = tmask.shape[1]
    r_n, nj, nb, n_c = ring_w.shape[0], hist.shape[1], hist.shape[2], cells.shape[1]
    lane_a = np.empty((p_n, p_n, LANES))
    lane_r = np.empty((p_n, LANES))
    inv_d = np.empty((p_n, LANES))
    v = np.empty(LANES)
    lane_w = np.empty((r_n, LANES))  # the ring's weights and weighted values, lanes side by side
    lane_wc = np.empty((r_n, LANES))
    lane_t = np.empty((p_n, LANES))
    zero = np.zeros((p_n, p_n))  # (a - 0.0 is a, to the bit)
    for i in range(p_n):
        for j in range(p_n):
            base[i, j] = 0.0
    for m in range(r_n):  # gc less the ring's sum phi phi^T at weight 1 (the pose is shared)
        for i in range(p_n):
            for j in range(p_n):
                base[i, j] -= ring_phi[m, i] * ring_phi[m, j]
    for i in range(p_n):
        for j in range(p_n):
            base[i, j] += gc[i, j]
    for start in range(0, t.shape[0], LANES):
        nl = min(LANES, t.shape[0] - start)
        for lane in range(nl):
            k = t[start + lane]
            gsk = gs[g[k]]
            plain = True
            for m in range(r_n):
                wm = ring_w[m, k]
                plain = plain and wm == 1.0
                lane_w[m, lane] = wm
                lane_wc[m, lane] = wm * ring_c[m, k]
            pend[start + lane] = plain
            nk = n[k]
            for j in range(nj):
                for b in range(nb):
                    old_hist[k, j, b] = hist[k, j, b]
            for b in range(n_c):
                old_cells[k, b] = cells[k, b]
            if plain:  # G's lower half only, straight into the lanes (old_gd: later)
                _into_lane(base, gsk, tmask[k], ridge, rc[k], rs[k], lane_a, lane_t, lane_r, lane)
            else:
                a = old_gd[k]
                _frozen_gd(base, gsk, a)  # whole rows, into old_gd (contiguous)
                for m in range(r_n):
                    wm = ring_w[m, k]
                    if wm != 1.0:  # this sample entered with another weight (0: not learnt)
                        back = 1.0 - wm
                        for i in range(p_n):
                            bi = back * ring_phi[m, i]
                            for j in range(p_n):
                                a[i, j] += bi * ring_phi[m, j]
                _into_lane(a, zero, tmask[k], ridge, rc[k], rs[k], lane_a, lane_t, lane_r, lane)
            for m in range(r_n):
                wm = ring_w[m, k]
                if wm == 0.0:
                    continue
                nk -= wm
                for j in range(nj):
                    old_hist[k, j, ring_bin[m, j]] -= wm
                old_cells[k, ring_cell[m, k]] -= wm
            old_n[k] = nk
        for m in range(r_n):  # the ring's samples leave r (in the order m = 0, 1, ..; weight 0: skipped)
            wm, wc = lane_w[m], lane_wc[m]
            for i in range(p_n):
                ri, ti = lane_r[i], lane_t[i]
                phi = ring_phi[m, i]
                for lane in range(nl):
                    term = wc[lane] * phi * ti[lane]
                    ri[lane] = ri[lane] - term if wm[lane] != 0.0 else ri[lane]
        for lane in range(nl):
            k = t[start + lane]
            for i in range(p_n):
                old_r[k, i] = lane_r[i, lane]
        if not _cholesky_lanes(lane_a, inv_d, nl):
            return False
        _solve_lanes(lane_a, inv_d, lane_r, v, nl)
        for lane in range(nl):
            k = t[start + lane]
            for i in range(p_n):
                theta_old[k, i] = lane_r[i, lane]
                for j in range(i + 1):
                    old_chol[k, i, j] = lane_a[i, j, lane]
                for j in range(i + 1, p_n):
                    old_chol[k, i, j] = 0.0
    box, old_box = st.box, st.old_box
    for k in t:
        for j in range(box.shape[2]):
            old_box[0, k, j] = box[0, k, j]
            old_box[1, k, j] = box[1, k, j]
        st.split[k] = True
        st.gap[k] = epsilon
        st.score_old[k] = 0
        st.score_new[k] = 0
        st.score_draw[k] = 0
    return True


@numba.njit(cache=True, inline="always")  # (in the trigger loop: no call)
def _frozen_gd(base, gsk, a):  # noqa: ANN001, ANN202
    """a = base - gsk: a frozen fit's G from the trigger's base and its group's offset."""
    p_n = base.shape[0]
    for r in range(p_n):
        for c in range(p_n):
            a[r, c] = base[r, c] - gsk[r, c]


@numba.njit(cache=True, inline="always")  # (in the trigger loop: no call)
def _into_lane(pos, neg, tmask_k, ridge, rc_k, rs_k, lane_a, lane_t, lane_r, lane):  # noqa: ANN001, ANN202, PLR0913
    """One sensor into its lane of `split_off_packed`: the lower half of (pos - neg) masked by its
    terms plus the ridge, its term mask and its r (rc - rs, the ring's samples still in)."""
    for i in range(pos.shape[0]):
        ti = tmask_k[i]
        lane_t[i, lane] = ti
        for j in range(i + 1):
            lane_a[i, j, lane] = (pos[i, j] - neg[i, j]) * ti * tmask_k[j]
        lane_a[i, i, lane] += ridge
        lane_r[i, lane] = rc_k[i] - rs_k[i]


@numba.njit(cache=True)
def old_gd_pending(sensors, groups, base, gs, old_gd):  # noqa: ANN001, ANN201
    """old_gd[k] = base - gs[g] for each (k, g) of `split_off_packed`'s deferred sensors (the
    group's offset as it was at the trigger: the bank calls this before gs changes)."""
    for i in range(sensors.shape[0]):
        _frozen_gd(base, gs[groups[i]], old_gd[sensors[i]])


@numba.njit(cache=True)
def reset_packed(idx, new, sf, si, sb, s32):  # noqa: ANN001, ANN201
    """GrowingFits.reset's arrays over the arena's state (without local cells): the sensors idx
    start empty fits in the groups `new` (their ids after `_regroup`)."""
    st = _state(sf, si, sb, s32)
    gc, gs, gpinv, rc, rs, theta, n, hist, cells, box = (
        st.gc, st.gs, st.gpinv, st.rc, st.rs, st.theta, st.n, st.hist, st.cells, st.box
    )  # fmt: skip
    ring_w, ring_wl = st.ring_w, st.ring_wl
    p_n = gc.shape[0]
    inv_ridge = 1.0 / st.fpar[st.fpar.shape[0] - 1]
    for gi in new:
        for i in range(p_n):
            for j in range(p_n):
                gs[gi, i, j] = gc[i, j]
                gpinv[gi, i, j] = inv_ridge if i == j else 0.0
    for k in idx:
        for i in range(p_n):
            rs[k, i] = rc[k, i]
            theta[k, i] = 0.0
        n[k] = 0.0
        hist[k] = 0.0
        cells[k] = 0.0
        for j in range(box.shape[2]):
            box[0, k, j] = np.inf
            box[1, k, j] = -np.inf
        for m in range(ring_w.shape[0]):
            ring_w[m, k] = 0.0
            ring_wl[m, k] = 0.0


@numba.njit(cache=True)
def leaves_fit_range(q, fpar):  # noqa: ANN001, ANN201
    """True if a finite pose (clipped to the grid) is outside the fit range (or it is not set yet)."""
    nj = q.shape[0]
    out = False
    for j in range(nj):
        if not np.isfinite(q[j]):
            return False
        lo, span = fpar[2 + j], fpar[2 + nj + j]
        x = min(max(q[j], lo), lo + span)
        f_lo, f_span = fpar[2 + 2 * nj + j], fpar[2 + 3 * nj + j]
        if not (x >= f_lo and x <= f_lo + f_span):  # NaN range: not set yet
            out = True
    return out


@numba.njit(cache=True)
def refresh(lo, hi, g, gc, gs, tmask, ridge, gpinv):  # noqa: ANN001, ANN201
    """GrowingFits._refresh_some's exact re-solve: each group among sensors lo..hi-1 gets the exact
    (G + ridge I)^-1 of its window (its first member's mask). Returns False if one is not positive
    definite (the caller then re-solves those sensors in numpy)."""
    k_n, p_n = tmask.shape
    done = np.zeros(gpinv.shape[0], dtype=np.bool_)
    a = np.empty((p_n, p_n))
    out = np.empty((p_n, p_n))
    for k in range(lo, hi):
        gi = g[k]
        if done[gi]:
            continue
        done[gi] = True
        for i in range(p_n):
            for j in range(p_n):
                a[i, j] = (gc[i, j] - gs[gi, i, j]) * tmask[k, i] * tmask[k, j]
            a[i, i] += ridge
        if not spd_inverse(a, out):
            return False
        gpinv[gi] = out
    return True
