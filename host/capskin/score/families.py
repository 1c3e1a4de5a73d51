"""Score methods over the seeds of a scenario family: per metric a distribution over seeds.

Why: one scripted scenario can be passed by a constant set on it; a family's distribution (median,
5th and 95th percentile, worst seed) cannot. Each seed is independent, so seeds run in worker
processes (`jobs`) and come back as plain numbers; the table lists every seed that misses a goal.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from capskin.score.methods import METHODS
from capskin.score.metrics import Score
from capskin.score.runner import run_method, score_stream
from capskin.sim import families
from capskin.sim.physics import record

FAMILY_METHODS = ("capskin", "fixed", "paper")


@dataclass(frozen=True)
class Metric:
    """One column: how to read it from a Score, and which way is better."""

    name: str
    read: Callable[[Score], float]
    higher_is_better: bool
    fmt: str = ".3f"


METRICS: tuple[Metric, ...] = (
    Metric("contact recall", lambda s: s.contact_recall, True, ".2f"),
    Metric("false contact events", lambda s: float(s.false_contacts), False, ".0f"),
    Metric("prox recall", lambda s: s.prox_recall, True),
    Metric("prox false rate", lambda s: s.prox_false_rate, False),
    Metric("ref RMS after first sweep (pF)", lambda s: s.ref_rms_learnt_pf, False),
    Metric("contact latency max (s)", lambda s: s.latency_max_s, False, ".2f"),
)


@dataclass(frozen=True)
class Goal:
    """Issue 12's goal for one metric on the moving family: every seed, or the bad-side 95th
    percentile seed (the 5th percentile of a metric where higher is better)."""

    metric: str
    limit: float
    every_seed: bool

    def met_by(self, value: float, higher_is_better: bool) -> bool:
        if math.isnan(value):
            return True  # nothing to measure on this seed (no contact, no proximity samples)
        return value >= self.limit if higher_is_better else value <= self.limit


GOALS: tuple[Goal, ...] = (
    Goal("contact recall", 1.0, every_seed=True),
    Goal("false contact events", 0.0, every_seed=True),
    Goal("prox false rate", 0.01, every_seed=False),
    Goal("prox recall", 0.95, every_seed=False),
    Goal("ref RMS after first sweep (pF)", 0.05, every_seed=False),
)


@dataclass(frozen=True)
class SeedResult:
    """One seed: each method's metric values (in METRICS order) or the error that stopped it."""

    family: str
    seed: int
    summary: str
    values: dict[str, tuple[float, ...]]
    errors: dict[str, str]


def run_seed(family: str, seed: int, methods: Sequence[str] = FAMILY_METHODS) -> SeedResult:
    """Every method on the seed's scenario, all on the same recorded samples."""
    draw, source = families.draw(family, seed)
    trace = record(source)
    values: dict[str, tuple[float, ...]] = {}
    errors: dict[str, str] = {}
    for m in methods:
        try:
            method = METHODS[m](source)
        except (ImportError, TypeError, ValueError) as exc:
            errors[m] = f"not run: {type(exc).__name__}: {exc}"
            continue
        stream = run_method(method, source, trace)
        s = score_stream(
            stream, trace.human_pf, source.env_settled_s, source.env_changes_s, draw.first_sweep_s
        )
        values[m] = tuple(float(metric.read(s)) for metric in METRICS)
    return SeedResult(family, seed, draw.summary(), values, errors)


def seed_json(r: SeedResult) -> str:
    """One seed as a JSON line (metric names as keys, null where a seed could not measure one)."""
    names = [m.name for m in METRICS]
    values = {
        m: {n: (None if math.isnan(v) else v) for n, v in zip(names, vals, strict=True)}
        for m, vals in r.values.items()
    }
    return json.dumps(
        {"family": r.family, "seed": r.seed, "drew": r.summary, "values": values, "errors": r.errors}
    )


