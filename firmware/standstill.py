"""Standstill reference tracker and proximity/contact detector, one per channel (paper eqs. 1-9).

API (the firmware and the host's offline pipeline use the same class; host imports it with
`capskin.paths.import_firmware_module("standstill")`):

    ch = standstill.Channel(l_nh=18000, c_tank_ff=33000, f_ref_hz=40_000_000, fin_sel=2, **params)
    base, prox, flags = ch.update(raw)    # host: raw 28-bit count -> reference count (0 = none yet),
                                          #   prox 0..PROX_SCALE, flag bits (CONTACT, PROXIMITY, ...)
    flags = ch.step(raw, in_flags)        # firmware: no tuple; results in ch.base, ch.prox, ch.flags
    ch.set_params(alpha_ff=300)           # any of PARAMS (units of the CONTRACTS.md table)
    ch.recalibrate()                      # take the current window mean as the reference now
    ch.params()                           # dict name -> int, as reported in hello

Window decimation (DESIGN.md, "Sample rate"): the window's parameters (n, absorb, drift_ff, the
learned floor) were measured on point samples 0.15 s apart, so only every k-th sample enters the
window (k = window_step(window_step_us, period_us), recomputed when either changes; a Channel
takes `period_us`, default 10000, though it is the board's parameter and not in PARAMS). Detection
(eqs. 3-4, debounce, hysteresis) runs on every sample. Counts in window entries: n, absorb, the
once-per-window rate limits; in samples: stuck_timeout and the debounce floor (debounce_us in
µs: `debounce_samples`). window_step_us <= period_us * 1.5
gives k = 1, every sample in the window (the behaviour before decimation).

Drift through a hold (DESIGN.md (a')): while held, the reference moves along the drift slope of the
last clear ramp window (at most 2n entries), and such a hold ends only with a window wholly after it.

`in_flags` may carry STALE / ERR_WD / ERR_AW from the chip; STALE, ERR_WD and SATURATED samples do
not enter the window. Defaults and ranges: protocol/keys.toml [param] (generated into keys.PARAMS):
paper Table I (n = 100, alpha = 0.5 pF, max = base + 0.5 pF (eq. 23), touch = base + 1.0 pF
(eq. 24)); the beyond-the-paper defaults are from DESIGN.md. Tank defaults: keys.toml [tank].

Integer numerics (see DESIGN.md): capacitance rises as the count falls, so pF thresholds become
count offsets from the reference, computed with floats only in `_refresh` (parameter change, or the
reference moved more than REFRESH_FF from the linearisation point). The window keeps raw counts;
its sums are of deviations from an anchor count, quantised by `shift` and clamped at `dmax`, so
n * S2 and S1 ** 2 stay below 2**30 and nothing allocates per sample. The window's running sums
live in `standstill_window.py` (base class `Window`); flag masks come from `keys.py`. Both are
sibling modules in firmware/, so `import_firmware_module("standstill")` still imports it alone.
"""

import math
from array import array

# Flag masks and PROX_SCALE from the protocol's generated keys.py: a plain module in firmware/,
# importable alone like this one (the host's import_firmware_module puts firmware/ on sys.path), so
# the host and the board use one table. Re-exported here: the host reads standstill.CONTACT etc.
from keys import (  # noqa: F401 - re-exported for the host
    BASE_VALID,
    C_TANK_FF_DEFAULT,
    CONTACT,
    DEGRADED,
    ERR_AW,
    ERR_WD,
    F_REF_HZ_DEFAULT,
    FIN_SEL_DEFAULT,
    FROZEN,
    L_NH_DEFAULT,
    MOVING,
    PROX_SCALE,
    PROXIMITY,
    REASON_ABSORB,
    REASON_FIRST,
    REASON_MOVED,
    REASON_RECALIBRATE,
    SATURATED,
    STALE,
)
from keys import PARAMS as _TABLE
from standstill_window import Window

FULL_SCALE = 0x0FFFFFFF
REFRESH_FF = 100  # re-linearise when the reference has moved this far (error: DESIGN.md)
_MARGIN = 1.25  # dmax covers 1.25x the widest window that can still pass eq. (9)
_SMALL = 1 << 30  # not itself a small int: never use it on the per-sample path
_SMALL_MAX = 0x3FFFFFFF
FINE_FF = 300  # the fine (detrended) window sums cover this far around their anchor
RAMP_PCT = 200  # a window extrapolates its trend only if its detrended std is within this % of the floor
SLOPE_BITS = 8  # fractional bits of the drift slope carried through a hold (counts per window entry)
# reference_update reasons (Channel.event; main.py sends the frame with it as `reason`)
EV_FIRST, EV_ABSORB, EV_RECAL, EV_MOVED = REASON_FIRST, REASON_ABSORB, REASON_RECALIBRATE, REASON_MOVED

