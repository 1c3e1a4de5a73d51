"""Run methods over scenarios and score them: `run_scenario(name, seed)` -> rows and streams.

Each method gets its own fresh source built from the same seed, so every method sees the
identical signal; the truth comes from the same samples.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from capskin.record.decision_stream import DecisionStream
from capskin.score.methods import METHODS, Method
from capskin.score.metrics import Bounds, Score, score
from capskin.sim import scenarios
from capskin.sim.physics import SkinSource, Trace, record

DEFAULT_METHODS = ("capskin", "fixed", "lta")


def bounds_for(source: SkinSource) -> Bounds:
    """What capskin must meet on a scenario (the tests assert these on the paper scenarios; the
    harder ones use the same bounds and the table shows where capskin misses them). Latency:
    0.5 s or 4 sample periods (a debounce of a few samples), whichever is longer. Scenarios with
    scripted environment changes are held to the same proximity false rate and reference error
    outside the change allowances (`metrics`: the block being carried in, and SETTLED_ALLOW_S after
    it is set down for the update), plus the update delay and the settled reference error."""
    return Bounds(latency_max_s=max(0.5, 4 * source.period_s))


@dataclass(frozen=True)
class Row:
    """One line of the table: a method on a scenario, or why it could not run."""

    scenario: str
    method: str
    seed: int
    score: Score | None
    error: str = ""
    failures: tuple[str, ...] = field(default=())
    paper_delay_s: float = math.nan  # the paper's reported reference update delay, if any


def run_method(method: Method, source: SkinSource, trace: Trace) -> DecisionStream:
    """Feed the trace's samples to the method in order; collect its decisions."""
    base, prox, contact, mode, degraded = [], [], [], [], []
    k = len(trace.electrode_names)
    for i, t in enumerate(trace.t_s):
        step = method.step(float(t), trace.c_pf[i], trace.angles_rad[i])
        base.append(step.base_pf)
        prox.append(step.proximity)
        contact.append(step.contact)
        mode.append(step.mode or ("",) * k)
        degraded.append(step.degraded if step.degraded is not None else np.zeros(k, dtype=bool))
    return DecisionStream(
        sensors=trace.electrode_names,
        t_s=trace.t_s,
        c_pf=trace.c_pf,
        base_pf=np.array(base, dtype=float),
        proximity=np.array(prox, dtype=float),
        contact=np.array(contact, dtype=bool),
        mode=mode,
        joints=trace.joint_names,
        joint_t_s=trace.t_s,
        angles_rad=trace.angles_rad,
        ref_pf=trace.ref_pf,
        state=trace.state,
        title=f"{source.name} ({method.name})",
        degraded=np.array(degraded, dtype=bool),
    )


def score_stream(
    stream: DecisionStream,
    human_pf: np.ndarray,
    settled_s: Sequence[float] = (),
    changes_s: Sequence[tuple[float, float]] = (),
    learnt_s: float = 0.0,
) -> Score:
    assert stream.state is not None and stream.ref_pf is not None
    return score(
        stream.t_s,
        stream.state,
        human_pf,
        stream.ref_pf,
        stream.base_pf,
        stream.proximity,
        stream.contact,
        unsure=stream.unsure(),
        settled_s=settled_s,
        changes_s=changes_s,
        learnt_s=learnt_s,
    )


def run_scenario(
    name: str, seed: int = 0, methods: Sequence[str] = DEFAULT_METHODS
) -> tuple[list[Row], dict[str, DecisionStream]]:
    """Score every method on one scenario; a method that cannot be built gives an error row."""
    trace = record(scenarios.get(name, seed))
    rows: list[Row] = []
    streams: dict[str, DecisionStream] = {}
    for m in methods:
        source = scenarios.get(name, seed)
        try:
            method = METHODS[m](source)
        except (ImportError, TypeError, ValueError) as exc:
            rows.append(Row(name, m, seed, None, error=f"not run: {type(exc).__name__}: {exc}"))
            continue
        stream = run_method(method, source, trace)
        s = score_stream(stream, trace.human_pf, source.env_settled_s, source.env_changes_s)
        fails = tuple(bounds_for(source).failures(s)) if m == "capskin" else ()
        paper = scenarios.SCENARIOS[name].paper_update_delay_s
        rows.append(Row(name, m, seed, s, failures=fails, paper_delay_s=paper))
        streams[m] = stream
    return rows, streams


