"""standstill.py against a float64 numpy oracle of paper eqs. (3), (4), (7)-(9), and its features.

Tolerances (derived in firmware/DESIGN.md, checked here sample by sample):
- eq. (9) decision: agrees wherever |s - alpha| > tol_s, tol_s = quantisation (0.5 * 2**shift counts)
  + linearisation of alpha at the reference (1.5 * |dC| / C_total * alpha) + the window's own
  non-linearity (1.5 * range / C_total * alpha);
- reference (eq. 7): within 1 count + 0.9 * s^2 / C_total pF of the window mean in pF (the mean of
  counts is not the mean of pF: second order in s);
- prox (eq. 4): within PROX_TOL of the exact value computed from the device's own reference;
- contact (eq. 3): agrees wherever |c - touch| > 3 fF.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from capskin.paths import FIRMWARE_DIR, import_firmware_module
from hypothesis import given, settings
from hypothesis import strategies as st

standstill = import_firmware_module("standstill")
keys = import_firmware_module("keys")

PROX_TOL = 6  # of 1000, measured max 4 (see DESIGN.md)


def chan(**kw):
    """A Channel with window_step_us = period_us: k = 1, every sample enters the window (the behaviour
    before decimation; these tests are of the window itself, sample by sample)."""
    return standstill.Channel(**{"window_step_us": 10000, **kw})


def counts_for(ch, c_pf: np.ndarray) -> np.ndarray:
    return np.array([int(round(ch.count(float(c)))) for c in c_pf], dtype=np.int64)


def exact_pf(ch, raw: np.ndarray) -> np.ndarray:
    return (ch._k / raw.astype(np.float64)) ** 2 - ch.c_tank_ff / 1000.0


segment = st.tuples(
    st.integers(20, 400),  # length in samples
    st.sampled_from(["flat", "ramp", "step"]),
    st.floats(-3.0, 3.0),  # level change, pF
    st.sampled_from([0.002, 0.05, 0.3, 0.45, 0.55, 0.8]),  # noise std, pF (around alpha too)
)


def build(segments, seed: int, start_pf: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out, level = [], start_pf
    for length, kind, delta, noise in segments:
        if kind == "ramp":
            base = level + np.linspace(0, delta, length)
        elif kind == "step":
            base = np.full(length, level + delta)
        else:
            base = np.full(length, level)
        level = float(base[-1])
        out.append(base + rng.normal(0, noise, length))
    return np.clip(np.concatenate(out), 1.0, 400.0)


@settings(max_examples=25, deadline=None)
@given(
    segments=st.lists(segment, min_size=4, max_size=12).filter(lambda s: sum(x[0] for x in s) >= 300),
    seed=st.integers(0, 2**32 - 1),
    start_pf=st.floats(20.0, 150.0),
    n=st.sampled_from([20, 100, 250]),
    alpha_ff=st.sampled_from([200, 500, 1000]),
)
def test_matches_float64_oracle(segments, seed, start_pf, n, alpha_ff):
    ch = chan(
        n=n,
        alpha_ff=alpha_ff,
        freeze=0,
        debounce=1,
        debounce_us=0,
        hysteresis_ff=0,
        stuck_timeout=0,
        drift_ff=0,
    )
    c_in = build(segments, seed, start_pf)
    raw = counts_for(ch, c_in)
    c = exact_pf(ch, raw)  # what the counts really mean
    alpha = alpha_ff / 1000.0
    ct_tank = ch.c_tank_ff / 1000.0
    win = np.lib.stride_tricks.sliding_window_view(c, n)
    s_all, m_all = win.std(axis=1, ddof=1), win.mean(axis=1)
    r_all = win.max(axis=1) - win.min(axis=1)
    checked = 0
    for i, r in enumerate(raw):
        before = ch.updates
        lin_pf = ch.c_pf(ch._lin) if ch._lin else float(c[i])
        base, prox, flags = ch.update(int(r))
        updated = ch.updates > before
        if i >= n - 1:
            j = i - n + 1
            s, m = s_all[j], m_all[j]
            ct = m + ct_tank
            slope = ch._lin / (2 * (lin_pf + ct_tank))
            tol_s = 0.5 * 2**ch.shift * np.sqrt(n / (n - 1)) / slope
            tol_s += alpha * 1.5 * (abs(m - lin_pf) + r_all[j]) / ct + 1e-4
            if s < alpha - tol_s:
                assert updated, (i, s, alpha, tol_s)
                tol_m = 1.0 / (ch.count(m) / (2 * ct)) + 0.9 * s * s / ct + 1e-6
                assert abs(ch.c_pf(base) - m) <= tol_m, (i, ch.c_pf(base), m, tol_m)
                checked += 1
            elif s > alpha + tol_s:
                assert not updated, (i, s, alpha, tol_s)
        if base:
            assert flags & keys.BASE_VALID
            base_pf = ch.c_pf(base)
            want = int(np.clip((c[i] - base_pf) / 0.5, 0.0, 1.0) * 1000 + 0.5)
            assert abs(prox - want) <= PROX_TOL, (i, prox, want)
            assert bool(flags & keys.PROXIMITY) == (prox > 0)
            touch = base_pf + 1.0
            if abs(c[i] - touch) > 0.003:
                assert bool(flags & keys.CONTACT) == (c[i] > touch), (i, c[i], touch)
        else:
            assert prox == 0 and not flags & (keys.BASE_VALID | keys.CONTACT)
    assert checked or not (s_all < alpha - 0.1).any()


@settings(max_examples=40, deadline=None)
@given(
    raws=st.lists(st.integers(1, (1 << 28) - 2), min_size=1, max_size=300),
    n=st.integers(2, 120),
    alpha_ff=st.integers(1, 3000),
)
def test_sums_stay_small_ints_for_any_counts(raws, n, alpha_ff):
    """Invariant: every per-sample quantity fits a MicroPython small int (|v| < 2**30)."""
    ch = chan(n=n, alpha_ff=alpha_ff, l_nh=18000, c_tank_ff=33000)
    for r in raws:
        ch.step(r)
        for v in (ch.s1, ch.s2, ch.s1f, n * ch.s2, ch.s1 * ch.s1, ch.var_limit, (ch.k_max >> ch._ps) * 1000):
            assert abs(v) < 2**30
        assert 0 <= ch.prox <= 1000
        assert 0 <= ch.count_in <= n and 0 <= ch.n_far <= ch.count_in


def test_flag_masks_equal_keys():
    """standstill re-exports the flag masks of firmware/keys.py (the host reads them from it)."""
    names = ("CONTACT", "PROXIMITY", "BASE_VALID", "DEGRADED", "FROZEN", "ERR_WD", "ERR_AW", "STALE")
    for name in (*names, "SATURATED", "MOVING", "PROX_SCALE"):
        assert getattr(standstill, name) == getattr(keys, name)
    loaded = sys.modules["capskin._firmware.keys"]
    assert Path(loaded.__file__).resolve() == (FIRMWARE_DIR / "keys.py").resolve()
    assert standstill.CONTACT is keys.CONTACT and "keys" not in sys.modules  # namespaced, not on sys.path
    for name in keys.PARAM_NAMES:
        assert name == "period_us" or name in standstill.PARAMS


def test_standstill_imports_alone_in_a_fresh_interpreter():
    """The host's way in: import_firmware_module("standstill") with nothing else imported first."""
    code = (
        "from capskin.paths import import_firmware_module as imp; ss = imp('standstill'); "
        "ch = ss.Channel(); print(ch.update(12_500_000)[2] & ss.DEGRADED, ss.CONTACT, len(ss.PARAMS))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["0", "1", str(len(standstill.PARAMS))]


def test_table_one_defaults_and_param_errors():
    ch = standstill.Channel()
    p = ch.params()
    assert (p["n"], p["alpha_ff"], p["max_offset_ff"], p["touch_offset_ff"]) == (100, 500, 500, 1000)
    with pytest.raises(ValueError, match="alpha_ff"):
        ch.set_params(alpha_ff=0)
    with pytest.raises(ValueError, match="unknown parameter"):
        ch.set_params(bogus=1)
    with pytest.raises(ValueError, match="hysteresis_ff"):
        ch.set_params(hysteresis_ff=2000)
    with pytest.raises(ValueError, match="n:"):
        ch.set_params(n=1.5)
    assert ch.params() == p  # nothing applied


def run(ch, c_pf):
    out = []
    for c in c_pf:
        out.append(ch.update(int(round(ch.count(float(c))))))
    return out


def steady(k, level=68.0, noise=0.005, seed=0):
    return level + np.random.default_rng(seed).normal(0, noise, k)


def test_freeze_keeps_a_still_hand_out_of_the_reference():
    hand = np.concatenate([steady(300), steady(600, level=68.8, seed=1)])
    off = chan(freeze=0)
    on = chan(freeze=1, stuck_timeout=400, absorb=0)  # no tremor: absorb would take it
    r_off, r_on = run(off, hand), run(on, hand)
    base_off_pf = off.c_pf(r_off[-1][0])
    assert abs(base_off_pf - 68.8) < 0.02 and r_off[-1][1] == 0  # paper: the hand became the reference
    assert abs(on.c_pf(r_on[-1][0]) - 68.0) < 0.05 and r_on[-1][1] > 900  # held: still near
    assert r_on[-1][2] & keys.FROZEN and r_on[-1][2] & keys.DEGRADED  # (c) stuck -> degraded
    assert not r_on[300 + 350][2] & keys.DEGRADED  # not before stuck_timeout
    # the hand leaves: the reference is accepted again, FROZEN and DEGRADED clear
    r_back = run(on, steady(200, seed=3))
    assert not r_back[-1][2] & (keys.FROZEN | keys.DEGRADED)
    on.recalibrate()
    assert abs(on.c_pf(on.base) - 68.0) < 0.01


def test_debounce_and_hysteresis():
    ch = chan(debounce=3, hysteresis_ff=200, freeze=1)
    run(ch, steady(150))
    base_pf = ch.c_pf(ch.base)
    seq = [base_pf + d for d in (1.1, 1.1, 0.2, 1.1, 1.1, 1.1, 0.9, 0.85, 0.79, 0.5)]
    contact = [bool(f & keys.CONTACT) for _, _, f in run(ch, seq)]
    assert contact == [False, False, False, False, False, True, True, True, False, False]


def test_stale_and_saturated_do_not_enter_the_window():
    ch = chan()
    run(ch, steady(150))
    base, count_in = ch.base, ch.count_in
    _, _, f = ch.update(0)
    assert f & keys.SATURATED and f & keys.BASE_VALID
    _, _, f = ch.update(12_000_000, keys.STALE)
    assert f & keys.STALE
    assert (ch.base, ch.count_in) == (base, count_in)


def _run_level(ch, rng, c_pf: float, samples: int, noise_pf: float, extra_pf: float = 0.0) -> list[int]:
    """Feed a level with white noise plus extra (a living hand's tremor) noise; return the flags."""
    out = []
    for _ in range(samples):
        c = c_pf + rng.normal(0, noise_pf) + rng.normal(0, extra_pf)
        out.append(ch.step(int(round(ch.count(c)))))
    return out


def _block_and_hand(seed: int, noise_ff: int, rise_ff: int) -> tuple[bool, bool]:
    """One trial: (block absorbed with DEGRADED and EV_ABSORB first, hand kept out and FROZEN)."""
    rng = np.random.default_rng(seed)
    noise = noise_ff / 1000.0
    block, hand = chan(), chan()
    for ch in (block, hand):
        _run_level(ch, rng, 68.0, 300, noise)
        assert ch.floor > 0 and ch.base
    base0, block.event = hand.base, 0
    flags = _run_level(block, rng, 68.0 + rise_ff / 1000.0, 600, noise)
    first_deg = next((i for i, f in enumerate(flags) if f & standstill.DEGRADED), None)
    first_clear = next((i for i, f in enumerate(flags) if not f & standstill.FROZEN and i > 0), None)
    block_ok = (
        first_deg is not None
        and first_clear is not None
        and first_deg < first_clear  # unsure is reported before the level is taken in
        and block.event == standstill.EV_ABSORB
        and abs(block.c_pf(block.base) - (68.0 + rise_ff / 1000.0)) < 0.01
    )
    flags = _run_level(hand, rng, 68.0 + rise_ff / 1000.0, 1500, noise, extra_pf=noise * 1.12)
    hand_ok = hand.base == base0 and bool(flags[-1] & standstill.FROZEN)  # never silently the reference
    return block_ok, hand_ok


@pytest.mark.parametrize("rise_ff", [300, 800])
def test_a_still_block_is_absorbed_after_degraded_a_trembling_hand_is_not(rise_ff):
    """Issue 4 (a): a held level far stiller than a hand (the block) becomes the reference, with
    DEGRADED shown first and an EV_ABSORB event; the same level with tremor-like extra variance
    (std 1.5x the channel's floor) stays held (FROZEN) for 15 s. The floor is learned from 3 s of
    clear samples, so the separation is statistical: over 900 random trials 0.6 % of blocks were
    not absorbed within 6 s and 0.8 % of hands were absorbed (DESIGN.md). Fixed seeds, so the
    counts are exact and a change of the rule shows as a changed count, not as a flaky run."""
    trials = [_block_and_hand(seed, noise_ff, rise_ff) for seed in range(20) for noise_ff in (5, 10, 15)]
    blocks_missed = sum(not b for b, _ in trials)
    hands_absorbed = sum(not h for _, h in trials)
    assert blocks_missed <= 2 and hands_absorbed <= 2, (blocks_missed, hands_absorbed)


def test_contact_is_never_absorbed_and_drift_is_followed_without_lag():
    rng = np.random.default_rng(5)
    ch = chan()
    _run_level(ch, rng, 68.0, 300, 0.01)
    base0 = ch.base
    flags = _run_level(ch, rng, 69.5, 3000, 0.005)  # a still, noise-free-ish contact for 30 s
    assert ch.base == base0 and all(f & standstill.CONTACT for f in flags[10:])
    # drift_large's steepest part: 15 fF/sample... here 2.5 pF over 1500 samples (1.7 fF/sample)
    ch = chan()
    _run_level(ch, rng, 68.0, 300, 0.01)
    lag = []
    for i in range(1500):
        c = 68.0 + 2.5 * i / 1500
        f = ch.step(int(round(ch.count(c + rng.normal(0, 0.01)))))
        assert not f & (standstill.FROZEN | standstill.CONTACT)
        lag.append(c - ch.c_pf(ch.base))
    assert max(lag[300:]) < 0.03  # the paper's plain mean would lag by n/2 samples = 0.083 pF


def test_moving_holds_updates_and_restarts_the_window():
    rng = np.random.default_rng(1)
    ch = chan()
    _run_level(ch, rng, 68.0, 200, 0.01)
    base0, updates = ch.base, ch.updates
    ch.set_moving(True)
    flags = _run_level(ch, rng, 67.0, 200, 0.01)  # the pose lowers the capacitance: not a standstill
    assert ch.base == base0 and ch.updates == updates and all(f & standstill.MOVING for f in flags)
    ch.set_moving(False)
    _run_level(ch, rng, 67.5, ch.n - 1, 0.01)
    assert ch.base == base0  # the window holds only still samples and is not full yet
    _run_level(ch, rng, 67.5, 1, 0.01)
    assert abs(ch.c_pf(ch.base) - 67.5) < 0.005 and ch.event  # first still window: reported


def test_reference_update_events_are_rate_limited():
    ch = chan(report_ff=20)
    events = []
    for i in range(3000):  # 1 pF over 3000 samples: 0.33 fF per sample
        ch.step(int(round(ch.count(68.0 + i / 3000))))
        if ch.event:
            events.append((i, ch.event))
            ch.event = 0
    assert events[0][1] == standstill.EV_FIRST
    gaps = [b[0] - a[0] for a, b in zip(events, events[1:], strict=False)]
    assert all(e == standstill.EV_MOVED for _, e in events[1:]) and len(events) > 5
    assert min(gaps) >= ch.n  # at most one per window


def _drift_then_touch(
    ch, rng, hold: int, rate_pf: float, forget_slope: bool = False
) -> list[tuple[int, int, int]]:
    """A clean drift (rate_pf per sample) for 400 samples, a contact (+1.5 pF) for `hold` samples,
    then the drift alone again for 150 samples; (base, prox, flags) per sample from the contact on."""

    def c_at(i: int) -> float:
        return 68.0 + rate_pf * i + rng.normal(0, 0.005)

    for i in range(400):
        ch.step(int(round(ch.count(c_at(i)))))
    slope = ch.slope
    if forget_slope:
        ch.slope = 0  # what the tracker did before it carried the drift through a hold
    out = []
    for i in range(400, 400 + hold + 150):
        touch = 1.5 if i < 400 + hold else 0.0
        out.append(ch.update(int(round(ch.count(c_at(i) + touch)))))
    return slope, out


def test_a_hold_carries_the_drift_measured_before_it():
    """drift_large after a touch: the reference is held under the hand (FROZEN) but moves on along
    the drift the clear windows before it measured, so when the hand leaves there is no false
    proximity; without that (slope forgotten) the reference is 60 samples of drift behind."""
    rate = 0.0025  # pF per sample: 0.017 pF/s at 0.15 s, drift_large's steepest
    ch = chan(period_us=150000, window_step_us=150000)
    slope, res = _drift_then_touch(ch, np.random.default_rng(3), 60, rate)
    assert slope < 0  # capacitance up: counts down
    assert all(f & standstill.FROZEN and f & standstill.CONTACT for _, _, f in res[5:60])
    after = [p for _, p, _ in res[65:]]
    assert max(after) < 0.2 * standstill.PROX_SCALE, max(after)  # below the scorer's detection level
    old = chan(period_us=150000, window_step_us=150000)
    _, res_old = _drift_then_touch(old, np.random.default_rng(3), 60, rate, forget_slope=True)
    assert min(p for _, p, _ in res_old[65:80]) > 0.2 * standstill.PROX_SCALE  # the old lag shows


def test_the_drift_walk_is_bounded_and_learnt_only_from_windows_after_a_hold():
    rate = 0.0025
    ch = chan(period_us=150000, window_step_us=150000)
    _, res = _drift_then_touch(ch, np.random.default_rng(4), 3 * ch.n, rate)  # a hold of three windows
    bases = [b for b, _, _ in res[: 3 * ch.n]]
    walk = 2 * ch.n
    assert bases[walk - 10] != bases[0] and len(set(bases[walk + 5 : 3 * ch.n])) == 1  # stops after 2n
    # no drift; a contact leaves; the windows holding its departure are a ramp: no slope from them
    rng = np.random.default_rng(5)
    ch = chan(period_us=150000, window_step_us=150000)
    _run_level(ch, rng, 68.0, 300, 0.005)
    _run_level(ch, rng, 69.5, 60, 0.005)
    _run_level(ch, rng, 68.0, ch.n // 2, 0.005)  # half a window after the hand left
    assert ch.slope == 0
    base = ch.base
    flags = _run_level(ch, rng, 69.5, 60, 0.005)  # a second touch: held where it was
    assert ch.base == base and all(f & standstill.FROZEN for f in flags[5:])


DRIFT_HOLD_MP = """
import micropython
import standstill
ch = standstill.Channel(period_us=150000, window_step_us=150000)
x = 7
def noisy(c):
    global x
    x = (x * 1103 + 12345) & 0x3FFFF
    return c + (x & 0x3FF) - 512  # +-8 fF
for i in range(400):  # a clean drift: the count falls 155 per sample (~2.5 fF)
    ch.step(noisy(12500000 - 155 * i))
slope = ch.slope
def run(a, b, worst):
    for i in range(a, b):
        touch = 93000 if i < 460 else 0  # ~ +1.5 pF for 60 samples
        ch.step(noisy(12500000 - 155 * i - touch))
        if i >= 465 and ch.prox > worst:
            worst = ch.prox
    return worst
worst = walked = 0  # globals exist before the lock (a new global would allocate)
micropython.heap_lock()  # the hold, walked along the drift (a reference update may refresh floats)
try:
    worst = run(400, 540, 0)
    walked = ch._walk
finally:
    micropython.heap_unlock()
worst = run(540, 610, worst)
print(slope, worst, walked)
"""


def test_the_drift_walk_runs_on_micropython_without_allocating(micropython):
    """The hold that carries the drift, on the board's interpreter, under heap_lock while held (the
    update after it may re-linearise in floats, as any reference move past REFRESH_FF does): a slope
    was learnt, the reference walked, and after the hand no sample reads as proximity level 0.2."""
    slope, worst, walked = micropython.run(DRIFT_HOLD_MP, timeout=120).text.split()
    assert int(slope) < 0 and int(worst) < 200 and int(walked) > 100