# name: (default, low, high), from the table (keys.toml [param]); period_us apart: it is the board's
# (main.App owns it and reports it in hello); a Channel takes it too, so the window step k below is
# computed here for the board and the host's offline pipeline alike.
PARAMS = {name: _TABLE[name] for name in _TABLE if name != "period_us"}
PERIOD_US = _TABLE["period_us"]


def window_step(window_step_us, period_us):
    """k: every k-th sample enters the standstill window, round(window_step_us / period_us) half up, >= 1."""
    k = (window_step_us + period_us // 2) // period_us
    return k if k > 1 else 1


def debounce_samples(debounce, debounce_us, period_us):
    """Consecutive conversions above touch before contact: those spanning debounce_us, >= debounce.

    The first conversion above touch starts the time, so contact is reported debounce_us (rounded
    down to whole periods) after it: at 100 Hz 20 ms is 3 conversions, at 150 ms the floor of 2
    (one period); a single-conversion spike never reaches 2.
    """
    n = 1 + debounce_us // period_us
    return n if n > debounce else debounce


def _count(c_pf, k):
    """Count for electrode capacitance c_pf given k = N * sqrt(C_total_pF) (sections 4.2-4.3)."""
    return k / math.sqrt(c_pf + 0.0)


class Channel(Window):
    """Tracker and detector for one electrode; see the module docstring for the API."""

    def __init__(
        self,
        l_nh=L_NH_DEFAULT,
        c_tank_ff=C_TANK_FF_DEFAULT,
        f_ref_hz=F_REF_HZ_DEFAULT,
        fin_sel=FIN_SEL_DEFAULT,
        **params,
    ):
        if l_nh <= 0 or c_tank_ff < 0 or f_ref_hz <= 0 or fin_sel not in (1, 2):
            raise ValueError("channel constants: l_nh > 0, c_tank_ff >= 0, f_ref_hz > 0, fin_sel 1/2")
        self.l_nh = l_nh
        self.c_tank_ff = c_tank_ff
        self.f_ref_hz = f_ref_hz
        self.fin_sel = fin_sel
        # N * sqrt(C_total) is constant: N = 2**28 / (fin_sel f_ref 2 pi sqrt(L C)), C in pF here
        self._k = 268435456.0 / (fin_sel * f_ref_hz * 2.0 * math.pi * math.sqrt(l_nh * 1e-9 * 1e-12))
        for name in PARAMS:
            setattr(self, name, PARAMS[name][0])
        self.period_us = PERIOD_US[0]
        self.wstep = 1  # k: every k-th sample enters the window (set_params computes it)
        self._debounce_n = debounce_samples(self.debounce, self.debounce_us, self.period_us)
        self._skip = 0  # samples still to skip before the next one enters the window
        self._span = self.n  # samples one window spans: n * k
        self.ring = None
        self._lin = 0  # linearisation point (count); 0 = not yet
        self.base = 0
        self.prox = 0
        self.flags = 0
        self.updates = 0  # accepted reference updates (eq. 9 satisfied and not held)
        self.refreshes = 0
        self._contact = False
        self._debounce_run = 0
        self._stuck = 0
        self._held = False
        self.shift = 0
        self.anchor = 0
        self.limited = False
        self.moving = False
        self.fshift = 0
        self.fdmax = 1
        self.floor = 0  # learned quiet noise floor: detrended n*SS of clear windows (fine quanta^2)
        self.qlim = 0  # quiet limit derived from floor and absorb_pct
        self.rlim = 0  # ramp limit derived from floor and RAMP_PCT
        self.resid = 0  # detrended n*SS of the current window (fine quanta^2), set when still
        self.trend = 0  # fitted line's end minus the window mean (counts), set when still
        self._quiet = 0  # consecutive held samples with a quiet, level window
        self.slope = 0  # drift of the last clear ramp window, counts per entry << SLOPE_BITS (0: none)
        self._carry = 0  # fractional counts of the slope not yet applied
        self._walk = 0  # window entries the reference has followed the slope in this hold
        self._clear = 0  # entries accepted in a row since the last hold (slope learnt at >= n only)
        self._calm = 0  # entries in a row not above the reference by freeze_ff (a walked hold ends at n)
        self._unsure = False  # DEGRADED latched from the first quiet held sample until the hold ends
        self.event = 0  # pending reference_update reason (EV_*); main.py sends and clears it
        self.ev_old = 0
        self.ev_new = 0
        self._rep_base = 0
        self._rep_age = 0
        self.set_params(**params)

    # ---- parameters (floats, allocation allowed) ---------------------------------------------
    def params(self):
        return {name: getattr(self, name) for name in PARAMS}

    def set_params(self, **kw):
        """Validate every value first (ValueError naming the parameter), then apply them all."""
        for name in kw:
            if name == "period_us":
                lo, hi = PERIOD_US[1], PERIOD_US[2]
            elif name not in PARAMS:
                raise ValueError("unknown parameter %r" % (name,))
            else:
                lo, hi = PARAMS[name][1], PARAMS[name][2]
            v = kw[name]
            if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                raise ValueError("%s: %r, valid integer %d..%d" % (name, v, lo, hi))
        touch = kw.get("touch_offset_ff", self.touch_offset_ff)
        if kw.get("hysteresis_ff", self.hysteresis_ff) >= touch:
            raise ValueError("hysteresis_ff: must be below touch_offset_ff (%d)" % touch)
        new_n = kw.get("n", self.n) != self.n or self.ring is None
        for name in kw:
            setattr(self, name, kw[name])
        self.wstep = window_step(self.window_step_us, self.period_us)
        self._debounce_n = debounce_samples(self.debounce, self.debounce_us, self.period_us)
        if self._debounce_run > self._debounce_n:
            self._debounce_run = self._debounce_n
        if self._skip >= self.wstep:
            self._skip = self.wstep - 1
        self._span = self.n * self.wstep
        if new_n:
            self.ring = array("i", [0] * self.n)
            self._reset_window(0)
        if self._lin:
            self._refresh(self._lin, True)

    def c_pf(self, raw):
        """Electrode capacitance of a count (float): host-side helper, not on the sample path."""
        if raw <= 0:
            return float("inf")
        return (self._k / raw) ** 2 - self.c_tank_ff / 1000.0

    def count(self, c_pf):
        """Count of an electrode capacitance (float)."""
        return _count(c_pf + self.c_tank_ff / 1000.0, self._k)

    def _offset(self, c0, d_ff):
        """Count offset N(c0) - N(c0 + d) (positive): a pF threshold above c0 in counts."""
        ct = c0 + self.c_tank_ff / 1000.0
        return int(_count(ct, self._k) - _count(ct + d_ff / 1000.0, self._k) + 0.5)

    def _refresh(self, lin, strict=False):
        """Thresholds in counts at linearisation point `lin` (secants of eq. 4, 3, 9 in counts)."""
        self._lin = lin
        self.refreshes += 1
        c0 = self.c_pf(lin)
        ct = c0 + self.c_tank_ff / 1000.0
        slope = lin / (2.0 * ct)  # |dN/dC| counts per pF (N ~ C^-1/2)
        self.k_max = max(1, self._offset(c0, self.max_offset_ff))
        self.k_touch = max(1, self._offset(c0, self.touch_offset_ff))
        self.k_clear = self._offset(c0, self.touch_offset_ff - self.hysteresis_ff)
        self.k_freeze = max(1, self._offset(c0, self.freeze_ff))
        self.k_band = max(1, self._offset(c0, REFRESH_FF))
        self.k_drift = self._offset(c0, self.drift_ff) >> 1  # a window's trend end offset is half its rise
        self.k_report = max(1, self._offset(c0, self.report_ff))
        ps = 0
        while (self.k_max >> ps) * PROX_SCALE >= _SMALL:
            ps += 1
        self._ps = ps
        n = self.n
        alpha_cnt = self.alpha_ff / 1000.0 * slope
        dmax = 32767 // n  # |S1| <= n * dmax < 2**15, so S1**2 and n * S2 < 2**30
        need = _MARGIN * alpha_cnt * math.sqrt(2.0 * (n - 1))  # widest window with s < alpha
        shift = 0
        while (dmax - 1) << shift < need:
            shift += 1
        self.limited = False
        while shift and n * ((dmax + 1) << shift) >= _SMALL:
            if strict:
                msg = "alpha_ff: %d fF is too large for n = %d at this channel"
                raise ValueError(msg % (self.alpha_ff, n))
            shift -= 1  # cannot happen with sane channel constants; eq. (9) then errs towards "moving"
            self.limited = True
        alpha_q = alpha_cnt / (1 << shift)
        self.var_limit = min(_SMALL - 1, int(alpha_q * alpha_q * n * (n - 1)))  # eq. (8)-(9)
        self.dmax = dmax
        self._limits()
        fdmax = 16383 // n  # fine sums: n*S2, S1^2 and 3*(U/n)^2 all < 2**28
        fine_cnt = FINE_FF / 1000.0 * slope
        fshift = 0
        while (fdmax - 1) << fshift < fine_cnt:
            fshift += 1
        if fshift != self.fshift or fdmax != self.fdmax:
            self.fshift, self.fdmax = fshift, fdmax
            self.floor = self.qlim = self.rlim = 0  # a new quantum: learn the floor again
            if self.count_in:
                self._rebuild_fine(self.ring[(self.pos - 1) % n])
        if shift != self.shift:
            self.shift = shift
            if self.count_in:  # re-anchor at the newest sample: keeps the dmax argument of DESIGN.md
                self._rebuild(self.ring[(self.pos - 1) % n])

    def _limits(self):
        """Quiet and ramp limits on the detrended n*SS from the floor (percent of the floor's std)."""
        f, pct = self.floor, self.absorb_pct
        self.qlim = (f // 100) * pct // 100 * pct
        self.rlim = (f // 100) * RAMP_PCT // 100 * RAMP_PCT

    def recalibrate(self):
        """Accept the current window as the reference (host command); no window -> no reference."""
        m = self.window_mean()
        old = self.base
        self.base = m
        self._release(True)
        if m:
            self._accept(m, EV_RECAL, old)

    def _release(self, forget_drift):
        """End a hold (and its quiet run, DEGRADED latch, drift walk); `forget_drift` also drops
        the drift slope and the run of clear entries it is learnt from (recalibrate, motion)."""
        self._held = False
        self._stuck = 0
        self._quiet = 0
        self._unsure = False
        self._walk = 0
        if forget_drift:
            self.slope = self._clear = 0

    def set_moving(self, moving):
        """Host motion mode: while moving the window is not a standstill window (the pose changes
        the reference), so updates are held; back at still the window restarts from still data."""
        moving = bool(moving)
        if self.moving and not moving:
            self._reset_window(0)
            self._skip = 0
            self._release(True)  # the drift seen before the motion is not this pose's
        self.moving = moving

    def _event(self, reason, old, new):
        self.event = reason
        self.ev_old = old
        self.ev_new = new
        self._rep_base = new
        self._rep_age = 0

    def _accept(self, m, reason=0, old=0):
        """Take m as the reference; note a reference_update when it is one worth reporting."""
        if reason:
            self._event(reason, old, m)
        elif not old:
            self._event(EV_FIRST, 0, m)
        elif self._rep_age >= self._span and (
            m - self._rep_base > self.k_report or self._rep_base - m > self.k_report
        ):
            self._event(EV_MOVED, self._rep_base, m)  # rate-limited: one per window span at most
        self.base = m
        self.updates += 1
        lin = self._lin
        if m - lin > self.k_band or lin - m > self.k_band:
            self._refresh(m)

    # ---- per sample (integers only) ----------------------------------------------------------
    def step(self, raw, in_flags=0):
        """One sample: window, eq. (9) update with freeze, eqs. (3)-(4) with debounce/hysteresis."""
        flags = in_flags & (ERR_WD | ERR_AW | STALE)
        if raw <= 0 or raw >= FULL_SCALE:
            flags |= SATURATED
        if flags & (STALE | ERR_WD | SATURATED):
            self.flags = flags | (self.flags & (CONTACT | PROXIMITY | BASE_VALID | DEGRADED | FROZEN))
            return self.flags
        if not self._lin:
            self.anchor = raw
            self._refresh(raw)
        if self._rep_age < _SMALL_MAX:
            self._rep_age += 1
        base = self.base
        if self.moving:
            flags |= MOVING  # host: the arm moves; its pose model is in charge, the window waits
        elif self._skip and self.base:
            # decimated once a reference exists: this sample is detected against it, not windowed.
            # Until the first reference (boot, recalibrate) every sample enters, so a board has a
            # reference after n samples instead of n * k.
            self._skip -= 1
        else:
            self._skip = self.wstep - 1  # every k-th sample (a point sample) enters the window
            self._push(raw)
            if self._held and self.slope and self._walk < self._span_entries():
                base = self._follow_drift()
            if base - raw > self.k_freeze:
                self._calm = 0
            elif self._calm < self.n:
                self._calm += 1
            if self.f_far and self.f_age >= self.n:
                self._rebuild_fine(raw)  # fine sums re-anchored at most once per window
            if self.still():
                base = self._standstill(raw, base)
            else:
                self._clear = 0  # not a standstill window: no drift slope from what follows it
        if not base:
            self.prox = 0
            self.flags = flags
            return flags
        flags |= BASE_VALID
        if self.limited:
            flags |= DEGRADED
        dc = base - raw  # > 0: capacitance above the reference
        k_max = self.k_max
        if dc <= 0:
            prox = 0
        elif dc >= k_max:
            prox = PROX_SCALE
        else:
            ps = self._ps
            prox = ((dc >> ps) * PROX_SCALE + ((k_max >> ps) >> 1)) // (k_max >> ps)  # eq. (4)
        self.prox = prox
        if prox > 0:
            flags |= PROXIMITY
        if dc > self.k_touch:  # eq. (3), (b): held for debounce_us (>= `debounce` samples)
            if self._debounce_run < self._debounce_n:
                self._debounce_run += 1
            if self._debounce_run >= self._debounce_n:
                self._contact = True
        else:
            self._debounce_run = 0
            if dc <= self.k_clear:  # (b): hysteresis
                self._contact = False
        if self._contact:
            flags |= CONTACT
        if self._held:
            flags |= FROZEN
            if self._stuck < _SMALL_MAX:
                self._stuck += 1
            if self._unsure or (self.stuck_timeout and self._stuck >= self.stuck_timeout):
                flags |= DEGRADED  # (c): report, do not silently clear; unsure while absorbing
        self.flags = flags
        return flags

    def _span_entries(self):
        """Window entries a hold may carry the drift for: two windows (a touch, then its window clearing)."""
        return self.n << 1

    def _follow_drift(self):
        """Held: move the reference along the drift measured before the hold (one window entry)."""
        self._walk += 1
        acc = self._carry + self.slope
        d = acc >> SLOPE_BITS
        self._carry = acc - (d << SLOPE_BITS)
        self.base += d
        return self.base

    def _standstill(self, raw, base):
        """Eq. (9) holds: update the reference, hold it (freeze), or absorb a held level (DESIGN.md)."""
        m = self.window_mean()
        self._fine_stats()
        resid, trend = self.resid, self.trend
        clean = not self.f_far and self.floor
        if clean and resid <= self.rlim and -self.k_drift <= trend <= self.k_drift:
            m += trend  # a clean ramp (drift): the reference is the line's end, not the lagging mean
        k = self.k_freeze
        # a hold whose reference walked along the drift ends only when the window is wholly after
        # the hand: its mean, with the hand's samples in it, would otherwise become the reference
        walked = self._walk and self._calm < self.n
        if base and self.freeze and (self._contact or base - m > k or base - raw > k or walked):
            self._held = True  # (a): a still hand/body is not taken as the reference
            self._clear = 0
            kd = self.k_drift if self.k_drift > k else k
            level = -kd <= trend <= kd  # level, or a ramp no steeper than drift
            if clean and not self._contact and level and resid <= self.qlim:
                self._quiet += 1  # far stiller than a living hand: a block or the environment
                if self.absorb and self._quiet >= self.absorb >> 1:
                    self._unsure = True  # DEGRADED for the second half of the run, before absorbing
            else:
                self._quiet = 0
            if self.absorb and self._quiet >= self.absorb:
                self._release(False)
                self._accept(m, EV_ABSORB, base)
                return m
            return base
        if not self._held and self.prox == 0 and not self.f_far:
            f = self.floor  # clear and accepted: learn the channel's quiet floor
            self.floor = resid if not f else f + ((resid - f) >> 4)
            self._limits()
            # the drift a hold carries on: a clean ramp steeper than noise (trend = slope * (n-1)/2)
            # and only from a window wholly after the last hold (a hand leaving the window is a ramp too)
            if self._clear < self.n:
                self._clear += 1
            ramp = clean and resid <= self.rlim and -self.k_drift <= trend <= self.k_drift
            if self._clear >= self.n and ramp and (trend > self.k_freeze >> 2 or -trend > self.k_freeze >> 2):
                self.slope = (trend << (SLOPE_BITS + 1)) // (self.n - 1)
            else:
                self.slope = 0
        self._release(False)
        self._accept(m, 0, base)
        return m

    def update(self, raw, in_flags=0):
        """Host convenience: step() and return (base, prox, flags)."""
        self.step(raw, in_flags)
        return self.base, self.prox, self.flags