def _f(x: float, fmt: str) -> str:
    return "-" if math.isnan(x) else format(x, fmt)


def _both(overall: float, outside: float) -> str:
    """A value over the whole run, and outside the change allowances where the scenario has changes."""
    return _f(overall, ".3f") + ("" if math.isnan(outside) else f" ({outside:.3f})")


def _delay(s: Score, paper_s: float) -> str:
    if not s.update_delays_s:
        return "-"
    d = s.update_delay_max_s
    text = "never" if math.isinf(d) else f"{d:.1f}"
    return text + (f" [{paper_s:.1f}]" if not math.isnan(paper_s) else "")


HEADER = (
    "| scenario | method | contact recall | contact time | latency median / max (s) | false contacts "
    "| prox recall "
    "| prox false rate (outside changes) | unsure | ref RMS (pF) (outside changes) "
    "| update delay (s) [paper] | settled ref RMS (pF) | bounds |"
)


def table(rows: Sequence[Row]) -> str:
    """The score table as markdown, failures included (capskin rows are checked against bounds)."""
    n_cols = HEADER.count("|") - 1
    lines = [HEADER, "|" + "---|" * n_cols]
    for r in rows:
        if r.score is None:
            lines.append(f"| {r.scenario} | {r.method} | {r.error} |" + " |" * (n_cols - 4) + " FAIL |")
            continue
        s = r.score
        recall = f"{s.contact_detected}/{s.contact_events}" if s.contact_events else "-"
        lat = f"{_f(s.latency_median_s, '.2f')} / {_f(s.latency_max_s, '.2f')}" if s.latencies_s else "-"
        check = ("FAIL: " + "; ".join(r.failures) if r.failures else "ok") if r.method == "capskin" else ""
        lines.append(
            f"| {r.scenario} | {r.method} | {recall} | {_f(s.contact_time, '.2f')} | {lat} | "
            f"{s.false_contacts} | "
            f"{_f(s.prox_recall, '.2f')} | {_both(s.prox_false_rate, s.prox_false_outside)} | "
            f"{s.unsure_frac:.3f} | {_both(s.ref_rms_pf, s.ref_rms_outside_pf)} | "
            f"{_delay(s, r.paper_delay_s)} | {_f(s.settled_rms_pf, '.3f')} | "
            f"{check} |"
        )
    return "\n".join(lines)


def seed_summary(
    names: Sequence[str], seeds: Sequence[int], progress: Callable[..., None] | None = None
) -> tuple[str, int]:
    """capskin over several seeds per scenario: a markdown table (passes, failing seeds, the mean
    proximity false rate) and the number of scenarios with a failing seed."""
    lines = [
        "| scenario | seeds within bounds | failing seeds | prox false rate, mean | contact time, worst |",
        "|---|---|---|---|---|",
    ]
    missed = done = 0
    for name in names:
        fails, pf, ct = [], [], []
        for seed in seeds:
            (row,), _ = run_scenario(name, seed, ("capskin",))
            done += 1
            if progress:
                progress(done)
            if row.failures or row.score is None:
                fails.append(seed)
            if row.score is not None:
                pf.append(row.score.prox_false_rate)
                ct.append(row.score.contact_time)
        missed += bool(fails)
        mean_pf = float(np.nanmean(pf)) if pf and not all(math.isnan(x) for x in pf) else math.nan
        worst_ct = min((x for x in ct if not math.isnan(x)), default=math.nan)
        lines.append(
            f"| {name} | {len(seeds) - len(fails)}/{len(seeds)} | {' '.join(map(str, fails)) or '-'} | "
            f"{_f(mean_pf, '.3f')} | {_f(worst_ct, '.2f')} |"
        )
    return "\n".join(lines), missed
