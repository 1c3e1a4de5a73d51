"""The compiled paths' per-frame outputs: rows of blocks made for many frames at once.

A frame's outputs (the bank's ModelStep, Fusion's Decisions) are its own arrays: a caller may keep
them (the replay keeps 256 rows of Decisions to write them together). Made one by one they cost a
numpy allocation each (~0.2 us), about 2 us a frame for Fusion.step's seven blocks and event row;
here one float, one int64, one bool and one int8 block hold `FrameBlocks.frames` frames and a
kernel writes frame j's rows (`block[j, row]`). `bank.RowsStep` takes a ModelStep field's view only
when it is read (the hosts read none; the tests read them all).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FrameBlocks", "Row", "bind_rows"]

FRAME_VALUES = 1 << 14  # sensor-frames a block holds at most (1024 sensors: 16 frames)
MAX_FRAMES = 64


class FrameBlocks:
    """Blocks f, i, b, c of (frames, rows, K) (float64, int64, bool, int8) for the outputs of
    `frames` frames; `take` hands out the next frame's index, with new blocks once these are used
    up (the frames before keep theirs: their arrays are views into them)."""

    def __init__(self, n_sensors: int, rows: tuple[int, int, int, int]) -> None:
        self.rows = rows
        self.n_sensors = n_sensors
        self.frames = max(1, min(MAX_FRAMES, FRAME_VALUES // n_sensors))
        self.j = self.frames - 1
        self.f = self.i = self.b = self.c = np.empty(0)
        self.blocks = (self.f, self.i, self.b, self.c)

    def take(self) -> int:
        """The next frame's index into f, i, b, c (its int8 rows are 0)."""
        j = self.j + 1
        if j == self.frames:
            n, k, (nf, ni, nb, nc) = self.frames, self.n_sensors, self.rows
            self.f = np.empty((n, nf, k))
            self.i = np.empty((n, ni, k), dtype=np.int64)
            self.b = np.empty((n, nb, k), dtype=np.bool_)
            self.c = np.zeros((n, nc, k), dtype=np.int8)
            self.blocks = (self.f, self.i, self.b, self.c)
            j = 0
        self.j = j
        return j


class Row:
    """A field of a frame's outputs (bank.RowsStep, fusion.RowsDecisions): its view of the blocks,
    `block` (0-3: f, i, b, c) row `row` of frame `_j`, taken at the first read and kept in the
    instance dict (a non-data descriptor: the dict wins from then on)."""

    def __init__(self, block: int, row: int) -> None:
        self.block, self.row = block, row

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, step: object, owner: type | None = None) -> object:
        if step is None:
            return self
        d = step.__dict__
        view = d["_blocks"][self.block][d["_j"], self.row]
        d[self.name] = view
        return view


def bind_rows(cls: type, rows: dict[str, tuple[int, int]]) -> None:
    """Each field name -> (block, row) of `rows` becomes a `Row` of class `cls`."""
    for name, (block, row) in rows.items():
        field = Row(block, row)
        field.__set_name__(cls, name)
        setattr(cls, name, field)
