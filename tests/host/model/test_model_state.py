"""The pose model's state survives a save and a load: same steps after as without the restart."""

from __future__ import annotations

import logging
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.bank import ModelStep
from capskin.model.state_file import (
    BoardState,
    StateFileError,
    differences,
    fingerprint,
    read_state_file,
    write_state_file,
)
from capskin.model.store import ModelStore
from hypothesis import given, settings
from hypothesis import strategies as st

SMALL = ModelConfig(gamma=6, epsilon=3, degree=2, coverage_bins=8, combo_bins=4, min_seen=1)


def frames(seed: int, n: int, k: int, nj: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Angles sweeping, capacitance following them with steps (triggers, adoptions), some NaN."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    q = 2.5 * np.sin(2 * np.pi * t[:, None] / rng.uniform(40, 90, nj) + rng.uniform(0, 6, nj))
    c = 20.0 + np.sin(q).sum(axis=1)[:, None] * rng.uniform(0.2, 1.0, k)
    for _ in range(rng.integers(1, 5)):  # objects arriving and leaving, or staying
        a = rng.integers(0, n)
        c[a : a + rng.integers(2, 60), rng.integers(0, k)] += rng.uniform(0.6, 3.0)
    c += rng.normal(0, 0.01, c.shape)
    c[rng.random(c.shape) < 0.02] = np.nan
    q[rng.random(n) < 0.01] = np.nan
    learn = rng.random((n, k)) > 0.05
    return [(q[i], c[i], learn[i]) for i in range(n)]


def make_bank(k: int, nj: int, cfg: ModelConfig = SMALL) -> PoseModelBank:
    return PoseModelBank(k, nj, cfg, sensor_links=None)


def feed(bank: PoseModelBank, fr, t0: int) -> list[ModelStep]:
    steps = []
    for i, (q, c, learn) in enumerate(fr):
        hold = np.isfinite(c) & (c > 22.5)  # as Fusion: hold the arbitration where "contact"
        steps.append(bank.update(c, q, 0.01 * (t0 + i), learn=learn, hold_above_pf=0.5, hold_candidate=hold))
    return steps


def same_steps(a: list[ModelStep], b: list[ModelStep]) -> None:
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        for name in ModelStep.__dataclass_fields__:
            u, v = getattr(x, name), getattr(y, name)
            assert np.array_equal(np.asarray(u), np.asarray(v), equal_nan=True), (i, name, u, v)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    k=st.integers(1, 3),
    nj=st.integers(1, 2),
    n=st.integers(60, 260),
    cut=st.floats(0.0, 1.0),
    velocity=st.booleans(),
    direction=st.booleans(),
    local_cell_rad=st.sampled_from([0.0, 0.4]),
)
def test_restored_bank_steps_like_the_one_that_ran_on(
    seed, k, nj, n, cut, velocity, direction, local_cell_rad
):
    """Saved at a random frame, through the file, into a fresh bank: every later step is identical
    (an attribute the state missed would make the two diverge), with every optional part of the fit."""
    options = {"velocity_terms": velocity, "direction_terms": direction, "local_cell_rad": local_cell_rad}
    cfg = ModelConfig(**{**SMALL.__dict__, **options})
    fr = frames(seed, n, k, nj)
    j = int(cut * n)
    ran_on = make_bank(k, nj, cfg)
    feed(ran_on, fr[:j], 0)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "model.npz"
        write_state_file(path, {"b0": BoardState(fingerprint(ran_on, [], []), ran_on.state())})
        restored = make_bank(k, nj, cfg)
        restored.load_state(read_state_file(path)["b0"].state)
    assert restored.i == j
    same_steps(feed(ran_on, fr[j:], j), feed(restored, fr[j:], j))


def test_every_array_and_scalar_is_in_the_state_and_loaded():
    """Perturb every saved value: the loaded bank holds exactly the perturbed state."""
    cfg = ModelConfig(**{**SMALL.__dict__, "direction_terms": True, "local_cell_rad": 0.4})
    bank = make_bank(2, 2, cfg)
    feed(bank, frames(1, 80, 2, 2), 0)
    state = bank.state()
    assert {"fits.gc", "fits.gpinv", "old.gd", "old.cells", "split", "score_old", "i", "_prev_q"} <= set(
        state
    )
    assert "fits._buf" not in state  # scratch
    changed = {}
    for key, v in state.items():
        if isinstance(v, np.ndarray):
            changed[key] = (v + 1).astype(v.dtype) if v.dtype != bool else ~v
        elif isinstance(v, bool):
            changed[key] = not v
        elif isinstance(v, int | float):
            changed[key] = v + 1
        else:
            changed[key] = v
    other = make_bank(2, 2, cfg)
    other.load_state(changed)
    after = other.state()
    same_state(after, changed)