def load_seeds(lines: Iterable[str]) -> list[SeedResult]:
    """SeedResults back from `seed_json` lines (e.g. an interrupted run's --seeds-out file)."""
    names = [m.name for m in METRICS]
    out = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            values = {
                m: tuple(math.nan if v.get(k) is None else float(v[k]) for k in names)
                for m, v in d["values"].items()
            }
            out.append(
                SeedResult(str(d["family"]), int(d["seed"]), str(d["drew"]), values, dict(d["errors"]))
            )
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"line {n}: not a seed result ({type(exc).__name__}: {exc})") from None
    return out


def _run_one(job: tuple[str, int, tuple[str, ...]]) -> SeedResult:
    return run_seed(*job)


def run_family(
    family: str, seeds: Iterable[int], methods: Sequence[str] = FAMILY_METHODS, jobs: int = 1
) -> Iterator[SeedResult]:
    """SeedResults as they finish (in any order with jobs > 1); jobs 0 means one per CPU."""
    work = [(family, int(s), tuple(methods)) for s in seeds]
    jobs = jobs or os.cpu_count() or 1
    if jobs == 1 or len(work) < 2:
        yield from map(_run_one, work)
        return
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one BLAS thread per worker: jobs = cores
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per worker: no forked state
    with ctx.Pool(min(jobs, len(work))) as pool:
        yield from pool.imap_unordered(_run_one, work)


@dataclass(frozen=True)
class Distribution:
    """A metric over seeds: percentiles of the seeds that measured it, the worst and its seed."""

    n: int
    median: float
    p5: float
    p95: float
    worst: float
    worst_seed: int | None


def distribution(values: Sequence[float], seeds: Sequence[int], higher_is_better: bool) -> Distribution:
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    if not ok.any():
        return Distribution(0, math.nan, math.nan, math.nan, math.nan, None)
    vv, ss = v[ok], np.asarray(seeds)[ok]
    i = int(np.argmin(vv) if higher_is_better else np.argmax(vv))
    return Distribution(
        n=int(ok.sum()),
        median=float(np.median(vv)),
        p5=float(np.percentile(vv, 5)),
        p95=float(np.percentile(vv, 95)),
        worst=float(vv[i]),
        worst_seed=int(ss[i]),
    )


def bad_percentile(d: Distribution, higher_is_better: bool) -> float:
    """The value at the 95th-percentile seed counted from the good end (p5 if higher is better)."""
    return d.p5 if higher_is_better else d.p95


def _metric(name: str) -> Metric:
    return next(m for m in METRICS if m.name == name)


def goal_failures(results: Sequence[SeedResult], method: str = "capskin") -> tuple[list[str], list[int]]:
    """Which goals the method misses (texts) and the seeds that miss an every-seed goal or sit on
    the bad side of a percentile goal's limit."""
    texts: list[str] = []
    seeds: set[int] = set()
    rows = [r for r in results if method in r.values]
    for goal in GOALS:
        idx = [i for i, m in enumerate(METRICS) if m.name == goal.metric][0]
        metric = _metric(goal.metric)
        vals = [r.values[method][idx] for r in rows]
        bad = [r.seed for r, v in zip(rows, vals, strict=True) if not goal.met_by(v, metric.higher_is_better)]
        seeds |= set(bad)
        if goal.every_seed:
            if bad:
                texts.append(f"{goal.metric}: {len(bad)} seeds miss {goal.limit:g}")
        else:
            d = distribution(vals, [r.seed for r in rows], metric.higher_is_better)
            at = bad_percentile(d, metric.higher_is_better)
            if not goal.met_by(at, metric.higher_is_better):
                texts.append(
                    f"{goal.metric}: {at:{metric.fmt}} at the 95th-percentile seed, goal {goal.limit:g}"
                )
    return texts, sorted(seeds)


def _f(x: float, fmt: str) -> str:
    return "-" if math.isnan(x) else format(x, fmt)


