"""Fusion.step's per-frame logic around the pose-model bank, compiled (numba), per sensor in one pass.

`Fusion.step` on numpy costs ~100 small numpy calls per frame (plus the debouncers' and the motion
detector's), almost all of it call overhead at a few sensors. These two kernels do the same
arithmetic over Fusion's preallocated state, in the same order, with numpy's NaN rules (a NaN
through np.maximum/np.clip stays NaN, np.fmax/np.nanmin skip it):

* `before_bank`: MotionDetector.update and settled, then the bank's per-sensor `learn`, `release`
  and `hold_candidate` flags;
* `after_bank`: the mode choice (device fresh and settled / pose model trusted / learning), the
  fallback reference, the learning floor, ceiling and pose memory, eqs. (1)-(4) with (23)-(24) and the
  contact debounce on the reference in use, the second opinion's follow offset and its own
  debounce, disagree and recalibrate, the proximity entry debounce, degraded; results into one
  float and one bool block;
* `frame`: the common frame in one call: before_bank, the bank's `kernel.evaluate` (which learns
  the frame itself when nothing else is to do), after_bank. Fusion's state lives in an arena
  (capskin.model.arena, FUSION_FIELDS) as the bank's does, so the call takes 3 + 4 buffers, not
  the ~75 arrays of the three calls (numba's dispatch costs ~0.055 us an array); the outputs are
  frame j's rows of blocks made for many frames (capskin.model.frame_rows, OUT_*).

`error_model="numpy"`: a float division by zero gives inf/NaN as numpy does, never an exception.
Compiled on first call and cached on disk (`cache=True`, as model/kernel.py).
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from capskin.model import kernel as bank_kernel
from capskin.model import pose_memory
from capskin.model.kernel import _borrow, _v1, _v2

# float parameters (`fpar`), from FusionConfig and the contact debouncer
P_MOTION, P_STILL_HOLD, P_SETTLE, P_TOUCH, P_CLEAR, P_MAX_OFFSET = range(6)
P_FLOOR_S, P_FOLLOW, P_RECAL_MAX, P_DISAGREE, P_CEILING = range(6, 11)
N_FPAR = 11
# integer parameters (`ipar`)
Q_GAMMA, Q_DEBOUNCE, Q_LEARN_STILL = range(3)
N_IPAR = 3
# the motion detector's state (float64): moving (0/1), t_stop_s, last fast sample, previous t, has one
M_MOVING, M_T_STOP, M_LAST_FAST, M_PREV_T, M_HAS_PREV = range(5)
N_MOTION = 5
# Fusion's scalar state (float64): settled last frame (0/1), last finite t, ring positions
S_WAS_SETTLED, S_LAST_T, S_RECENT_POS, S_PROX_POS = range(4)
N_SCALARS = 4
# rows of the per-frame output blocks
F_BASE, F_PROX = range(2)
N_FOUT = 2
B_BASE_VALID, B_CONTACT, B_DEGRADED, B_DISAGREE, B_RECAL = range(5)
N_BOUT = 5
# mode codes (Fusion maps them to MODE_STILL, MODE_MOVING, MODE_LEARNING)
CODE_STILL, CODE_MOVING, CODE_LEARNING = 0, 1, 2

# Fusion's state as `frame` sees it (capskin.model.arena): one field per array, in this order, each
# in the buffer of its dtype (the arena's float32 buffer is unused). hold_above (beta per sensor,
# the bank's hold_above_pf) is a constant; the others are Fusion's, its debouncers' attributes.
FUSION_FIELDS = (
    ("fpar", np.float64),
    ("motion", np.float64),
    ("prev_q", np.float64),
    ("scalars", np.float64),
    ("last_base", np.float64),
    ("base_at_settle", np.float64),
    ("offset", np.float64),
    ("recent_t", np.float64),
    ("recent_c", np.float64),
    ("recent_h", np.float64),
    ("prox_last", np.float64),
    ("hold_above", np.float64),
    ("ipar", np.int64),
    ("held_run", np.int64),
    ("c_run", np.int64),
    ("m_run", np.int64),
    ("knew_pose", np.bool_),
    ("learn", np.bool_),
    ("release", np.bool_),
    ("hold", np.bool_),
    ("fresh", np.bool_),
    ("learning", np.bool_),
    ("justified", np.bool_),
    ("c_state", np.bool_),
    ("m_state", np.bool_),
    ("mem_val", np.float64),
    ("mem_key", np.int64),
)
FState = namedtuple("FState", [name for name, _ in FUSION_FIELDS])  # noqa: PYI024 - numba builds it
N_FUSION_FIELDS = len(FUSION_FIELDS)
# rows of `frame`'s output blocks (frame_rows.FrameBlocks): the bank's step first (kernel.F_*, I_*,
# B_*; int8 row 0 its event), then Fusion's (F_*, B_* above, shifted; int8 row 1 the mode codes)
OUT_F0, OUT_B0 = 2, 7
OUT_ROWS = (OUT_F0 + N_FOUT, 5, OUT_B0 + N_BOUT, 2)
OUT_MODE = 1


def fusion_shapes(
    k: int, nj: int, floor_ring: int, prox_last: int, mem_cells: int
) -> dict[str, tuple[int, ...]]:
    """The shape of every FUSION_FIELDS entry for k sensors, nj joints."""
    shapes = {name: (k,) for name, _ in FUSION_FIELDS}
    shapes.update(
        fpar=(N_FPAR,),
        motion=(N_MOTION,),
        prev_q=(nj,),
        scalars=(N_SCALARS,),
        recent_t=(floor_ring,),
        recent_c=(floor_ring, k),
        recent_h=(floor_ring, k),
        prox_last=(prox_last, k),
        ipar=(N_IPAR,),
        mem_val=(k, mem_cells),
        mem_key=(k, mem_cells),
    )
    return shapes


EMPTY = pose_memory.EMPTY
_recall, _remember = pose_memory.recall, pose_memory.remember  # the numpy Fusion's own (jitable)


@numba.njit(cache=True, error_model="numpy")
def _maximum(a, b):  # noqa: ANN001, ANN202
    """np.maximum: NaN if either is NaN."""
    if a != a or b != b:
        return np.nan
    return a if a >= b else b


@numba.njit(cache=True, error_model="numpy")
def _minimum(a, b):  # noqa: ANN001, ANN202
    """np.minimum: NaN if either is NaN."""
    if a != a or b != b:
        return np.nan
    return a if a <= b else b


@numba.njit(cache=True, error_model="numpy")
def _level(c, base, max_offset, touch):  # noqa: ANN001, ANN202
    """contact.proximity_contact's proximity for one sensor: clip((c - base) / max, 0, 1), NaN 0,
    1 above touch."""
    if c > base + touch:
        return 1.0
    p = (c - base) / max_offset
    if p < 0.0:
        p = 0.0
    elif p > 1.0:
        p = 1.0
    return p if p == p else 0.0


@numba.njit(cache=True, error_model="numpy")
def _debounce(run, state, i, c, base, usable, touch, clear, debounce):  # noqa: ANN001, ANN202
    """ContactDebouncer.update for sensor i (run and state in place); the contact after it."""
    dc = c - base
    usable = usable and np.isfinite(dc)
    above = usable and dc > touch
    cleared = usable and not (dc > touch) and not (dc > clear)
    if above:
        run[i] = min(run[i] + 1, debounce)
    elif usable:
        run[i] = 0
    state[i] = (state[i] or (above and run[i] >= debounce)) and not cleared
    return state[i]


@numba.njit(cache=True, error_model="numpy")
def _settled(t_s, moving, motion, fpar):  # noqa: ANN001, ANN202
    """MotionDetector.settled."""
    return not moving and t_s - motion[M_T_STOP] >= fpar[P_SETTLE]


@numba.njit(cache=True, error_model="numpy")
def before_bank(  # noqa: ANN201, PLR0913 - compiled, Fusion's state passed flat
    t_s,
    q,
    c,
    last_base,
    fpar,
    ipar,
    motion,
    prev_q,
    has_device,
    dev_contact,
    dev_prox,
    contact_state,
    held_run,
    knew_pose,
    learn,
    release,
    hold,
):
    """MotionDetector.update, then the bank's flags; returns (moving, settled)."""
    finite = np.isfinite(t_s)
    for j in range(q.shape[0]):
        finite = finite and np.isfinite(q[j])
    if finite:  # unknown angles or time keep the last decision (the frame is degraded anyway)
        has_prev = motion[M_HAS_PREV] != 0.0
        if has_prev and t_s > motion[M_PREV_T]:
            fastest = 0.0
            for j in range(q.shape[0]):
                d = abs(q[j] - prev_q[j])  # absurd angles (1e300): inf is "fast"
                if j == 0 or d > fastest:
                    fastest = d
            speed = fastest / (t_s - motion[M_PREV_T])
            if speed > fpar[P_MOTION]:
                motion[M_LAST_FAST] = t_s
                motion[M_MOVING] = 1.0
            elif motion[M_MOVING] != 0.0 and t_s - motion[M_LAST_FAST] >= fpar[P_STILL_HOLD]:
                motion[M_MOVING] = 0.0
                motion[M_T_STOP] = t_s
        if not has_prev or t_s > motion[M_PREV_T]:
            motion[M_PREV_T] = t_s
            motion[M_HAS_PREV] = 1.0
            prev_q[:] = q
    moving = motion[M_MOVING] != 0.0
    settled = _settled(t_s, moving, motion, fpar)
    gamma, learn_still = ipar[Q_GAMMA], ipar[Q_LEARN_STILL] != 0
    for i in range(learn.shape[0]):
        ok = True
        if not moving:  # do not learn what the device sees as an object (cf. its freeze)
            ok = learn_still and not (has_device and (dev_contact[i] or dev_prox[i] > 0))
        free = held_run[i] >= gamma and not contact_state[i]
        # a contact, or a sample above c_touch of last frame's reference where the fit knew the pose,
        # is learnt by no fit (fusion.py)
        touched = knew_pose[i] and c[i] > last_base[i] + fpar[P_TOUCH]
        learn[i] = ok and not contact_state[i] and not touched
        release[i] = free
        hold[i] = contact_state[i] and knew_pose[i]
    return moving, settled


