"""The compiled Fusion step (model/fusion_kernel.py) decides exactly as the numpy path, on random runs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.model import ModelConfig
from capskin.model import fusion_kernel as compiled
from capskin.model.bank import ModelStep
from capskin.model.config import FusionConfig
from capskin.model.fusion import _BOUND, MODE_OF_CODE, Decisions, DeviceResult, Fusion, decision_columns
from hypothesis import given, settings
from hypothesis import strategies as st

SMALL = ModelConfig(gamma=8, epsilon=3, degree=2, coverage_bins=8, combo_bins=4, min_seen=2)
FLOAT_FIELDS = ("base_pf", "proximity")
BOOL_FIELDS = ("base_valid", "contact", "degraded", "disagree", "recalibrate")


def _run(seed: int, k: int, nj: int, n: int, with_device: bool, optional_fields: bool):
    """Frames (t, c, q, device): segments still and moving, touches, NaN and absurd values."""
    rng = np.random.default_rng(seed)
    t = 0.0
    q = rng.uniform(-1, 1, nj)
    env = 20.0 + rng.uniform(0, 5, k)
    dev_base = env.copy()
    moving, left = False, int(rng.integers(5, 60))
    touch = np.zeros(k)
    out = []
    for _ in range(n):
        left -= 1
        if left <= 0:
            moving, left = not moving, int(rng.integers(5, 80))
        t += 0.01 if rng.random() > 0.03 else float(rng.choice([0.0, -0.01, 0.5]))  # repeats, steps back
        if moving:
            q = q + rng.normal(0, 0.05, nj)
        c = env + 0.3 * np.sin(q).sum() + rng.normal(0, 0.01, k)
        if rng.random() < 0.03:  # a hand arrives or leaves (some below touch, some far above)
            j = rng.integers(0, k)
            touch[j] = 0.0 if touch[j] else float(rng.choice([0.3, 0.8, 1.5, 4.0]))
        c = c + touch
        qq, tt = q.copy(), t
        r = rng.random()
        if r < 0.02:
            qq[rng.integers(0, nj)] = np.nan
        elif r < 0.03:
            qq[rng.integers(0, nj)] = float(rng.choice([1e300, -1e300, np.inf]))
        elif r < 0.035:
            tt = math.nan
        bad = rng.random(k) < 0.03
        c[bad] = rng.choice([np.nan, np.inf, 1e6, -5.0], size=int(bad.sum()))
        device = None
        if with_device and rng.random() > 0.02:
            if not moving and rng.random() < 0.05:  # the device takes a new reference
                dev_base = env + touch * rng.random(k) + rng.normal(0, 0.05, k)
            base = np.where(rng.random(k) < 0.05, np.nan, dev_base)
            with np.errstate(invalid="ignore", over="ignore"):  # inf - base, nan_to_num(inf) / 0.5
                prox = np.clip(np.nan_to_num(c - base) / 0.5, 0.0, 1.0)
            prox[rng.random(k) < 0.01] = np.nan
            contact = (prox >= 1.0) & (rng.random(k) > 0.2)
            degraded = rng.random(k) < 0.03
            stuck = rng.random(k) < 0.05 if optional_fields else None
            justified = rng.random(k) < 0.05 if optional_fields else None
            device = DeviceResult(base, prox, contact, degraded, stuck, justified)
        out.append((tt, c, qq, device))
    return out


def _same(a: Decisions, b: Decisions, i: int) -> None:
    assert (a.t_s == b.t_s) or (math.isnan(a.t_s) and math.isnan(b.t_s)), i
    assert a.moving == b.moving, (i, "moving")
    assert a.mode == b.mode, (i, "mode", a.mode, b.mode)
    for name in FLOAT_FIELDS:
        u, v = getattr(a, name), getattr(b, name)
        assert u.shape == v.shape and np.allclose(u, v, rtol=1e-9, atol=0, equal_nan=True), (i, name, u, v)
    for name in BOOL_FIELDS:
        u, v = getattr(a, name), getattr(b, name)
        assert u.dtype == v.dtype == np.bool_ and np.array_equal(u, v), (i, name, u, v)
    for name in ModelStep.__dataclass_fields__:
        u, v = getattr(a.model, name), getattr(b.model, name)
        assert np.array_equal(np.asarray(u), np.asarray(v), equal_nan=True), (i, "model." + name, u, v)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    k=st.integers(1, 5),
    nj=st.integers(1, 3),
    with_device=st.booleans(),
    optional_fields=st.booleans(),
    floor_s=st.sampled_from([0.0, 0.2]),
    prox_debounce=st.integers(1, 3),
    debounce=st.integers(1, 4),
    learn_while_still=st.booleans(),
    bank_kernel=st.sampled_from(["compiled", "numpy"]),
    hold_drop=st.booleans(),
    memory=st.sampled_from([(0.0, 1024), (0.05, 1024), (0.3, 1024), (0.3, 2)]),
    ceiling_pf=st.sampled_from([-1.0, 0.0, 0.25, 2.0]),
)
def test_compiled_fusion_decides_as_the_numpy_path(  # noqa: PLR0913
    seed, k, nj, with_device, optional_fields, floor_s, prox_debounce, debounce, learn_while_still,
    bank_kernel, hold_drop, memory, ceiling_pf,
):  # fmt: skip
    """The compiled Fusion (one call a frame on a compiled bank, three on the bank's numpy path)
    against the numpy Fusion on a bank alike."""
    model = ModelConfig(**{**SMALL.__dict__, "learn_while_still": learn_while_still, "hold_drop": hold_drop})
    cfg = FusionConfig(
        settle_s=0.3,
        still_hold_s=0.1,
        learning_floor_s=floor_s,
        prox_debounce=prox_debounce,
        debounce=debounce,
        learning_memory_rad=memory[0],  # (2 cells: the table full, old cells overwritten)
        learning_memory_cells=memory[1],
        learning_ceiling_pf=ceiling_pf,
    )
    fast, slow = (
        Fusion(k, nj, model, cfg, fusion_kernel=kern, kernel=bank_kernel) for kern in ("compiled", "numpy")
    )
    assert fast._one_call == (bank_kernel == "compiled")
    modes = set()
    for i, (t, c, q, device) in enumerate(_run(seed, k, nj, 400, with_device, optional_fields)):
        a, b = fast.step(t, c, q, device), slow.step(t, c, q, device)
        _same(a, b, i)
        modes.update(b.mode)
    assert "learning" in modes
    assert memory[0] == 0 or (slow._mem_key >= 0).any()  # the memory was used
    assert np.array_equal(fast._mem_key, slow._mem_key)  # the same cells kept, the same readings
    assert np.array_equal(fast._mem_val, slow._mem_val, equal_nan=True)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 4), optional_fields=st.booleans())
def test_one_device_result_refilled_decides_as_a_new_one_a_frame(seed, k, optional_fields):
    """The daemon's and OfflinePipeline's way: one DeviceResult whose arrays are refilled in place
    every frame (Fusion checks it once) decides as a new DeviceResult every frame; a DeviceResult of
    lists (converted, so not kept) too."""
    cfg = FusionConfig(settle_s=0.3, still_hold_s=0.1, learning_floor_s=0.2)
    fresh, refilled, lists = (Fusion(k, 2, SMALL, cfg) for _ in range(3))
    rows = DeviceResult(*(np.zeros(k, dtype=dt) for dt in (float, float, bool, bool, bool, bool)))
    for i, (t, c, q, device) in enumerate(_run(seed, k, 2, 300, True, optional_fields)):
        if device is None:
            a, b, d = (f.step(t, c, q) for f in (fresh, refilled, lists))
        else:
            for name in DeviceResult.__dataclass_fields__:
                value = getattr(device, name)
                getattr(rows, name)[:] = False if value is None else value
            as_lists = DeviceResult(*(None if v is None else list(v) for v in device.__dict__.values()))
            a, b, d = fresh.step(t, c, q, device), refilled.step(t, c, q, rows), lists.step(t, c, q, as_lists)
        _same(a, b, i)
        _same(a, d, i)
    assert refilled._device_checked[0] is rows and lists._device_checked[0] is None


def test_the_random_runs_reach_every_mode_and_outcome():
    """The equivalence runs above cover still, moving and learning, contact, disagree, recalibrate."""
    seen: dict[str, int] = {}
    for seed in range(6):
        f = Fusion(3, 2, SMALL, FusionConfig(settle_s=0.3, still_hold_s=0.1, learning_floor_s=0.2))
        for t, c, q, device in _run(seed, 3, 2, 600, True, True):
            d = f.step(t, c, q, device)
            for m in d.mode:
                seen[m] = seen.get(m, 0) + 1
            for name in ("contact", "disagree", "recalibrate", "degraded"):
                seen[name] = seen.get(name, 0) + int(np.sum(getattr(d, name)))
            seen["moving_frames"] = seen.get("moving_frames", 0) + int(d.moving)
    outcomes = ("contact", "disagree", "recalibrate", "degraded", "moving_frames")
    for what in ("still", "moving", "learning", *outcomes):
        assert seen.get(what, 0) > 0, (what, seen)


def test_decisions_of_earlier_frames_are_not_overwritten():
    """Each frame's arrays are its own, across the output blocks' boundaries (frame_rows): a caller
    keeping Decisions and their ModelStep sees them unchanged later."""
    f = Fusion(2, 1, SMALL)
    per_block = f._out.frames
    keep = (0, 1, per_block - 1, per_block, 2 * per_block + 3)
    kept = {}
    for i in range(3 * per_block + 5):
        d = f.step(0.01 * i, [20.0 + 0.1 * i, 21.0 + 0.5 * math.sin(i)], [0.01 * i])
        if i in keep:
            values = {n: np.copy(getattr(d, n)) for n in FLOAT_FIELDS + BOOL_FIELDS}
            values.update(
                {"model." + n: np.copy(getattr(d.model, n)) for n in ModelStep.__dataclass_fields__}
            )
            kept[i] = (d, values)
    for i, (d, values) in kept.items():
        for n, v in values.items():
            got = getattr(d.model, n[6:]) if n.startswith("model.") else getattr(d, n)
            assert np.array_equal(got, v, equal_nan=True), (i, n)


def _assert_bound(f: Fusion) -> None:
    """Every bound attribute is still its arena view, and the kernel's views are the arena's."""
    owners = {"": f, "contact": f._contact, "m_contact": f._m_contact, "prox": f._prox}
    for name, (owner, attr) in _BOUND.items():
        assert f._arena.bound(owners[owner], attr, name), (owner, attr)
    got = compiled.fusion_layout(*f._arena.buffers[:3])
    for i, (name, _) in enumerate(compiled.FUSION_FIELDS):
        v = f._arena.views[name]
        assert tuple(got[i]) == (v.ctypes.data, v.size, v.ndim), name


def test_the_kernel_sees_fusions_arrays_through_steps_and_reset():
    f = Fusion(3, 2, SMALL, FusionConfig(settle_s=0.3, still_hold_s=0.1, learning_floor_s=0.2))
    _assert_bound(f)
    for t, c, q, dev in _run(4, 3, 2, 300, True, True):
        f.step(t, c, q, dev)
    assert f.bank.basis.n_rebases > 0
    _assert_bound(f)
    f.reset()
    _assert_bound(f)


def test_the_one_call_meets_the_rare_frames_and_decides_as_the_numpy_path():
    """The frames the one call hands back to Python (the fit range grows: the call again; the
    bank's transitions, regrouping) happen in the random runs, and decide as the numpy path."""
    seen = {"_grow_range": 0, "_transitions": 0, "_write_old_gd": 0}
    for seed in range(4):
        cfg = FusionConfig(settle_s=0.3, still_hold_s=0.1, learning_floor_s=0.2)
        fast, slow = (Fusion(3, 2, SMALL, cfg, fusion_kernel=kern) for kern in ("compiled", "numpy"))
        assert fast._one_call
        for name in seen:
            method = getattr(fast.bank, name)

            def counted(*a, _m=method, _n=name, **kw):  # noqa: ANN002, ANN003, ANN202
                seen[_n] += 1
                return _m(*a, **kw)

            setattr(fast.bank, name, counted)
        for i, (t, c, q, device) in enumerate(_run(seed, 3, 2, 500, True, True)):
            _same(fast.step(t, c, q, device), slow.step(t, c, q, device), i)
    assert all(n > 0 for n in seen.values()), seen


def test_reset_of_the_compiled_fusion_behaves_as_new():
    frames = _run(3, 2, 2, 200, True, True)
    used, new = Fusion(2, 2, SMALL), Fusion(2, 2, SMALL)
    for t, c, q, dev in frames:
        used.step(t, c, q, dev)
    used.reset()
    for i, (t, c, q, dev) in enumerate(frames):
        _same(used.step(t, c, q, dev), new.step(t, c, q, dev), i)


def test_unknown_fusion_kernel_is_named():
    with pytest.raises(ValueError, match="fusion_kernel must be one of compiled, numpy"):
        Fusion(1, 1, fusion_kernel="fast")


def test_wrong_shapes_raise_as_on_the_numpy_path():
    for kern in ("compiled", "numpy"):
        f = Fusion(2, 2, SMALL, fusion_kernel=kern)
        with pytest.raises(ValueError, match="c_pf has shape"):
            f.step(0.0, [1.0, 2.0, 3.0], [0.0, 0.0])
        with pytest.raises(ValueError, match="angles_rad has shape"):
            f.step(0.0, [1.0, 2.0], [0.0])


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 4), start=st.integers(0, 100), n=st.integers(1, 200))
def test_decision_columns_are_the_fields_of_each_frame(seed, k, start, n):
    """decision_columns of consecutive (and not consecutive) compiled Decisions, across the output
    blocks' boundaries, equals each frame's own fields; a numpy-path Decisions among them: None."""
    cfg = FusionConfig(settle_s=0.3, still_hold_s=0.1, learning_floor_s=0.2)
    f = Fusion(k, 2, SMALL, cfg)
    ds = [f.step(t, c, q, device) for t, c, q, device in _run(seed, k, 2, start + n, True, True)][start:]
    for chosen in (ds, ds[::3], ds[::-1]):
        base, prox, flags, codes = decision_columns(chosen)
        assert np.array_equal(base, np.array([d.base_pf for d in chosen]), equal_nan=True)
        assert np.array_equal(prox, np.array([d.proximity for d in chosen]), equal_nan=True)
        want = np.array([(d.contact, d.degraded, d.disagree) for d in chosen])
        assert flags.dtype == np.bool_ and np.array_equal(flags, want)
        assert [tuple(MODE_OF_CODE[m] for m in row) for row in codes.tolist()] == [d.mode for d in chosen]
    slow = Fusion(k, 2, SMALL, cfg, fusion_kernel="numpy")
    assert decision_columns([*ds[:2], slow.step(0.0, np.full(k, 20.0), np.zeros(2))]) is None
