"""Scoring one method's decisions against a scenario's truth. Definitions (per electrode, then
summed or pooled over the electrodes of the scenario):

- **contact event** (truth): a maximal run of samples whose truth state is CONTACT.
- **detected**: the method reports contact at least once in [onset, end + CONTACT_GRACE_S].
  **Contact recall** = detected events / events.
- **latency**: time of the first such report minus the onset (first truth-contact sample), for
  detected events; the table gives the median and the maximum over all events of the scenario.
- **false contact event**: a maximal run of reported contact that overlaps no truth event's
  window [onset - CONTACT_GRACE_S, end + RELEASE_GRACE_S] on the same electrode.
- **proximity recall**: over samples whose truth state is PROXIMITY and whose hand share is at
  least PROX_TRUTH_MIN_PF (level 0.4 with a perfect reference, the hand within ~11 mm), the
  fraction where the method reports proximity (level >= DETECT_LEVEL) or contact.
- **proximity false rate**: over samples whose truth state is NONE, the fraction where the method
  reports proximity (level >= DETECT_LEVEL) or contact.
- **reference error**: RMS of (method's reference - true reference) in pF over the samples where
  the method has a reference (samples before its first reference are not counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from capskin.sim.physics import CONTACT, NONE, PROXIMITY

CONTACT_GRACE_S = 0.5
RELEASE_GRACE_S = 1.0
DETECT_LEVEL = 0.2
PROX_TRUTH_MIN_PF = 0.2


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

    @property
    def contact_recall(self) -> float:
        return self.contact_detected / self.contact_events if self.contact_events else math.nan

    @property
    def latency_median_s(self) -> float:
        return float(np.median(self.latencies_s)) if self.latencies_s else math.nan

    @property
    def latency_max_s(self) -> float:
        return max(self.latencies_s) if self.latencies_s else math.nan


def score(
    t_s: np.ndarray,
    state: np.ndarray,
    human_pf: np.ndarray,
    ref_pf: np.ndarray,
    base_pf: np.ndarray,
    proximity: np.ndarray,
    contact: np.ndarray,
) -> Score:
    """Score decisions (T x K arrays) against the truth (T x K); see the module docstring."""
    t_s = np.asarray(t_s, dtype=float)
    contact = np.asarray(contact, dtype=bool)
    reported = contact | (np.asarray(proximity) >= DETECT_LEVEL)
    events = detected = false = 0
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
        for a, b in runs(contact[:, k]):
            if not any(t_s[a] <= hi and t_s[b] >= lo for lo, hi in windows):
                false += 1
    prox_mask = (state == PROXIMITY) & (human_pf >= PROX_TRUTH_MIN_PF)
    none_mask = state == NONE
    valid = np.isfinite(base_pf)
    err = (base_pf - ref_pf)[valid]
    return Score(
        contact_events=events,
        contact_detected=detected,
        latencies_s=tuple(latencies),
        false_contacts=false,
        prox_recall=float(reported[prox_mask].mean()) if prox_mask.any() else math.nan,
        prox_false_rate=float(reported[none_mask].mean()) if none_mask.any() else math.nan,
        ref_rms_pf=float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
        duration_s=float(t_s[-1] - t_s[0]) if t_s.size else 0.0,
    )


@dataclass(frozen=True)
class Bounds:
    """What capskin must achieve on a scenario (the tests and `capskin score --check` use it)."""

    contact_recall_min: float = 1.0
    latency_max_s: float = 0.5
    false_contacts_max: int = 0
    prox_recall_min: float = 0.8
    prox_false_rate_max: float = 0.02
    ref_rms_max_pf: float = 0.2

    def failures(self, s: Score) -> list[str]:
        """Which bounds the score misses, as short texts (empty: all met)."""
        out = []
        if s.contact_events and s.contact_recall < self.contact_recall_min:
            out.append(f"contact recall {s.contact_recall:.2f} < {self.contact_recall_min:.2f}")
        if s.latencies_s and s.latency_max_s > self.latency_max_s:
            out.append(f"latency {s.latency_max_s:.2f} s > {self.latency_max_s:.2f} s")
        if s.false_contacts > self.false_contacts_max:
            out.append(f"{s.false_contacts} false contacts")
        if not math.isnan(s.prox_recall) and s.prox_recall < self.prox_recall_min:
            out.append(f"prox recall {s.prox_recall:.2f} < {self.prox_recall_min:.2f}")
        if not math.isnan(s.prox_false_rate) and s.prox_false_rate > self.prox_false_rate_max:
            out.append(f"prox false {s.prox_false_rate:.3f} > {self.prox_false_rate_max:.3f}")
        if math.isnan(s.ref_rms_pf) or s.ref_rms_pf > self.ref_rms_max_pf:
            out.append(f"ref RMS {s.ref_rms_pf:.3f} pF > {self.ref_rms_max_pf:.2f}")
        return out