@numba.njit(cache=True, error_model="numpy")
def after_bank(  # noqa: ANN201, PLR0913, PLR0915 - compiled, Fusion's state passed flat
    t_s,
    settled,
    c,
    has_device,
    dev_base,
    dev_prox,
    dev_contact,
    dev_degraded,
    dev_stuck,
    dev_justified,
    ref,
    valid,
    ready,
    seen,
    n_fit,
    above,
    fpar,
    ipar,
    scalars,
    knew_pose,
    held_run,
    fresh,
    base_at_settle,
    last_base,
    learning,
    offset,
    justified,
    recent_t,
    recent_c,
    recent_h,
    cell,
    mem_key,
    mem_val,
    c_run,
    c_state,
    m_run,
    m_state,
    prox_last,
    fout,
    bout,
    mode,
):
    """Fusion.step after bank.update, every sensor in one pass (see the module docstring)."""
    k = c.shape[0]
    gamma, debounce = ipar[Q_GAMMA], ipar[Q_DEBOUNCE]
    touch, clear, max_offset = fpar[P_TOUCH], fpar[P_CLEAR], fpar[P_MAX_OFFSET]
    floor_s = fpar[P_FLOOR_S]
    ceiling = fpar[P_CEILING]  # how far above the window's highest reading the guess counts; < 0: off
    if settled and scalars[S_WAS_SETTLED] == 0.0:  # the window has refilled since the stop
        base_at_settle[:] = dev_base
        fresh[:] = False
    scalars[S_WAS_SETTLED] = 1.0 if settled else 0.0
    # the second opinion's follow step (Fusion._follow): the time since the last finite frame
    last_t = scalars[S_LAST_T]
    t_finite = np.isfinite(t_s)
    dt = t_s - last_t if t_finite and t_s > last_t else 0.0
    if t_finite:
        scalars[S_LAST_T] = t_s
    step = fpar[P_FOLLOW] * dt
    ring = recent_t.shape[0]
    pos = int(scalars[S_RECENT_POS])
    before = (pos - 1) % ring
    have_before = recent_t[before] > -np.inf
    n_last = prox_last.shape[0]
    ppos = int(scalars[S_PROX_POS])
    for i in range(k):
        ok = valid[i] and ready[i] and seen[i]  # ModelStep.ok: the pose model may be used
        knew_pose[i] = ok
        held = valid[i] and (above[i] or (c_state[i] and learning[i]))
        held_run[i] = min(held_run[i] + 1, gamma) if held else 0
        db = dev_base[i]
        if np.isfinite(db) and db != base_at_settle[i]:
            fresh[i] = True
        dev_ok = has_device and np.isfinite(db) and not dev_degraded[i] and not dev_stuck[i]
        use_dev = dev_ok and settled and fresh[i]
        use_model = not use_dev and ok
        # best finite value for a learning sensor: the model's fit, the device's, the sample, the last
        fb = ref[i] if valid[i] and n_fit[i] > 0 else db
        if not np.isfinite(fb):
            fb = c[i] if valid[i] else last_base[i]
        b = db if use_dev else (ref[i] if use_model else fb)
        if not np.isfinite(b):
            b = last_base[i]
        last_base[i] = b
        ce = c[i] if valid[i] else b
        in_learning = not use_dev and not use_model
        judge = b
        if floor_s > 0 and in_learning:  # the reading's own minimum over learning_floor_s
            since = t_s - floor_s
            low = np.nan
            high = np.nan  # and its highest reading with no hand near (the ceiling)
            for r in range(ring):
                if recent_t[r] >= since:
                    v = recent_c[r, i]
                    if v == v and (low != low or v < low):
                        low = v
                    v = recent_h[r, i]
                    if v == v and (high != high or v > high):
                        high = v
            if low == low and low > b:
                judge = low
            if ceiling >= 0 and high == high and high + ceiling < judge:
                judge = high + ceiling  # a guess far above all it read here: lowered to them
        at_floor = judge  # what a hand near is judged against (the floor's ring, the memory)
        if cell != EMPTY and in_learning:  # and above this pose's reading with no hand near
            seen_v = _recall(mem_key, mem_val, i, cell)
            if seen_v == seen_v and seen_v > judge:
                judge = seen_v
        prox = _level(ce, b, max_offset, touch)  # a hover is no step: the guess
        contact = _debounce(c_run, c_state, i, ce, judge, valid[i], touch, clear, debounce)
        near = contact or ce > at_floor + max_offset
        if t_finite:  # the floor's ring; a hand near (above c_max) repeats the value before it
            if near:
                recent_c[pos, i] = recent_c[before, i] if have_before else np.nan
                recent_h[pos, i] = np.nan
            else:
                recent_c[pos, i] = c[i] if valid[i] else np.nan
                recent_h[pos, i] = c[i] if valid[i] else np.nan
        if cell != EMPTY and valid[i] and not near:
            _remember(mem_key, mem_val, i, cell, c[i])
        if contact:
            prox = 1.0
        # the second opinion: the model's reference plus the offset that follows the device's here
        both = use_dev and ok
        if has_device:
            justified[i] = justified[i] or dev_justified[i]
        if not settled:  # the arm moves or re-settles: the offset belonged to the last pose
            offset[i] = 0.0
            justified[i] = False
        else:
            gap = db - ref[i] if both else offset[i]
            if not np.isfinite(gap):
                gap = offset[i]
            if both and justified[i]:
                offset[i] = gap
            else:
                offset[i] = offset[i] + _minimum(_maximum(gap - offset[i], -step), step)
            justified[i] = justified[i] and not both
        second = ref[i] + offset[i]
        m_prox = _level(ce, second, max_offset, touch)
        m_contact = _debounce(m_run, m_state, i, ce, second, valid[i] and ok, touch, clear, debounce)
        if m_contact:
            m_prox = 1.0
        recal = False
        disagree = False
        if has_device:
            quiet = ok and not m_contact and m_prox <= fpar[P_RECAL_MAX]
            recal = settled and not fresh[i] and not dev_degraded[i] and quiet  # also frees a stuck one
            differ = m_contact != dev_contact[i] or abs(m_prox - dev_prox[i]) > fpar[P_DISAGREE]
            disagree = both and differ
            if use_dev:  # the device's debounced answer wins, or ours on its base, or the model's
                contact = dev_contact[i] or contact or (both and m_contact)
                prox = _maximum(_maximum(dev_prox[i], prox), m_prox if both else 0.0)
        # entry debounce of the reported level (ProximityDebouncer): not finite reads as 1
        unknown = not np.isfinite(prox)
        level = 1.0 if unknown else min(max(prox, 0.0), 1.0)
        out = level
        if n_last:
            for r in range(n_last):
                out = min(out, prox_last[r, i])
            prox_last[ppos, i] = level
            if unknown:
                out = 1.0
        learning[i] = in_learning
        degraded = not valid[i]
        if has_device:
            degraded = degraded or dev_degraded[i] or (dev_stuck[i] and settled and not use_model)
        fout[F_BASE, i] = b
        fout[F_PROX, i] = 1.0 if contact else out
        bout[B_BASE_VALID, i] = use_dev or use_model
        bout[B_CONTACT, i] = contact
        bout[B_DEGRADED, i] = degraded
        bout[B_DISAGREE, i] = disagree
        bout[B_RECAL, i] = recal
        mode[i] = CODE_STILL if use_dev else (CODE_MOVING if use_model else CODE_LEARNING)
    if t_finite:
        recent_t[pos] = t_s
        scalars[S_RECENT_POS] = (pos + 1) % ring
    if n_last:
        scalars[S_PROX_POS] = (ppos + 1) % n_last


