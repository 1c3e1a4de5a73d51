"""An online estimator's learnt state as a flat dict of arrays and scalars, found by enumeration.

The pose model's internals grow new state arrays as the fit is refined; a hand-kept list of what to
save would silently drop the next one. So the state is every attribute of the object that is a numpy
array or a plain scalar (bool, int, float, str, None), and, one level of names deeper, every such
attribute of the objects it holds (a `FitStats`; a `GrowingFits` through its own `state()`):
`"fits.gc"`, `"old.gd"`. Only
what the object was built from (its config and basis, which a state file's fingerprint checks
instead) and scratch buffers are left out, by name, at the call. An attribute of any other type is
an error naming it, so a new kind of state is noticed by the round-trip tests, not lost at a restart.

Loading is all or nothing: every key is checked against the fresh object (same names, same kinds,
same array shapes and dtypes) before anything is assigned, and a mismatch raises `ValueError`
naming the key, leaving the object as it was.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

Scalar = bool | int | float | str | None
StateValue = np.ndarray | Scalar
_SCALARS = (bool, int, float, str, type(None))


def object_state(obj: object, skip: Iterable[str] = ()) -> dict[str, StateValue]:
    """Copies of obj's array and scalar attributes, nested objects' ones under `name.`; see module."""
    out: dict[str, StateValue] = {}
    skipped = set(skip)
    for name, value in sorted(vars(obj).items()):
        if name in skipped:
            continue
        if _is_leaf(value):
            out[name] = _copy(value)
        elif hasattr(value, "__dict__") and not callable(value):
            # an object with its own state() says what it holds; others give their leaves
            own = callable(getattr(value, "state", None))
            inner = value.state() if own else _leaves(name, value, skipped)
            for sub, v in inner.items():
                if f"{name}.{sub}" not in skipped:
                    out[f"{name}.{sub}"] = v
        else:
            raise TypeError(f"state: {name} is a {type(value).__name__}, not an array, scalar or object")
    return out


def load_object_state(
    obj: object, state: Mapping[str, StateValue], skip: Iterable[str] = (), may_lack: Iterable[str] = ()
) -> None:
    """Assign a state from `object_state` to obj (built like the saved one); all checked first.
    `may_lack`: array keys added after states were saved (a frame's transient flag, not a learnt
    value): a state without one loads it as zeros (a fresh object's)."""
    expected = object_state(obj, skip)
    state = dict(state)
    for key in may_lack:
        have = expected.get(key)
        if key not in state and isinstance(have, np.ndarray):
            state[key] = np.zeros_like(have)
    missing = sorted(set(expected) - set(state))
    extra = sorted(set(state) - set(expected))
    if missing or extra:
        raise ValueError(f"state keys differ: missing {missing or 'none'}, unexpected {extra or 'none'}")
    plan: list[tuple[object, str, StateValue]] = []
    for key, have in expected.items():
        value = _checked(key, have, state[key])
        owner: Any = obj
        *path, attr = key.split(".")
        for part in path:
            owner = getattr(owner, part)
        plan.append((owner, attr, value))
    for owner, attr, value in plan:
        setattr(owner, attr, value)


def _leaves(name: str, obj: object, skipped: set[str]) -> dict[str, StateValue]:
    out: dict[str, StateValue] = {}
    for sub, v in sorted(vars(obj).items()):
        if f"{name}.{sub}" in skipped:
            continue
        if not _is_leaf(v):
            raise TypeError(f"state: {name}.{sub} is a {type(v).__name__}, not an array or scalar")
        out[sub] = _copy(v)
    return out


def _is_leaf(value: object) -> bool:
    return isinstance(value, (np.ndarray, np.generic, *_SCALARS))


def _copy(value: Any) -> StateValue:
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _checked(key: str, have: StateValue, value: StateValue) -> StateValue:
    """value, if it can stand where the fresh object holds `have`."""
    if isinstance(have, np.ndarray) or isinstance(value, np.ndarray):
        if not isinstance(value, np.ndarray):
            raise ValueError(f"state {key}: expected an array, got {type(value).__name__}")
        if isinstance(have, np.ndarray) and (value.shape != have.shape or value.dtype != have.dtype):
            got, want = f"{value.dtype}{list(value.shape)}", f"{have.dtype}{list(have.shape)}"
            raise ValueError(f"state {key}: array {got}, expected {want}")
        if have is not None and not isinstance(have, np.ndarray):
            raise ValueError(f"state {key}: expected a {type(have).__name__}, got an array")
        return value.copy()
    # an attribute that may be None or a value (e.g. the last timestamp) takes either
    if have is not None and value is not None and not _same_kind(have, value):
        raise ValueError(f"state {key}: expected a {type(have).__name__}, got {type(value).__name__}")
    return value


def _same_kind(a: Scalar, b: Scalar) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool)
    if isinstance(a, int | float) and isinstance(b, int | float):
        return isinstance(a, float) or isinstance(b, int)  # an int may stand for a whole float
    return type(a) is type(b)
