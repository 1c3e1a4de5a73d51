"""The decision record: the one JSON object every output carries (`record.schemas.DECISIONS_SCHEMA`).

Built here only, for a frame the live pipeline decided, for a row of a CSV or bag replay, and for
an "unknown" record (link down, frames late, a frame that could not be used). Arrays become Python
values once per frame, column by column (per-element numpy scalars cost ~4 µs per sensor).
Non-finite numbers become null (JSON has no NaN); a sensor without capacitance is never clear.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from itertools import chain
from typing import Any

import numpy as np

from capskin.model.fusion import MODE_OF_CODE, Decisions, decision_columns
from capskin.pipeline.json_text import plain_number
from capskin.pipeline.policy import MOVING

MODE_UNKNOWN = "unknown"  # no usable frame: every value null, degraded


def finite_list(x: Any) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in np.asarray(x, dtype=float).tolist()]


def _rows(names: Sequence[str], **columns: list[Any]) -> dict[str, dict[str, Any]]:
    """Per-sensor dicts from whole columns, keys in argument order."""
    keys = list(columns)
    rows = zip(*columns.values(), strict=True)
    return {n: dict(zip(keys, row, strict=True)) for n, row in zip(names, rows, strict=True)}


def _flag_columns(flags: np.ndarray | None) -> dict[str, list[Any]]:
    if flags is None:
        return {}
    return {"flags": flags.tolist(), "device_moving": ((flags & MOVING) != 0).tolist()}


def fused_sensors(
    names: Sequence[str], c_pf: Any, d: Decisions, flags: np.ndarray | None = None
) -> dict[str, dict[str, Any]]:
    """Sensors decided by Fusion (device standstill result + pose model); `flags` the device's bits
    when it sent them (live and MCAP replay; a CSV row has none). One dict literal per sensor from
    whole columns (the keys in the schema's order)."""
    return _fused_dicts(*_fused_columns(names, c_pf, d, flags))


def _fused_columns(
    names: Sequence[str], c_pf: Any, d: Decisions, flags: np.ndarray | None
) -> tuple[tuple[Sequence[Any], ...], list[int] | None, list[bool] | None]:
    """A fused record's per-sensor values as Python lists (names, c, base, proximity, contact,
    mode, degraded, disagree; no capacitance is degraded: not clear), and the device flags and
    their MOVING bit when given."""
    isfinite = math.isfinite
    c = [v if isfinite(v) else None for v in _values(c_pf, _FLOAT)]
    base = [v if isfinite(v) else None for v in _values(d.base_pf, _FLOAT)]
    prox = _values(d.proximity, _FLOAT)
    contact = _values(d.contact, _BOOL)
    degraded = [g or v is None for g, v in zip(_values(d.degraded, _BOOL), c, strict=True)]
    disagree = _values(d.disagree, _BOOL)
    columns = (names, c, base, prox, contact, d.mode, degraded, disagree)
    if flags is None:
        return columns, None, None
    fl = flags.tolist()
    return columns, fl, [(f & MOVING) != 0 for f in fl]


def _fused_dicts(
    columns: tuple[Sequence[Any], ...], fl: list[int] | None, moving: list[bool] | None
) -> dict[str, dict[str, Any]]:
    """The per-sensor dicts of `_fused_columns`' values, keys in the schema's order."""
    if fl is None or moving is None:
        return {
            n: {
                "c": cv,
                "base": bv,
                "proximity": pv,
                "contact": ct,
                "mode": m,
                "degraded": dg,
                "disagree": ds,
            }
            for n, cv, bv, pv, ct, m, dg, ds in zip(*columns, strict=True)
        }
    return {
        n: {
            "c": cv,
            "base": bv,
            "proximity": pv,
            "contact": ct,
            "mode": m,
            "degraded": dg,
            "flags": f,
            "device_moving": mv,
            "disagree": ds,
        }
        for n, cv, bv, pv, ct, m, dg, ds, f, mv in zip(*columns, fl, moving, strict=True)
    }


def device_sensors(
    names: Sequence[str],
    c_pf: np.ndarray,
    base_pf: np.ndarray,
    proximity: np.ndarray,
    contact: np.ndarray,
    mode: str,
    degraded: np.ndarray,
    flags: np.ndarray,
) -> dict[str, dict[str, Any]]:
    """Sensors decided by the device alone (no joints configured, or the pose model paused)."""
    return _rows(
        names,
        c=finite_list(c_pf),
        base=finite_list(base_pf),
        proximity=proximity.tolist(),
        contact=contact.tolist(),
        mode=[mode] * len(names),
        degraded=degraded.tolist(),
        **_flag_columns(flags),
    )


def unknown_sensors(names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Sensors of a board without a usable frame: nothing known, degraded."""
    return {
        n: {
            "c": None,
            "base": None,
            "proximity": None,
            "contact": None,
            "mode": MODE_UNKNOWN,
            "degraded": True,
        }
        for n in names
    }


def decision_record(
    t_s: float,
    sensors: dict[str, dict[str, Any]],
    *,
    board: str | None = None,
    seq: int | None = None,
    link: str | None = None,
    joints_stale: bool | None = None,
) -> dict[str, Any]:
    """The decision record; `link` only in unknown records, `joints_stale` only with joints."""
    msg: dict[str, Any] = {"timestamp": t_s, "t": t_s}
    if board is not None:
        msg["board"] = board
    if seq is not None:
        msg["seq"] = seq
    if link is not None:
        msg["link"] = link
    msg["sensors"] = sensors
    if joints_stale is not None:
        msg["joints_stale"] = joints_stale
    return msg


_JSON_BOOL = ("false", "true")


class FusedRecords:
    """The live pipeline's decision record for a frame decided by Fusion, and its JSON text, from the
    same columns: `decision_record(t_s, fused_sensors(names, c_pf, d, flags), board=, seq=,
    joints_stale=)` and what json.dumps(separators=(",", ":"), allow_nan=False) writes for it, so
    the recorder does not encode the dict again. The text is None where json.dumps would refuse a
    value (a non-finite proximity or time) or a value is not a plain float: the outputs then encode
    the dict, and fail, as before. One pass over Python lists (numpy calls on 4-element arrays cost
    about 1 µs each); tests/host/pipeline/test_decision_json.py checks both against the reference."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        self._strings: dict[str, str] = {}  # a mode's JSON text
        self._formats: dict[tuple[bool, str | None, bool, bool], str] = {}
        # the text keys sensors as the dict does: by distinct names (every config's), as strings
        self._text_ok = len(set(self.names)) == len(self.names) and all(map(_is_str, self.names))

    def _string(self, text: str) -> str:
        got = self._strings.get(text)
        if got is None:
            got = self._strings[text] = json.dumps(text)
        return got

    def __call__(
        self,
        t_s: float,
        c_pf: Any,
        d: Decisions,
        flags: np.ndarray | None = None,
        *,
        board: str | None = None,
        seq: int | None = None,
        joints_stale: bool | None = None,
        text: bool = True,
    ) -> tuple[dict[str, Any], str | None]:
        """(the record, its JSON text); `text=False`: no output takes text, None for it."""
        columns, fl, moving = _fused_columns(self.names, c_pf, d, flags)
        sensors = _fused_dicts(columns, fl, moving)
        msg = decision_record(t_s, sensors, board=board, seq=seq, joints_stale=joints_stale)
        return msg, self._text(t_s, columns, fl, moving, board, seq, joints_stale) if text else None

    def text(
        self,
        t_s: float,
        c_pf: Any,
        d: Decisions,
        flags: np.ndarray | None = None,
        *,
        board: str | None = None,
        seq: int | None = None,
        joints_stale: bool | None = None,
    ) -> str:
        """The record's JSON text alone, without the dict (replay writes one line per row). Where
        `_text` cannot write it, json.dumps of the record, which refuses what json.dumps refuses."""
        columns, fl, moving = _fused_columns(self.names, c_pf, d, flags)
        got = self._text(t_s, columns, fl, moving, board, seq, joints_stale)
        if got is not None:
            return got
        msg, _ = self(t_s, c_pf, d, flags, board=board, seq=seq, joints_stale=joints_stale, text=False)
        return json.dumps(msg, separators=(",", ":"), allow_nan=False)

    def _text(
        self,
        t_s: float,
        columns: tuple[list[Any], ...],
        fl: list[int] | None,
        moving: list[bool] | None,
        board: str | None,
        seq: int | None,
        joints_stale: bool | None,
    ) -> str | None:
        """One %-format of the values each turned to text by a C-level map (a float's repr is
        most of the cost: ~0.4 µs each on the VM)."""
        t = plain_number(t_s)
        if (
            t is None
            or not self._text_ok
            or (board is not None and type(board) is not str)
            or (seq is not None and type(seq) is not int)
            or (joints_stale is not None and type(joints_stale) is not bool)
        ):
            return None
        _, c, base, prox, contact, mode, degraded, disagree = columns
        total = sum(prox)  # the columns are floats (tolist); a non-finite one makes the sum one
        if not total - total == 0 and not all(map(math.isfinite, prox)):
            return None  # json.dumps refuses it
        try:
            modes = list(map(self._strings.__getitem__, mode))
        except KeyError:
            if not all(map(_is_str, mode)):
                return None
            modes = [self._string(m) for m in mode]
        r, tf = float.__repr__, _JSON_BOOL.__getitem__
        cols = [
            map(r, c) if None not in c else map(_json_or_null, c),
            map(r, base) if None not in base else map(_json_or_null, base),
            map(r, prox),
            map(tf, contact),
            modes,
            map(tf, degraded),
        ]
        if fl is not None and moving is not None:
            if not all(type(f) is int for f in fl):
                return None
            cols += [map(int.__repr__, fl), map(tf, moving)]
        cols.append(map(tf, disagree))
        fmt = self._format(fl is not None, board, seq is not None, joints_stale is not None)
        head = (t, t) if seq is None else (t, t, int.__repr__(seq))
        tail = () if joints_stale is None else (_JSON_BOOL[joints_stale],)
        return fmt % (*head, *chain.from_iterable(zip(*cols, strict=True)), *tail)

    def block_text(self, t_s: Sequence[float], c_pf: Sequence[Any], ds: Sequence[Decisions]) -> str:
        """`text` of many rows (no flags, board, seq or joints_stale: CSV and bag replay) joined by
        newlines. Where every time, c, base and proximity is a finite float and every mode's text
        is known, the values of all rows become text in a few C-level passes and one %-format
        (per row the Python around them was most of `text`); else `text` row by row."""
        fast = self._block_values(t_s, c_pf, ds)
        if fast is None:
            return "\n".join(map(self.text, t_s, c_pf, ds))
        fmt, values = fast
        return "\n".join([fmt] * len(ds)) % tuple(values)

    def _block_values(
        self, t_s: Sequence[float], c_pf: Sequence[Any], ds: Sequence[Decisions]
    ) -> tuple[str, list[str]] | None:
        """The format of one row and the values of all rows in order, or None where `_text` may
        write otherwise (a null, a value json.dumps refuses, a mode not seen yet)."""
        n, k = len(ds), len(self.names)
        if not self._text_ok or n == 0 or len(t_s) != n or not all(type(t) is float for t in t_s):
            return None
        columns = decision_columns(ds)  # the compiled Fusion's: sliced from its output blocks
        try:
            c = np.array(c_pf, dtype=np.float64)
            if columns is None:
                base = np.array([d.base_pf for d in ds], dtype=np.float64)
                prox = np.array([d.proximity for d in ds], dtype=np.float64)
                flags = np.array([(d.contact, d.degraded, d.disagree) for d in ds], dtype=bool)
            else:
                base, prox, flags, codes = columns
        except (TypeError, ValueError):  # ragged or not numbers
            return None
        shape = (n, k)
        if c.shape != shape or base.shape != shape or prox.shape != shape or flags.shape != (n, 3, k):
            return None
        if not (np.isfinite(t_s).all() and np.isfinite(c).all() and np.isfinite(base).all()):
            return None
        if not np.isfinite(prox).all():
            return None
        if columns is None:
            modes = list(chain.from_iterable(d.mode for d in ds))
        else:
            modes = list(map(MODE_OF_CODE.__getitem__, codes.ravel().tolist()))
        if len(modes) != n * k or not all(m in self._strings for m in set(modes)):
            return None
        r, tf = float.__repr__, _JSON_BOOL.__getitem__
        contact, degraded, disagree = (map(tf, flags[:, i].ravel().tolist()) for i in range(3))
        cells = list(
            chain.from_iterable(
                zip(
                    map(r, c.ravel().tolist()),
                    map(r, base.ravel().tolist()),
                    map(r, prox.ravel().tolist()),
                    contact,
                    map(self._strings.__getitem__, modes),
                    degraded,
                    disagree,
                    strict=True,
                )
            )
        )
        per_row = len(cells) // n
        values: list[str] = []
        for i, t in enumerate(map(r, t_s)):
            values += (t, t)
            values += cells[i * per_row : (i + 1) * per_row]
        return self._format(False, None, False, False), values

    def _format(self, flags: bool, board: str | None, seq: bool, stale: bool) -> str:
        """The record's text with %s for each value, the keys (names, board) written in; made once
        per kind of record."""
        key = (flags, board, seq, stale)
        got = self._formats.get(key)
        if got is None:
            got = self._formats[key] = self._make_format(*key)
        return got

    def _make_format(self, flags: bool, board: str | None, seq: bool, stale: bool) -> str:
        fields = ["c", "base", "proximity", "contact", "mode", "degraded"]
        fields += ["flags", "device_moving", "disagree"] if flags else ["disagree"]
        inner = ",".join(f'"{f}":%s' for f in fields)
        rows = ",".join(json.dumps(n).replace("%", "%%") + ":{" + inner + "}" for n in self.names)
        head = '{"timestamp":%s,"t":%s'
        if board is not None:
            head += ',"board":' + json.dumps(board).replace("%", "%%")
        if seq:
            head += ',"seq":%s'
        return head + ',"sensors":{' + rows + "}" + (',"joints_stale":%s}' if stale else "}")


_FLOAT, _BOOL = np.dtype(float), np.dtype(bool)


def _values(x: Any, dtype: np.dtype) -> list[Any]:
    """np.asarray(x, dtype=dtype).tolist(), without the call for an array of that dtype already."""
    if type(x) is np.ndarray and x.dtype is dtype:
        return x.tolist()
    return np.asarray(x, dtype=dtype).tolist()


def _is_str(v: Any) -> bool:
    return type(v) is str


def _json_or_null(v: float | None) -> str:
    """c and base: a finite float (the columns hold no other) or None."""
    return "null" if v is None else float.__repr__(v)
