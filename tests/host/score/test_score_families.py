"""Family scoring: distributions over seeds, the goals, and that a wrong detector fails them."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from capskin.cli import main
from capskin.score import families as fam_score
from capskin.score.methods import METHODS, PaperDirect, Step, monomials
from capskin.sim import families, scenarios
from hypothesis import given, settings
from hypothesis import strategies as st


def _fast_seeds(family: str, n: int) -> list[int]:
    """The first seeds of the family sampled at 150 ms with one joint (cheap to score)."""
    out = []
    for seed in range(200):
        d, _ = families.draw(family, seed)
        if d.period_s == 0.15 and d.n_joints == 1 and d.duration_s < 90.0:
            out.append(seed)
        if len(out) == n:
            return out
    raise AssertionError(f"no {n} fast seeds in {family}")


class AlwaysClear:
    """A detector that is wrong on purpose: a perfect-looking reference, never a detection."""

    name = "clear"

    def __init__(self, k: int) -> None:
        self.k = k

    def step(self, t_s: float, c_pf: np.ndarray, angles_rad: np.ndarray) -> Step:
        return Step(np.asarray(c_pf, dtype=float), np.zeros(self.k), np.zeros(self.k, dtype=bool))


class BlinkingContact(AlwaysClear):
    """Wrong on purpose the other way: contact (and proximity) every other second."""

    name = "contact"

    def step(self, t_s: float, c_pf: np.ndarray, angles_rad: np.ndarray) -> Step:
        on = int(t_s) % 2 == 0
        return Step(np.asarray(c_pf, dtype=float) - 2.0, np.full(self.k, float(on)), np.full(self.k, on))


def test_a_few_seeds_score_into_distributions_for_every_method() -> None:
    seeds = _fast_seeds("moving", 2)
    results = list(fam_score.run_family("moving", seeds))
    assert sorted(r.seed for r in results) == seeds
    for r in results:
        assert set(r.values) == set(fam_score.FAMILY_METHODS) and not r.errors
        assert len(r.values["capskin"]) == len(fam_score.METRICS)
        assert r.values["capskin"][0] == r.values["capskin"][0]  # contact recall measured (touches drawn)
    text = fam_score.family_table("moving", results)
    for metric in fam_score.METRICS:
        for m in fam_score.FAMILY_METHODS:
            assert f"| {metric.name} | {m} | 2 |" in text
    assert "goals missed" in fam_score.failing_seeds_text(results)
    short = fam_score.short_table("moving", results).splitlines()
    assert [row.split(" | ")[1] for row in short[2:]] == list(fam_score.FAMILY_METHODS)


def test_a_detector_that_is_wrong_on_purpose_scores_badly(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(METHODS, "clear", lambda src: AlwaysClear(len(src.electrode_names)))
    monkeypatch.setitem(METHODS, "contact", lambda src: BlinkingContact(len(src.electrode_names)))
    seeds = _fast_seeds("still", 2)
    results = list(fam_score.run_family("still", seeds, ("clear", "contact")))
    names = [m.name for m in fam_score.METRICS]
    for r in results:
        clear = dict(zip(names, r.values["clear"], strict=True))
        contact = dict(zip(names, r.values["contact"], strict=True))
        assert clear["contact recall"] == 0.0 and clear["prox recall"] == 0.0
        assert clear["ref RMS after first sweep (pF)"] > 0.0  # its reference follows the hand too
        assert contact["false contact events"] >= 5 and 0.4 < contact["prox false rate"] < 0.6
    missed, failing = fam_score.goal_failures(results, "clear")
    assert any(t.startswith("contact recall") for t in missed) and any(
        t.startswith("prox recall") for t in missed
    )
    assert failing == sorted(seeds)
    missed, _ = fam_score.goal_failures(results, "contact")
    assert any(t.startswith("false contact events") for t in missed)
    assert any(t.startswith("prox false rate") for t in missed)


def test_worker_processes_give_the_same_results_as_one_process() -> None:
    seeds = _fast_seeds("mixed", 2)
    one = sorted(fam_score.run_family("mixed", seeds, ("fixed",), jobs=1), key=lambda r: r.seed)
    two = sorted(fam_score.run_family("mixed", seeds, ("fixed",), jobs=2), key=lambda r: r.seed)
    assert [(r.seed, r.values) for r in one] == [(r.seed, r.values) for r in two]


values = st.lists(st.one_of(st.floats(-1e3, 1e3), st.just(math.nan)), min_size=1, max_size=40)


@given(values, st.booleans())
def test_distribution_orders_its_percentiles_and_names_the_worst_seed(v: list[float], higher: bool) -> None:
    seeds = list(range(100, 100 + len(v)))
    d = fam_score.distribution(v, seeds, higher)
    finite = [x for x in v if not math.isnan(x)]
    assert d.n == len(finite)
    if not finite:
        assert d.worst_seed is None and math.isnan(d.median)
        return
    assert d.p5 <= d.median + 1e-9 and d.median <= d.p95 + 1e-9
    assert d.worst == (min(finite) if higher else max(finite))
    assert v[d.worst_seed - 100] == d.worst
    assert fam_score.bad_percentile(d, higher) == (d.p5 if higher else d.p95)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 2), st.integers(0, 2**31 - 1))
def test_direct_paper_fit_is_least_squares_of_its_window(n_joints: int, seed: int) -> None:
    """Without a trigger (beta huge) the reference is numpy lstsq of the monomials on the samples so far."""
    rng = np.random.default_rng(seed)
    n = 60
    q = rng.uniform(-1.5, 1.5, (n, n_joints))
    c = 68.0 + np.sin(2 * q[:, 0]) + rng.normal(0, 0.02, n)
    m = PaperDirect(1, n_joints, 0.15, beta_pf=1e9)
    exps = monomials(n_joints, 4)
    rows = np.prod(q[:, None, :] ** exps[None], axis=2)
    for i in range(n):
        step = m.step(0.15 * i, c[i : i + 1], q[i])
        if i < m.n_min:
            continue
        theta = np.linalg.lstsq(rows[:i], c[:i] - c[0], rcond=None)[0]
        assert step.base_pf[0] == pytest.approx(c[0] + rows[i] @ theta, abs=1e-6)


def test_score_list_names_scenarios_and_families(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["score", "--list"]) == 0
    out = capsys.readouterr().out
    for name in [*scenarios.names(), *families.names()]:
        assert name in out


def test_family_needs_seeds_and_sane_jobs(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["score", "--family", "moving"]) == 2
    assert "--family needs --seeds N" in capsys.readouterr().err
    assert main(["score", "--family", "moving", "--seeds", "1", "--jobs", "-1"]) == 2
    assert "--jobs -1" in capsys.readouterr().err


def test_family_score_shows_progress_on_stderr_and_the_table_on_stdout(
    capsys: pytest.CaptureFixture[str], tmp_path
) -> None:
    seed = _fast_seeds("still", 1)[0]
    args = ["score", "--family", "still", "--seeds", "1", "--first-seed", str(seed), "--method", "fixed"]
    assert main([*args, "--seeds-out", str(tmp_path / "seeds.jsonl")]) == 0
    out, err = capsys.readouterr()
    assert "score still" in err and "1/1 seeds" in err  # the shared progress bar, written once in a pipe
    assert "| contact recall | fixed | 1 |" in out and f"--first-seed {seed}" in out
    (line,) = (tmp_path / "seeds.jsonl").read_text().splitlines()
    got = json.loads(line)
    assert got["seed"] == seed and set(got["values"]["fixed"]) == {m.name for m in fam_score.METRICS}
    # the tables again from the kept seeds, without scoring
    assert (
        main(
            ["score", "--family", "still", "--from-seeds", str(tmp_path / "seeds.jsonl"), "--method", "fixed"]
        )
        == 0
    )
    again = capsys.readouterr().out
    assert again.split("\n\n")[0] == out.split("\n\n")[0]  # the same distributions table


def test_seed_results_survive_their_json_lines() -> None:
    r = fam_score.SeedResult(
        "moving", 7, "1j, 150 ms", {"capskin": (1.0, 0.0, math.nan, 0.01, 0.2, 0.3)}, {"paper": "x"}
    )
    assert fam_score.load_seeds([fam_score.seed_json(r)])[0].values == r.values
    with pytest.raises(ValueError, match="line 1: not a seed result"):
        fam_score.load_seeds(['{"seed": 1}'])
