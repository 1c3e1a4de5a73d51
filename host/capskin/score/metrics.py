"""Scoring one method's decisions against a scenario's truth. Definitions (per electrode, then
summed or pooled over the electrodes of the scenario; docs/scores.md repeats them):

- **contact event** (truth): a maximal run of samples whose truth state is CONTACT.
- **detected**: the method reports contact at least once in [onset, end + CONTACT_GRACE_S].
  **Contact recall** = detected events / events.
- **latency**: time of the first such report minus the onset (first truth-contact sample), for
  detected events; the table gives the median and the maximum over all events of the scenario.
- **contact time**: over the truth-contact samples from each event's onset + CONTACT_GRACE_S to its
  end, the fraction where the method reports contact: a contact must last as long as the touch (a
  reference that takes the resting hand in reads "clear" while it is still there).
- **false contact event**: a maximal run of reported contact that overlaps no truth event's
  window [onset - CONTACT_GRACE_S, end + RELEASE_GRACE_S] on the same electrode.
- **proximity recall**: over samples whose truth state is PROXIMITY and whose hand share is at
  least PROX_TRUTH_MIN_PF (level 0.4 with a perfect reference, the hand within ~11 mm), the
  fraction where the method reports proximity (level >= DETECT_LEVEL) or contact.
- **proximity false rate**: over samples whose truth state is NONE, the fraction where the method
  reports proximity (level >= DETECT_LEVEL) or contact.
- **unsure**: over all samples, the fraction where the method says it is unsure: no trusted
  reference (capskin "learning"/"paused", a baseline before its first reference) or degraded.
  Unsure is neither a detection nor a false alarm: it is not credited in recall (a robot must
  treat it as "not clear", which costs availability, not safety) and it is not counted in the
  proximity false rate unless the method also reports proximity or contact. Its own column
  shows how much of the time each method was unsure.
- **reference error**: RMS of (method's reference - true reference) in pF over the samples where
  the method has a trusted reference (unsure samples are not counted: see "unsure").
- **update delay** (scenarios with scripted environment changes, `SkinSource.env_settled_s`): for
  each change, on each electrode whose reference is off by more than UPDATE_TOL_PF when the
  change has settled, the time from settling to the first sample from which the error stays
  within UPDATE_TOL_PF for UPDATE_HOLD_S (or up to the next change / the end); infinite if that
  never happens. The table gives the maximum. UPDATE_TOL_PF = DETECT_LEVEL * c_max offset: the
  error no longer reads as proximity. The paper's own delays (Fig. 12b 14.3 s, 12d 14.4 s) are
  printed beside it.
- **settled reference error**: RMS of the reference error over the samples from settling +
  SETTLED_ALLOW_S to the next change or the end (trusted-reference samples only). SETTLED_ALLOW_S
  is the paper's ~14 s update plus a margin: a method that updates as the paper's does is
  measured on its updated reference.
- **outside the change allowance** (scenarios with scripted environment changes,
  `SkinSource.env_changes_s`): the proximity false rate and the reference error over the samples
  outside every allowance [change start, change complete + SETTLED_ALLOW_S]. Inside it the object
  being carried in reads as something near the link, and a method that holds its reference there
  (the paper's window, a freeze) reports proximity and a reference error by design; what is judged
  is that the update comes within the allowance (update delay) and that nothing is left after it.
- **reference error after learning** (`learnt_s`, the scenario's `first_sweep_s`): the reference
  error over the samples from learnt_s on that are outside every change allowance. A pose model
  cannot know a pose before it has seen it; after the first sweep it has seen every pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from capskin.sim.physics import CONTACT, NONE, PROXIMITY

CONTACT_GRACE_S = 0.5
RELEASE_GRACE_S = 1.0
DETECT_LEVEL = 0.2
PROX_TRUTH_MIN_PF = 0.2
UPDATE_TOL_PF = DETECT_LEVEL * 0.5  # level 0.2 of the 0.5 pF c_max offset (eq. 23)
UPDATE_HOLD_S = 3.0
SETTLED_ALLOW_S = 20.0


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (first, last) inclusive sample indices."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


@dataclass(frozen=True)
class Score:
    """One method on one scenario (all electrodes pooled)."""

    contact_events: int
    contact_detected: int
    latencies_s: tuple[float, ...]
    false_contacts: int
    prox_recall: float  # NaN when the scenario has no proximity samples to count
    prox_false_rate: float
    ref_rms_pf: float
    duration_s: float
    unsure_frac: float = 0.0
    update_delays_s: tuple[float, ...] = ()  # one per (change, electrode) that needed an update
    settled_rms_pf: float = math.nan  # NaN without environment changes (or no trusted samples)
    prox_false_outside: float = math.nan  # outside the change allowances; NaN without changes
    contact_time: float = math.nan  # NaN without contact events
    ref_rms_outside_pf: float = math.nan
    ref_rms_learnt_pf: float = math.nan  # from learnt_s on, outside the change allowances

    @property
    def contact_recall(self) -> float:
        return self.contact_detected / self.contact_events if self.contact_events else math.nan

    @property
    def latency_median_s(self) -> float:
        return float(np.median(self.latencies_s)) if self.latencies_s else math.nan

    @property
    def latency_max_s(self) -> float:
        return max(self.latencies_s) if self.latencies_s else math.nan

    @property
    def update_delay_max_s(self) -> float:
        return max(self.update_delays_s) if self.update_delays_s else math.nan


def update_delays(
    t_s: np.ndarray, err_pf: np.ndarray, settled_s: Sequence[float], tol_pf: float = UPDATE_TOL_PF
) -> tuple[float, ...]:
    """Update delay per (change, electrode) that needed one; err_pf is |base - ref| (T x K, NaN =
    no trusted reference, which never counts as within tolerance)."""
    out: list[float] = []
    ends = [*settled_s[1:], math.inf]
    for t_set, t_next in zip(settled_s, ends, strict=True):
        span = (t_s >= t_set) & (t_s < t_next)
        idx = np.flatnonzero(span)
        if not idx.size:
            continue
        ok = np.nan_to_num(err_pf[idx], nan=math.inf) <= tol_pf
        ts = t_s[idx]
        for k in range(err_pf.shape[1]):
            if ok[0, k]:
                continue  # nothing to update on this electrode
            delay = math.inf
            bad_after = np.flatnonzero(~ok[:, k])  # a start i is good if no bad sample in [i, i + hold]
            for i in np.flatnonzero(ok[:, k]):
                later_bad = bad_after[bad_after > i]
                if not later_bad.size or ts[later_bad[0]] > ts[i] + UPDATE_HOLD_S:
                    delay = float(ts[i] - t_set)
                    break
            out.append(delay)
    return tuple(out)


def settled_rms(t_s: np.ndarray, err_pf: np.ndarray, settled_s: Sequence[float]) -> float:
    """RMS of the signed reference error from each settling + SETTLED_ALLOW_S to the next change."""
    mask = np.zeros(len(t_s), dtype=bool)
    ends = [*settled_s[1:], math.inf]
    for t_set, t_next in zip(settled_s, ends, strict=True):
        mask |= (t_s >= t_set + SETTLED_ALLOW_S) & (t_s < t_next)
    return _rms(err_pf[mask])


def allowance_mask(t_s: np.ndarray, changes_s: Sequence[tuple[float, float]]) -> np.ndarray:
    """Samples inside some change's allowance [start, complete + SETTLED_ALLOW_S]."""
    inside = np.zeros(len(t_s), dtype=bool)
    for start, done in changes_s:
        inside |= (t_s >= start) & (t_s < done + SETTLED_ALLOW_S)
    return inside


