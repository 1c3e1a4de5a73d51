"""Per sensor, the lowest reading at each pose cell with no hand near: what "learning" also judges by.

Why: in "learning" the fit in charge does not know the pose (a young fit after a split, joints in a
combination never seen together), and its guess can read pF low where the link's curve rises
steeply. A contact there is judged against the guess and the reading's own recent minimum (a touch
is a step), but a steep pose curve crossed fast is a step too. A reading at a pose seen before,
with no hand near then, says what the environment reads there (a hand only adds capacitance: the
lowest such reading), so a contact must stand above it as well (fusion.py). Off by default: the
measurement over the families, and its cost, are in docs/daemon.md (`learning_memory_rad`).

A cell is `width` rad in every joint. Each sensor keeps a fixed table of cells (open addressing,
PROBES slots from the cell's home slot; a chain with no free slot overwrites its home), so memory
stays bounded on a run of any length: an old cell may be forgotten (its sensor judges as without
the memory there), never confused with another. Plain Python on numpy arrays (`register_jitable`): the numpy
Fusion calls them as they are, and fusion_kernel's compiled code calls the same functions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba.extending import register_jitable

PROBES = 8  # slots looked at from a cell's home slot
EMPTY = -1  # a free slot's key, and the key of no cell
_KEY_MASK = (1 << 63) - 1


def cell_key(q: Sequence[float], width: float) -> int:
    """The pose's cell as a key >= 0; EMPTY when there is none (width 0: off, or an angle not finite).
    Python's hash of a tuple of ints is the same in every process (only str and bytes are salted)."""
    if not width > 0:
        return EMPTY
    cells = []
    for x in q:
        if not math.isfinite(x):
            return EMPTY
        cells.append(2 * math.floor(x / width))  # doubled: hash(-1) == hash(-2), no even n is -1
    return hash(tuple(cells)) & _KEY_MASK


@register_jitable
def _slot(keys: np.ndarray, i: int, key: int) -> int:
    """Sensor i's slot holding cell `key`, else the chain's first free slot, else -1 (chain full)."""
    size = keys.shape[1]
    home = key % size
    for p in range(PROBES):
        s = (home + p) % size
        got = keys[i, s]
        if got == key or got == EMPTY:
            return s
    return -1


@register_jitable
def recall(keys: np.ndarray, values: np.ndarray, i: int, key: int) -> float:
    """Sensor i's lowest reading kept for cell `key` (NaN: none, or forgotten)."""
    s = _slot(keys, i, key)
    if s >= 0 and keys[i, s] == key:
        return values[i, s]
    return math.nan


@register_jitable
def remember(keys: np.ndarray, values: np.ndarray, i: int, key: int, value: float) -> None:
    """Keep `value` for sensor i's cell `key` where it is lower than the kept one: the cell's slot,
    else the first free one, else the home slot (whose cell is forgotten)."""
    s = _slot(keys, i, key)
    if s >= 0 and keys[i, s] == key:
        if value < values[i, s]:
            values[i, s] = value
        return
    if s < 0:
        s = key % keys.shape[1]
    keys[i, s] = key
    values[i, s] = value