def test_a_state_saved_before_hold_drop_loads_with_its_flag_fresh():
    """A state file from before hold_drop's "dropped" flag (the frame before's, not learnt) loads:
    the learnt model is kept, the flag starts clear; any other missing key still refuses it."""
    bank = make_bank(2, 1)
    feed(bank, frames(3, 60, 2, 1), 0)
    old = {key: v for key, v in bank.state().items() if key != "dropped"}
    other = make_bank(2, 1)
    other.dropped[:] = True
    other.load_state(old)
    assert not other.dropped.any()
    same_state({key: v for key, v in other.state().items() if key != "dropped"}, old)
    del old["split"]
    with pytest.raises(ValueError, match="missing .'split'."):
        make_bank(2, 1).load_state(old)


def test_a_new_attribute_is_saved_without_listing_it():
    bank = make_bank(1, 1)
    bank.new_stat = np.arange(3.0)  # as the next refinement of the fit will add
    bank.fits.new_count = 7
    state = bank.state()
    assert np.array_equal(state["new_stat"], np.arange(3.0)) and state["fits.new_count"] == 7
    bank.unsaveable = [np.zeros(2)]
    with pytest.raises(TypeError, match="unsaveable"):
        bank.state()


def test_load_checks_everything_before_assigning():
    bank = make_bank(2, 1)
    feed(bank, frames(2, 50, 2, 1), 0)
    fresh = make_bank(2, 1)
    before = fresh.state()
    bad = bank.state()
    bad["fits.theta"] = np.zeros((3, 3))  # a differently built bank
    with pytest.raises(ValueError, match=r"fits\.theta"):
        fresh.load_state(bad)
    missing = bank.state()
    del missing["score_new"]
    with pytest.raises(ValueError, match="score_new"):
        fresh.load_state(missing)
    kinds = bank.state()
    kinds["i"] = "seven"
    with pytest.raises(ValueError, match="state i"):
        fresh.load_state(kinds)
    same_state(fresh.state(), before)


def same_value(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and np.array_equal(a, b, equal_nan=True)
        )
    return a == b or (a != a and b != b)  # NaN scalars equal