def family_table(family: str, results: Sequence[SeedResult], methods: Sequence[str] = FAMILY_METHODS) -> str:
    """Markdown: per method and metric the median, 5th and 95th percentile and the worst seed."""
    results = sorted(results, key=lambda r: r.seed)
    lines = [
        f"| {family} | method | seeds | median | 5th pct | 95th pct | worst (seed) |",
        "|---|---|---|---|---|---|---|",
    ]
    for metric in METRICS:
        idx = METRICS.index(metric)
        for m in methods:
            rows = [r for r in results if m in r.values]
            vals = [r.values[m][idx] for r in rows]
            d = distribution(vals, [r.seed for r in rows], metric.higher_is_better)
            worst = f"{_f(d.worst, metric.fmt)} ({d.worst_seed})" if d.worst_seed is not None else "-"
            lines.append(
                f"| {metric.name} | {m} | {d.n} | {_f(d.median, metric.fmt)} | {_f(d.p5, metric.fmt)} | "
                f"{_f(d.p95, metric.fmt)} | {worst} |"
            )
    errors = sorted({f"{m}: {e}" for r in results for m, e in r.errors.items()})
    if errors:
        lines += ["", *(f"- {e}" for e in errors)]
    return "\n".join(lines)


SHORT_HEADER = (
    "| family | method | seeds | contact recall, worst | false contacts median / p95 / worst "
    "| prox recall p5 (worst) | prox false rate p95 (worst) | ref RMS p95 (worst), pF | latency p95, s |"
)


def short_rows(
    family: str, results: Sequence[SeedResult], methods: Sequence[str] = FAMILY_METHODS
) -> list[str]:
    """One markdown row per method for the README: each goal's metric at the seed it is judged on."""
    out = []
    for m in methods:
        rows = sorted((r for r in results if m in r.values), key=lambda r: r.seed)
        seeds = [r.seed for r in rows]
        d = {
            metric.name: distribution([r.values[m][i] for r in rows], seeds, metric.higher_is_better)
            for i, metric in enumerate(METRICS)
        }
        recall, false, prox = d["contact recall"], d["false contact events"], d["prox recall"]
        pf, rms, lat = d["prox false rate"], d["ref RMS after first sweep (pF)"], d["contact latency max (s)"]
        out.append(
            f"| {family} | {m} | {len(rows)} | {_f(recall.worst, '.2f')} | "
            f"{_f(false.median, '.0f')} / {_f(false.p95, '.0f')} / {_f(false.worst, '.0f')} | "
            f"{_f(prox.p5, '.3f')} ({_f(prox.worst, '.3f')}) | {_f(pf.p95, '.3f')} ({_f(pf.worst, '.3f')}) | "
            f"{_f(rms.p95, '.3f')} ({_f(rms.worst, '.3f')}) | {_f(lat.p95, '.2f')} |"
        )
    return out


def short_table(family: str, results: Sequence[SeedResult], methods: Sequence[str] = FAMILY_METHODS) -> str:
    return "\n".join(
        [SHORT_HEADER, "|" + "---|" * (SHORT_HEADER.count("|") - 1), *short_rows(family, results, methods)]
    )


def failing_seeds_text(results: Sequence[SeedResult], method: str = "capskin") -> str:
    """The goals missed and one line per failing seed with what it drew."""
    texts, seeds = goal_failures(results, method)
    by_seed = {r.seed: r for r in results}
    lines = [f"{method} goals missed: " + ("; ".join(texts) if texts else "none")]
    if seeds:
        lines.append(f"seeds missing a goal ({len(seeds)}): " + " ".join(map(str, seeds)))
        for s in seeds:
            r = by_seed[s]
            v = dict(zip((m.name for m in METRICS), r.values.get(method, ()), strict=False))
            got = ", ".join(f"{k} {_f(v[k], _metric(k).fmt)}" for k in (g.metric for g in GOALS) if k in v)
            lines.append(f"- seed {s}: {got} | {r.summary}")
    return "\n".join(lines)
