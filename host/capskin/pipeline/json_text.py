"""The joint sample record's JSON text, made with the record (the recorder writes it as is).

`{"timestamp": t_s, "angles_rad": {name: angle}}` as json.dumps(separators=(",", ":"),
allow_nan=False) writes it: the names written in once, the numbers with float.__repr__ (what the
encoder uses). None where json.dumps would write otherwise or refuse (not a plain finite float):
the outputs then encode the dict as before. tests/host/pipeline/test_decision_json.py checks it.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any


def plain_number(v: Any) -> str | None:
    """A float or int as the JSON encoder writes it; None for what it refuses or writes otherwise."""
    t = type(v)
    if t is float:
        return float.__repr__(v) if v - v == 0 else None
    if t is int:
        return int.__repr__(v)
    return None


class JointsJson:
    """Per joint-name list: the text of a joint sample record."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)
        ok = len(set(self.names)) == len(self.names) and all(type(n) is str for n in self.names)
        pairs = ",".join(json.dumps(n).replace("%", "%%") + ":%s" for n in self.names)
        self._format = '{"timestamp":%s,"angles_rad":{' + pairs + "}}" if ok else None

    def __call__(self, t_s: float, angles: Sequence[float]) -> str | None:
        if self._format is None or len(angles) != len(self.names):
            return None
        t = plain_number(t_s)
        values = [plain_number(a) for a in angles]
        if t is None or None in values:
            return None
        return self._format % (t, *values)