def same_state(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for key in a:
        assert same_value(a[key], b[key]), key


# --- the store: restarts, bad files, carry-over ------------------------------------------------


def learnt(k: int = 2, nj: int = 1) -> PoseModelBank:
    bank = make_bank(k, nj)
    feed(bank, frames(3, 120, k, nj), 0)
    return bank


SENSORS, JOINTS = ["s0", "s1"], ["j1"]


def test_store_saves_and_restores_at_the_next_start(tmp_path):
    path = tmp_path / "state" / "model.npz"
    first = ModelStore(path)
    bank = learnt()
    assert first.adopt("b0", make_bank(2, 1), SENSORS, JOINTS) == "fresh"  # no file yet
    first.banks["b0"] = (bank, SENSORS, JOINTS)
    assert first.save() and path.exists()
    assert not list(path.parent.glob("*.tmp"))  # the temporary file was renamed
    second = ModelStore(path)
    restored = make_bank(2, 1)
    assert second.adopt("b0", restored, SENSORS, JOINTS) == "file"
    same_state(restored.state(), bank.state())


def test_a_board_not_connected_keeps_its_saved_model(tmp_path):
    path = tmp_path / "model.npz"
    b1 = learnt()
    write_state_file(path, {"b1": BoardState(fingerprint(b1, SENSORS, JOINTS), b1.state())})
    store = ModelStore(path)
    store.adopt("b0", learnt(), SENSORS, JOINTS)
    assert store.save()
    saved = read_state_file(path)
    assert set(saved) == {"b0", "b1"}
    same_state(saved["b1"].state, b1.state())


def _valid_file(path: Path) -> None:
    b = learnt()
    write_state_file(path, {"b0": BoardState(fingerprint(b, SENSORS, JOINTS), b.state())})


def _garbage(path: Path) -> None:
    path.write_bytes(b"\x00not a zip at all" * 10)


def _truncated(path: Path) -> None:
    _valid_file(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _other_version(path: Path) -> None:
    b = learnt()
    write_state_file(path, {"b0": BoardState(fingerprint(b, SENSORS, JOINTS), b.state())})
    import capskin.model.state_file as sf

    with np.load(path) as z:
        arrays = {n: z[n] for n in z.files}
    meta = bytes(arrays[sf.META_KEY]).decode().replace('"version": 1', '"version": 99')
    arrays[sf.META_KEY] = np.frombuffer(meta.encode(), dtype=np.uint8)
    np.savez(path, **arrays)


def _foreign_npz(path: Path) -> None:
    with path.open("wb") as f:
        np.savez(f, x=np.zeros(3))


def _empty(path: Path) -> None:
    path.write_bytes(b"")


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (_garbage, "unreadable"),
        (_truncated, "unreadable"),
        (_other_version, "version 99"),
        (_foreign_npz, "not a capskin model state file"),
        (_empty, "unreadable"),
    ],
)
def test_unusable_file_gives_a_fresh_model_and_one_line(tmp_path, caplog, make, reason):
    path = tmp_path / "model.npz"
    make(path)
    original = path.read_bytes()
    with pytest.raises(StateFileError, match=reason):
        read_state_file(path)
    store = ModelStore(path)
    bank = make_bank(2, 1)
    fresh = make_bank(2, 1).state()
    with caplog.at_level(logging.WARNING, logger="capskin.model.store"):
        assert store.adopt("b0", bank, SENSORS, JOINTS) == "fresh"
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and reason in lines[0] and "fresh" in lines[0], lines
    assert "\n" not in lines[0]
    same_state(bank.state(), fresh)
    feed(bank, frames(4, 30, 2, 1), 0)  # the fresh model runs
    assert store.save()  # the unreadable file is kept aside, not overwritten
    assert (tmp_path / "model.npz.unusable").read_bytes() == original
    assert set(read_state_file(path)) == {"b0"}


@pytest.mark.parametrize(
    ("sensors", "joints", "cfg", "named"),
    [
        (["s0", "sX"], JOINTS, SMALL, "sensors"),
        (SENSORS, ["j9"], SMALL, "joints"),
        (SENSORS, JOINTS, ModelConfig(**{**SMALL.__dict__, "degree": 3}), "model_config.degree"),
        (SENSORS, JOINTS, ModelConfig(**{**SMALL.__dict__, "gamma": 7}), "model_config.gamma"),
    ],
)
def test_mismatched_file_gives_a_fresh_model_naming_the_difference(
    tmp_path, caplog, sensors, joints, cfg, named
):
    path = tmp_path / "model.npz"
    _valid_file(path)
    bank = make_bank(2, 1, cfg)
    fresh = make_bank(2, 1, cfg).state()
    with caplog.at_level(logging.WARNING, logger="capskin.model.store"):
        assert ModelStore(path).adopt("b0", bank, sensors, joints) == "fresh"
    (line,) = [r.getMessage() for r in caplog.records]
    assert named in line and "fresh" in line
    same_state(bank.state(), fresh)


def test_state_that_does_not_fit_gives_a_fresh_model(tmp_path, caplog):
    """Same fingerprint, but the arrays disagree (a hand-edited or half-migrated file)."""
    path = tmp_path / "model.npz"
    b = learnt()
    state = b.state()
    state["fits.n"] = np.zeros(5)
    write_state_file(path, {"b0": BoardState(fingerprint(b, SENSORS, JOINTS), state)})
    bank = make_bank(2, 1)
    with caplog.at_level(logging.WARNING, logger="capskin.model.store"):
        assert ModelStore(path).adopt("b0", bank, SENSORS, JOINTS) == "fresh"
    (line,) = [r.getMessage() for r in caplog.records]
    assert "fits.n" in line