@numba.njit(cache=True)
def _fstate(ff, fi, fb):  # noqa: ANN001, ANN202
    """The views of FUSION_FIELDS (positions as listed there; tests check them against the arena's)."""
    lay = _borrow(fi, 0, (N_FUSION_FIELDS, 4))
    return FState(
        _v1(ff, lay, 0),
        _v1(ff, lay, 1),
        _v1(ff, lay, 2),
        _v1(ff, lay, 3),
        _v1(ff, lay, 4),
        _v1(ff, lay, 5),
        _v1(ff, lay, 6),
        _v1(ff, lay, 7),
        _v2(ff, lay, 8),
        _v2(ff, lay, 9),
        _v2(ff, lay, 10),
        _v1(ff, lay, 11),
        _v1(fi, lay, 12),
        _v1(fi, lay, 13),
        _v1(fi, lay, 14),
        _v1(fi, lay, 15),
        _v1(fb, lay, 16),
        _v1(fb, lay, 17),
        _v1(fb, lay, 18),
        _v1(fb, lay, 19),
        _v1(fb, lay, 20),
        _v1(fb, lay, 21),
        _v1(fb, lay, 22),
        _v1(fb, lay, 23),
        _v1(fb, lay, 24),
        _v2(ff, lay, 25),
        _v2(fi, lay, 26),
    )