def _rms(e: np.ndarray) -> float:
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e**2))) if e.size else math.nan


def score(
    t_s: np.ndarray,
    state: np.ndarray,
    human_pf: np.ndarray,
    ref_pf: np.ndarray,
    base_pf: np.ndarray,
    proximity: np.ndarray,
    contact: np.ndarray,
    *,
    unsure: np.ndarray | None = None,
    settled_s: Sequence[float] = (),
    changes_s: Sequence[tuple[float, float]] = (),
    learnt_s: float = 0.0,
) -> Score:
    """Score decisions (T x K arrays) against the truth (T x K); see the module docstring.

    `unsure` (T x K bool) marks samples the method is unsure of besides those without a reference
    (NaN base_pf); `settled_s` are the times scripted environment changes are complete, `changes_s`
    their (start, complete) for the allowance (default: none); `learnt_s` starts the reference
    error after learning."""
    t_s = np.asarray(t_s, dtype=float)
    contact = np.asarray(contact, dtype=bool)
    base_pf = np.asarray(base_pf, dtype=float)
    reported = contact | (np.asarray(proximity) >= DETECT_LEVEL)
    events = detected = false = 0
    held = held_of = 0
    latencies: list[float] = []
    for k in range(state.shape[1]):
        truth_runs = runs(state[:, k] == CONTACT)
        events += len(truth_runs)
        windows = []
        for a, b in truth_runs:
            t_on, t_end = t_s[a], t_s[b]
            inside = np.flatnonzero(contact[:, k] & (t_s >= t_on) & (t_s <= t_end + CONTACT_GRACE_S))
            if inside.size:
                detected += 1
                latencies.append(float(t_s[inside[0]] - t_on))
            windows.append((t_on - CONTACT_GRACE_S, t_end + RELEASE_GRACE_S))
            lasting = np.arange(a, b + 1)
            lasting = lasting[t_s[lasting] >= t_on + CONTACT_GRACE_S]
            held += int(contact[lasting, k].sum())
            held_of += lasting.size
        for a, b in runs(contact[:, k]):
            if not any(t_s[a] <= hi and t_s[b] >= lo for lo, hi in windows):
                false += 1
    prox_mask = (state == PROXIMITY) & (human_pf >= PROX_TRUTH_MIN_PF)
    none_mask = state == NONE
    unsure_all = ~np.isfinite(base_pf)
    if unsure is not None:
        unsure_all = unsure_all | np.asarray(unsure, dtype=bool)
    signed = np.where(unsure_all, np.nan, base_pf - ref_pf)
    settled = tuple(sorted(settled_s))
    pf_out = rms_out = math.nan
    if changes_s:
        outside = ~allowance_mask(t_s, changes_s)
        none_out = none_mask & outside[:, None]
        pf_out = float(reported[none_out].mean()) if none_out.any() else math.nan
        rms_out = _rms(signed[outside])
    learnt = (t_s >= learnt_s) & ~allowance_mask(t_s, changes_s)
    return Score(
        contact_events=events,
        contact_detected=detected,
        latencies_s=tuple(latencies),
        false_contacts=false,
        prox_recall=float(reported[prox_mask].mean()) if prox_mask.any() else math.nan,
        prox_false_rate=float(reported[none_mask].mean()) if none_mask.any() else math.nan,
        ref_rms_pf=_rms(signed),
        duration_s=float(t_s[-1] - t_s[0]) if t_s.size else 0.0,
        unsure_frac=float(unsure_all.mean()) if unsure_all.size else 0.0,
        update_delays_s=update_delays(t_s, np.abs(signed), settled) if settled else (),
        settled_rms_pf=settled_rms(t_s, signed, settled) if settled else math.nan,
        prox_false_outside=pf_out,
        contact_time=held / held_of if held_of else math.nan,
        ref_rms_outside_pf=rms_out,
        ref_rms_learnt_pf=_rms(signed[learnt]),
    )