def test_rebuilt_bank_takes_the_previous_one_in_memory():
    """A reconnect with other contact parameters rebuilds the fusion: the pose model carries over."""
    store = ModelStore()
    old = learnt()
    new = make_bank(2, 1)
    assert store.adopt("b0", new, SENSORS, JOINTS, previous=old) == "carried over"
    same_state(new.state(), old.state())
    other = make_bank(2, 1, ModelConfig(**{**SMALL.__dict__, "epsilon": 4}))
    assert store.adopt("b0", other, SENSORS, JOINTS, previous=old) == "fresh"
    assert not store.save()  # no state file: nothing written


def test_save_interval_counts_in_the_time_given(tmp_path):
    store = ModelStore(tmp_path / "m.npz", save_interval_s=10.0)
    store.adopt("b0", learnt(), SENSORS, JOINTS)
    assert not store.maybe_save(100.0)  # the interval starts here
    assert not store.maybe_save(109.9)
    assert store.maybe_save(110.0) and store.n_saves == 1
    assert not store.maybe_save(115.0)
    assert store.maybe_save(120.5) and store.n_saves == 2
    off = ModelStore(tmp_path / "n.npz", save_interval_s=0.0)
    off.adopt("b0", learnt(), SENSORS, JOINTS)
    assert not off.maybe_save(1e9) and not (tmp_path / "n.npz").exists()


def test_unwritable_path_is_one_error_line_not_a_crash(tmp_path, caplog):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    store = ModelStore(blocker / "model.npz")  # a directory that cannot be made
    store.adopt("b0", learnt(), SENSORS, JOINTS)
    with caplog.at_level(logging.ERROR, logger="capskin.model.store"):
        assert not store.save()
    (line,) = [r.getMessage() for r in caplog.records]
    assert "not saved" in line


def test_file_has_no_pickle():
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.npz"
        b = learnt()
        write_state_file(path, {"b0": BoardState(fingerprint(b, SENSORS, JOINTS), b.state())})
        with np.load(path, allow_pickle=False) as z:
            assert all(z[n].dtype != object for n in z.files)
        with pytest.raises(TypeError, match="object array"):
            write_state_file(path, {"b0": BoardState({}, {"x": np.array([None], dtype=object)})})


def test_a_state_that_cannot_be_saved_is_one_error_line(tmp_path, caplog):
    store = ModelStore(tmp_path / "m.npz")
    bank = learnt()
    store.adopt("b0", bank, SENSORS, JOINTS)
    bank.unsaveable = {"a": 1}  # a kind of attribute the state format has no place for
    with caplog.at_level(logging.ERROR, logger="capskin.model.store"):
        assert not store.save()
    (line,) = [r.getMessage() for r in caplog.records]
    assert "not saved" in line and "unsaveable" in line
    assert not (tmp_path / "m.npz").exists()


def test_a_state_inconsistent_inside_leaves_the_bank_fresh(tmp_path, caplog):
    """Checked kinds and shapes, but values that do not fit together (a local-cell count beyond
    its table): the load fails after assigning, and the store puts the fresh state back."""
    cfg = ModelConfig(**{**SMALL.__dict__, "local_cell_rad": 0.4, "local_cells": 4})
    b = make_bank(2, 1, cfg)
    feed(b, frames(5, 60, 2, 1), 0)
    state = b.state()
    state["basis.local_used"] = state["basis.local_used"] + 100
    path = tmp_path / "model.npz"
    write_state_file(path, {"b0": BoardState(fingerprint(b, SENSORS, JOINTS), state)})
    bank = make_bank(2, 1, cfg)
    fresh = bank.state()
    with caplog.at_level(logging.WARNING, logger="capskin.model.store"):
        assert ModelStore(path).adopt("b0", bank, SENSORS, JOINTS) == "fresh"
    assert "does not fit" in caplog.text
    same_state(bank.state(), fresh)


def test_a_file_from_before_a_new_model_field_counts_the_field_as_its_default():
    """A state file written before a ModelConfig field existed (tie_margin_pf) names no value for
    it: at the field's default (the behaviour from before) it matches, at another value it does not."""
    now = fingerprint(make_bank(2, 1, SMALL), ["a", "b"], ["j"])
    saved = {**now, "model_config": {k: v for k, v in now["model_config"].items() if k != "tie_margin_pf"}}
    assert differences(saved, now) == []
    other = fingerprint(make_bank(2, 1, replace(SMALL, tie_margin_pf=0.02)), ["a", "b"], ["j"])
    assert differences(saved, other) == ["model_config.tie_margin_pf"]