@numba.njit(cache=True)
def fusion_layout(ff, fi, fb):  # noqa: ANN001, ANN201
    """(N_FUSION_FIELDS, 3): each `_fstate` view's data address, size and ndim (tests)."""
    return bank_kernel.views_layout(_fstate(ff, fi, fb)[:])


@numba.njit(cache=True, error_model="numpy")
def frame(  # noqa: ANN201, PLR0913 - compiled
    t_s,
    c,
    q,
    ff,
    fi,
    fb,
    sf,
    si,
    sb,
    s32,
    has_device,
    dev_base,
    dev_prox,
    dev_contact,
    dev_degraded,
    dev_stuck,
    dev_justified,
    out_f,
    out_i,
    out_b,
    out_c,
    j,
    i_frame,
    add_now,
    ng,
    ring_pos,
    again,
    cell,
):
    """Fusion.step in one call: before_bank, the bank's `evaluate` (hold_above_pf beta, Fusion's
    learn, release and hold flags), after_bank, over Fusion's arena (ff, fi, fb) and the bank's
    (sf, si, sb, s32), into frame j's rows of the output blocks (OUT_*). i_frame, add_now, ng,
    ring_pos: `evaluate`'s (PoseModelBank._frame_scalars). `again`: before_bank ran already (the
    call after the fit range grew). `cell`: the frame's pose memory cell (pose_memory.cell_key).

    Returns (moving, then `evaluate`'s pose_ok, busy, anyw, mixed, ring_pos); at ring position -2
    (the pose left the fit range: the bank grows it, then calls again) after_bank has not run.
    after_bank reads only the step's rows, so it runs before the bank's rare transitions that
    follow in Python (PoseModelBank._after_evaluate), which read nothing it writes.
    """
    s = _fstate(ff, fi, fb)
    if again:
        moving = s.motion[M_MOVING] != 0.0
        settled = _settled(t_s, moving, s.motion, s.fpar)
    else:
        moving, settled = before_bank(
            t_s, q, c, s.last_base, s.fpar, s.ipar, s.motion, s.prev_q, has_device, dev_contact,
            dev_prox, s.c_state, s.held_run, s.knew_pose, s.learn, s.release, s.hold,
        )  # fmt: skip
    fo, io, bo = out_f[j], out_i[j], out_b[j]
    pose_ok, busy, anyw, mixed, ring_pos = bank_kernel.evaluate(
        c, q, sf, si, sb, s32, s.hold_above, True, s.hold, s.learn, s.release, fo, io, bo, i_frame,
        add_now, ng, ring_pos,
    )  # fmt: skip
    if ring_pos == -2:
        return moving, pose_ok, busy, anyw, mixed, ring_pos
    after_bank(
        t_s, settled, c, has_device, dev_base, dev_prox, dev_contact, dev_degraded, dev_stuck,
        dev_justified, fo[bank_kernel.F_REF], bo[bank_kernel.B_VALID], bo[bank_kernel.B_READY],
        bo[bank_kernel.B_SEEN], io[bank_kernel.I_N_FIT], bo[bank_kernel.B_ABOVE], s.fpar, s.ipar,
        s.scalars, s.knew_pose, s.held_run, s.fresh, s.base_at_settle, s.last_base, s.learning,
        s.offset, s.justified, s.recent_t, s.recent_c, s.recent_h, cell, s.mem_key, s.mem_val, s.c_run,
        s.c_state, s.m_run, s.m_state,
        s.prox_last, fo[OUT_F0:], bo[OUT_B0:], out_c[j, OUT_MODE],
    )  # fmt: skip
    return moving, pose_ok, busy, anyw, mixed, ring_pos