@dataclass(frozen=True)
class Bounds:
    """What capskin must achieve on a scenario (the tests and `capskin score --check` use it).
    The update bounds apply only where the scenario has environment changes; there the proximity
    false rate and reference error bounds apply outside the change allowances (module docstring)."""

    contact_recall_min: float = 1.0
    contact_time_min: float = 0.9
    latency_max_s: float = 0.5
    false_contacts_max: int = 0
    prox_recall_min: float = 0.8
    prox_false_rate_max: float = 0.02
    ref_rms_max_pf: float = 0.2
    update_delay_max_s: float = SETTLED_ALLOW_S
    settled_rms_max_pf: float = UPDATE_TOL_PF

    def failures(self, s: Score) -> list[str]:
        """Which bounds the score misses, as short texts (empty: all met)."""
        out = []
        if s.contact_events and s.contact_recall < self.contact_recall_min:
            out.append(f"contact recall {s.contact_recall:.2f} < {self.contact_recall_min:.2f}")
        if not math.isnan(s.contact_time) and s.contact_time < self.contact_time_min:
            out.append(f"contact time {s.contact_time:.2f} < {self.contact_time_min:.2f}")
        if s.latencies_s and s.latency_max_s > self.latency_max_s:
            out.append(f"latency {s.latency_max_s:.2f} s > {self.latency_max_s:.2f} s")
        if s.false_contacts > self.false_contacts_max:
            out.append(f"{s.false_contacts} false contacts")
        if not math.isnan(s.prox_recall) and s.prox_recall < self.prox_recall_min:
            out.append(f"prox recall {s.prox_recall:.2f} < {self.prox_recall_min:.2f}")
        changes = not math.isnan(s.prox_false_outside) or not math.isnan(s.ref_rms_outside_pf)
        pf, where = (s.prox_false_outside, " outside changes") if changes else (s.prox_false_rate, "")
        if not math.isnan(pf) and pf > self.prox_false_rate_max:
            out.append(f"prox false{where} {pf:.3f} > {self.prox_false_rate_max:.3f}")
        rms = s.ref_rms_outside_pf if changes else s.ref_rms_pf
        if math.isnan(rms) or rms > self.ref_rms_max_pf:
            out.append(f"ref RMS{where} {rms:.3f} pF > {self.ref_rms_max_pf:.2f}")
        if s.update_delays_s and s.update_delay_max_s > self.update_delay_max_s:
            d = s.update_delay_max_s
            out.append("reference never updated" if math.isinf(d) else f"update delay {d:.1f} s")
        if not math.isnan(s.settled_rms_pf) and s.settled_rms_pf > self.settled_rms_max_pf:
            out.append(f"settled ref RMS {s.settled_rms_pf:.3f} pF > {self.settled_rms_max_pf:.2f}")
        return out
