"""Flat storage for the pose model's arrays: one buffer per dtype, so a compiled kernel takes four.

numba checks and unboxes every array argument on each call, about 0.055 us each
(tools/bench_dispatch.py): the bank's per-frame kernel took 51 arguments, ~3 us a call before it
did anything, more than its own work at one sensor. Here the arrays the kernels use live side by
side in one float64, one int64, one bool and one float32 buffer, with a table of offsets and
shapes at the start of the int64 one; the kernel takes its views from the table
(`kernel._state`). Each array stays an ordinary attribute of its owner (a view into a buffer),
so the numpy path, the state file and the tests see the same arrays as before.

A view only stays the state if nothing rebinds the attribute: `Slot` makes an assignment to one
copy into its storage instead (rebase, regrouping and `load_state` all assign whole arrays).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

KINDS = (np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_), np.dtype(np.float32))
LAYOUT_COLS = 4  # offset, then up to three dimensions (1 where unused)


class Slot:
    """An array attribute with fixed storage: the first assignment stores the array, later ones copy
    into it (numpy broadcasting, same-kind casting; a wrong shape raises), so a view of it taken once
    (the arena's) never goes stale. No __get__: reads come from the instance dict at full speed."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __set__(self, obj: object, value: object) -> None:
        d = obj.__dict__
        cur = d.get(self.name)
        if cur is None:
            d[self.name] = value
        elif value is not cur:  # (an augmented assignment hands back the array itself)
            np.copyto(cur, value)


def slots(cls: type, names: Sequence[str]) -> None:
    """Declare `names` of cls as `Slot`s (for classes whose fields a decorator owns, e.g. dataclasses)."""
    for name in names:
        slot = Slot()
        slot.__set_name__(cls, name)
        setattr(cls, name, slot)


class Arena:
    """The buffers for `fields` ((name, dtype) in the kernel's order) of the given shapes.

    `bind` moves an owner's attribute into its field (the attribute becomes the view); fields not
    bound are the kernels' scratch or copies of constants, reached through `view`."""

    def __init__(self, fields: Sequence[tuple[str, type]], shapes: Mapping[str, tuple[int, ...]]) -> None:
        n = len(fields)
        used = [0, LAYOUT_COLS * n, 0, 0]  # the int64 buffer starts with the layout table
        rows = []
        for name, dtype in fields:
            kind = KINDS.index(np.dtype(dtype))
            shape = tuple(int(d) for d in shapes[name])
            if not 1 <= len(shape) <= LAYOUT_COLS - 1:
                raise ValueError(f"arena field {name}: shape {shape} needs 1..{LAYOUT_COLS - 1} dimensions")
            rows.append((kind, used[kind], shape))
            used[kind] += int(np.prod(shape))
        self.buffers = tuple(np.zeros(max(u, 1), dtype=d) for u, d in zip(used, KINDS, strict=True))
        layout = self.buffers[1][: LAYOUT_COLS * n].reshape(n, LAYOUT_COLS)
        self.views: dict[str, np.ndarray] = {}
        for i, ((name, _), (kind, off, shape)) in enumerate(zip(fields, rows, strict=True)):
            layout[i] = (off, *shape, *([1] * (LAYOUT_COLS - 1 - len(shape))))
            size = int(np.prod(shape))
            self.views[name] = self.buffers[kind][off : off + size].reshape(shape)

    def bind(self, owner: object, attr: str, name: str) -> None:
        """Copy owner.attr into field `name` and make the attribute that view."""
        view = self.views[name]
        value = getattr(owner, attr)
        if np.shape(value) != view.shape or np.asarray(value).dtype != view.dtype:
            got = f"{np.asarray(value).dtype}{list(np.shape(value))}"
            raise ValueError(f"arena field {name}: {got}, expected {view.dtype}{list(view.shape)}")
        view[...] = value
        owner.__dict__[attr] = view

    def bound(self, owner: object, attr: str, name: str) -> bool:
        """owner.attr is still field `name`'s view (tests)."""
        return getattr(owner, attr) is self.views[name]
