"""A decisions stream: what the plots draw, from the scorer in memory or from a file.

Files (chosen by suffix):
- `.mcap`: a daemon recording; decisions on `/capskin/decisions`, joints on `/capskin/joints`.
- `.jsonl`: one JSON object per line, the same objects as the recording's messages: decision
  lines `{"t": s, "sensors": {"<name>": {"c", "base", "proximity", "contact", "mode",
  "degraded"}}}` (optionally `"truth": {"<name>": {"ref", "state"}}`, written by
  `capskin score --save`), joint lines `{"t": s, "angles_rad": {"<joint>": rad}}`.
- `.csv`: `t`, `cap_<name>`, `joint_<name>`: capacitance and pose only (no decisions).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

STATE_CODES = {"none": 0, "proximity": 1, "contact": 2}
UNSURE_MODES = ("learning", "paused")  # capskin modes without a trusted reference (docs/daemon.md)


@dataclass
class DecisionStream:
    """T decision samples of K sensors, and joint samples on their own clock (J x L)."""

    sensors: tuple[str, ...]
    t_s: np.ndarray
    c_pf: np.ndarray
    base_pf: np.ndarray  # NaN where no reference
    proximity: np.ndarray
    contact: np.ndarray
    mode: list[tuple[str, ...]]
    joints: tuple[str, ...] = ()
    joint_t_s: np.ndarray | None = None
    angles_rad: np.ndarray | None = None
    ref_pf: np.ndarray | None = None  # truth, from the simulator only
    state: np.ndarray | None = None  # truth, from the simulator only
    title: str = ""
    has_decisions: bool = True
    degraded: np.ndarray | None = None  # T x K bool: the method says the value is not to be trusted

    def unsure(self) -> np.ndarray:
        """T x K: the method is unsure (no trusted reference, degraded, or learning/paused)."""
        u = ~np.isfinite(self.base_pf)
        if self.degraded is not None:
            u = u | self.degraded
        if self.mode:
            u = u | np.array([[m in UNSURE_MODES for m in row] for row in self.mode], dtype=bool)
        return u

    def angles_at_decisions(self) -> np.ndarray | None:
        """Joint angles interpolated at the decision times (T x L), or None without joints."""
        if self.angles_rad is None or self.joint_t_s is None or not len(self.joint_t_s):
            return None
        return np.column_stack(
            [np.interp(self.t_s, self.joint_t_s, self.angles_rad[:, j]) for j in range(len(self.joints))]
        )


def _num(x: Any) -> float:
    return math.nan if x is None else float(x)


def from_objects(objs: Iterable[dict[str, Any]], title: str = "") -> DecisionStream:
    """Build a stream from decision and joint objects (the JSONL / MCAP message shapes)."""
    rows: list[dict[str, Any]] = []
    joint_rows: list[tuple[float, dict[str, float]]] = []
    for o in objs:
        t = o.get("t", o.get("timestamp"))
        if t is None:
            continue
        if "sensors" in o:
            rows.append(o)
            if "angles_rad" in o:
                joint_rows.append((float(t), o["angles_rad"]))
        elif "angles_rad" in o:
            joint_rows.append((float(t), o["angles_rad"]))
    if not rows:
        raise ValueError("no decision messages (objects with 'sensors')")
    sensors = tuple(rows[0]["sensors"])
    joints = tuple(joint_rows[0][1]) if joint_rows else ()

    def col(key: str, conv) -> np.ndarray:
        return np.array([[conv(r["sensors"].get(s, {}).get(key)) for s in sensors] for r in rows])

    has_truth = all("truth" in r for r in rows)
    ref = state = None
    if has_truth:
        ref = np.array([[_num(r["truth"][s]["ref"]) for s in sensors] for r in rows])
        state = np.array([[STATE_CODES.get(r["truth"][s]["state"], 0) for s in sensors] for r in rows])
    return DecisionStream(
        sensors=sensors,
        t_s=np.array([float(r.get("t", r.get("timestamp"))) for r in rows]),
        c_pf=col("c", _num),
        base_pf=col("base", _num),
        proximity=col("proximity", lambda x: 0.0 if x is None else float(x)),
        contact=col("contact", bool),
        mode=[tuple(str(r["sensors"][s].get("mode", "")) for s in sensors) for r in rows],
        joints=joints,
        joint_t_s=np.array([t for t, _ in joint_rows]) if joint_rows else None,
        angles_rad=np.array([[a.get(j, math.nan) for j in joints] for _, a in joint_rows])
        if joint_rows
        else None,
        ref_pf=ref,
        state=state,
        title=title,
        degraded=col("degraded", bool),
    )


def to_objects(stream: DecisionStream) -> Iterable[dict[str, Any]]:
    """The stream as JSONL objects (decision lines, with joints and truth inline when known)."""
    names = {v: k for k, v in STATE_CODES.items()}
    angles = stream.angles_at_decisions()
    for i, t in enumerate(stream.t_s):
        sensors = {}
        for k, s in enumerate(stream.sensors):
            base = stream.base_pf[i, k]
            sensors[s] = {
                "c": float(stream.c_pf[i, k]),
                "base": None if math.isnan(base) else float(base),
                "proximity": float(stream.proximity[i, k]),
                "contact": bool(stream.contact[i, k]),
                "mode": stream.mode[i][k] if stream.mode else "",
                "degraded": bool(stream.degraded[i, k]) if stream.degraded is not None else False,
            }
        obj: dict[str, Any] = {"t": float(t), "sensors": sensors}
        if angles is not None:
            obj["angles_rad"] = {j: float(angles[i, n]) for n, j in enumerate(stream.joints)}
        if stream.ref_pf is not None and stream.state is not None:
            obj["truth"] = {
                s: {"ref": float(stream.ref_pf[i, k]), "state": names[int(stream.state[i, k])]}
                for k, s in enumerate(stream.sensors)
            }
        yield obj


def write_jsonl(stream: DecisionStream, path: str | Path) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        for obj in to_objects(stream):
            fh.write(json.dumps(obj, separators=(",", ":")) + "\n")


def _read_jsonl(path: Path) -> DecisionStream:
    def objs():
        with open(path, encoding="utf-8") as fh:
            for n, line in enumerate(fh, 1):
                if line.strip():
                    try:
                        yield json.loads(line)
                    except json.JSONDecodeError as exc:
                        raise ValueError(f"{path}:{n}: not JSON ({exc.msg})") from None

    return from_objects(objs(), title=path.stem)


def _read_mcap(path: Path) -> DecisionStream:
    from capskin.record.mcap_reader import read_recording
    from capskin.record.schemas import DECISIONS_TOPIC, JOINTS_TOPIC

    _, messages = read_recording(path)
    objs = []
    for m in messages:
        if m.topic == DECISIONS_TOPIC:
            objs.append(m.json())
        elif m.topic == JOINTS_TOPIC:
            j = m.json()
            objs.append({"t": j.get("timestamp"), "angles_rad": j.get("angles_rad", {})})
    return from_objects(objs, title=path.stem)


def _read_csv(path: Path) -> DecisionStream:
    from capskin.record.csv_reader import read_csv, read_header

    header = read_header(path)
    rows = list(read_csv(path))
    t = np.array([r.t_s for r in rows])
    c = np.array([[r.cap_pf[n] for n in header.cap_names] for r in rows])
    a = (
        np.array([[r.joints_rad[n] for n in header.joint_names] for r in rows])
        if header.joint_names
        else None
    )
    nan = np.full_like(c, np.nan)
    return DecisionStream(
        sensors=tuple(header.cap_names),
        t_s=t,
        c_pf=c,
        base_pf=nan,
        proximity=np.zeros_like(c),
        contact=np.zeros(c.shape, dtype=bool),
        mode=[],
        joints=tuple(header.joint_names),
        joint_t_s=t if a is not None else None,
        angles_rad=a,
        title=path.stem,
        has_decisions=False,
    )


def read_stream(path: str | Path) -> DecisionStream:
    """Read a decisions stream from .mcap, .jsonl or .csv (ValueError names the problem)."""
    p = Path(path)
    readers = {".mcap": _read_mcap, ".jsonl": _read_jsonl, ".csv": _read_csv}
    try:
        reader = readers[p.suffix.lower()]
    except KeyError:
        raise ValueError(f"{p}: unknown file type {p.suffix!r} (use .mcap, .jsonl or .csv)") from None
    return reader(p)
