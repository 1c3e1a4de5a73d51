"""The pose models' state file: versioned, without pickle, written atomically, checked on reading.

One `.npz` (numpy's zip of `.npy` arrays, read with allow_pickle=False) holds every board's bank:
arrays under `<board>:<key>`, and one `__meta__` entry, UTF-8 JSON bytes, with the format name and
version, and per board its scalars and its fingerprint: what must match for the statistics to mean
the same thing in this run (the bank's ModelConfig after seconds are turned into samples, sensor and
joint names in order, joint masks, the basis' terms, ranges and coverage grid). Any problem reading
the file raises `StateFileError` with one line saying what is wrong; the caller starts fresh.

Writing goes to a temporary file in the same directory, fsync'd, then renamed over the old one (and
the directory fsync'd), so a crash mid-write leaves the previous file whole.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from capskin.model.bank import PoseModelBank
from capskin.model.config import ModelConfig
from capskin.model.state import StateValue

FORMAT = "capskin-model-state"
VERSION = 1
META_KEY = "__meta__"

_MODEL_DEFAULTS = json.loads(json.dumps(dataclasses.asdict(ModelConfig())))  # as a file holds them


class StateFileError(Exception):
    """The state file cannot be used (missing, corrupt, truncated, another format or version)."""


@dataclass
class BoardState:
    """One board's saved bank: its fingerprint and its state (capskin.model.state)."""

    fingerprint: dict[str, Any]
    state: dict[str, StateValue]


def fingerprint(
    bank: PoseModelBank, sensor_names: Sequence[str], joint_names: Sequence[str]
) -> dict[str, Any]:
    """What a saved bank must share with this run's bank for its statistics to be reused (JSON)."""
    b = bank.basis
    doc = {
        "model_config": dataclasses.asdict(bank.config),
        "sensors": list(sensor_names),
        "joints": list(joint_names),
        "joint_masks": b.joint_masks.astype(int).tolist(),
        "basis": {
            "exponents": b.exps.tolist(),
            "n_terms": b.n_terms,
            "velocity_terms": b.velocity_terms,
            "velocity_scale_rad_s": b.velocity_scale_rad_s,
            "lo_rad": b.lo_rad.tolist(),
            "span_rad": b.span_rad.tolist(),
            "coverage_bins": b.bins,
            "combo_bins": b.combo_bins,
            "n_cells": b.n_cells,
        },
    }
    return json.loads(json.dumps(doc))  # the form it has after a round trip through the file


def differences(saved: Mapping[str, Any], now: Mapping[str, Any]) -> list[str]:
    """Names of the fingerprint entries that differ (`model_config.degree`, `sensors`, ...). A
    ModelConfig field the saved file does not name (it was written before the field existed) counts
    as its default: the learnt fit is reused under today's default (hold_drop is on by default and
    only changes what is learnt from the next frame on, not what was)."""
    out = []
    for key in sorted(set(saved) | set(now)):
        a, b = saved.get(key), now.get(key)
        if key == "model_config" and isinstance(a, dict):
            a = {**_MODEL_DEFAULTS, **a}
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f"{key}.{k}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        elif a != b:
            out.append(key)
    return out


def write_state_file(path: str | Path, boards: Mapping[str, BoardState]) -> None:
    """Write every board's state to `path` atomically (temp file, fsync, rename, fsync dir)."""
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {"format": FORMAT, "version": VERSION, "boards": {}}
    for board, bs in boards.items():
        if ":" in board:
            raise ValueError(f"board name {board!r} contains ':' (the file's key separator)")
        scalars = {}
        for key, value in bs.state.items():
            if isinstance(value, np.ndarray):
                if value.dtype == object:
                    raise TypeError(f"state {board}:{key} is an object array (no pickle in a state file)")
                arrays[f"{board}:{key}"] = value
            else:
                scalars[key] = value
        meta["boards"][board] = {"fingerprint": bs.fingerprint, "scalars": scalars}
    arrays[META_KEY] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, allow_pickle=False, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def read_state_file(path: str | Path) -> dict[str, BoardState]:
    """Every board's state in `path`; StateFileError (one line, the reason) if it cannot be used."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            if META_KEY not in z.files:
                raise StateFileError(f"{path}: not a capskin model state file (no {META_KEY} entry)")
            meta = json.loads(bytes(z[META_KEY]).decode())
            if not isinstance(meta, dict) or meta.get("format") != FORMAT:
                raise StateFileError(f"{path}: not a capskin model state file")
            if meta.get("version") != VERSION:
                raise StateFileError(
                    f"{path}: state file version {meta.get('version')!r}, this capskin reads {VERSION}"
                )
            arrays = {name: z[name] for name in z.files if name != META_KEY}
    except StateFileError:
        raise
    except FileNotFoundError:
        raise StateFileError(f"{path}: no such file") from None
    except Exception as exc:  # noqa: BLE001 - zip, npy header and JSON errors all mean "unusable"
        raise StateFileError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None
    return _boards(path, meta, arrays)


def _boards(path: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> dict[str, BoardState]:
    boards = meta.get("boards")
    if not isinstance(boards, dict):
        raise StateFileError(f"{path}: no boards table in the state file")
    out: dict[str, BoardState] = {}
    for board, entry in boards.items():
        if not (isinstance(entry, dict) and isinstance(entry.get("fingerprint"), dict)):
            raise StateFileError(f"{path}: board {board!r} has no fingerprint")
        scalars = entry.get("scalars")
        if not isinstance(scalars, dict):
            raise StateFileError(f"{path}: board {board!r} has no scalars table")
        state: dict[str, StateValue] = dict(scalars)
        prefix = f"{board}:"
        state.update({k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)})
        out[board] = BoardState(entry["fingerprint"], state)
    return out
