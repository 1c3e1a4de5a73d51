"""The live view behind `capskin watch`: one line per robot and board from Zenoh decision records.

Pure: `feed(key, payload, now_s)` takes what a subscriber received, `lines(now_s)` says what to
print. A board not heard from for `silent_s` is shown SILENT (once), never left looking clear.
`table(now_s)` gives the same state in the shape of the daemon's live view (`outputs.view`,
`capskin watch --view`): one board row per robot/board, one sensor row per robot/board/sensor.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from capskin.app.status import BoardStatus, sensor_state


@dataclass
class _Board:
    robot: str
    board: str
    last: dict[str, Any]
    heard_s: float
    shown: bool = False
    silent_shown: bool = False
    n: int = 0


def decision_key(key: str) -> tuple[str, str] | None:
    """'capskin/<robot>/<board>/decisions' -> (robot, board); other keys None."""
    parts = key.split("/")
    if len(parts) == 4 and parts[0] == "capskin" and parts[3] == "decisions":
        return parts[1], parts[2]
    return None


def board_line(robot: str, board: str, msg: dict[str, Any]) -> str:
    stale = msg.get("joints_stale")
    joints = "" if stale is None else (" joints STALE" if stale else " joints ok")
    sensors = " ".join(f"{n}:{sensor_state(s)}" for n, s in msg.get("sensors", {}).items())
    return f"{robot}/{board} seq {msg.get('seq')}{joints} | {sensors}"


class WatchView:
    def __init__(self, silent_s: float = 2.0) -> None:
        self.silent_s = silent_s
        self.boards: dict[tuple[str, str], _Board] = {}
        self._status: dict[str, BoardStatus] = {}  # kept across calls: BoardStatus keeps the fr/s window
        self.n_bad = 0

    def feed(self, key: str, payload: bytes, now_s: float) -> bool:
        """One received sample; False (and counted) when it is not a readable decision record."""
        rb = decision_key(key)
        if rb is None:
            return False
        try:
            msg = json.loads(payload)
            if not isinstance(msg, dict) or not isinstance(msg.get("sensors"), dict):
                raise ValueError("not a decision record")
        except ValueError:
            self.n_bad += 1
            return False
        b = self.boards.get(rb)
        if b is None:
            b = self.boards[rb] = _Board(rb[0], rb[1], msg, now_s)
        b.last, b.heard_s, b.shown, b.silent_shown = msg, now_s, False, False
        b.n += 1
        return True

    def lines(self, now_s: float) -> list[str]:
        """New lines since the last call, boards in name order."""
        out = []
        for _, b in sorted(self.boards.items()):
            if not b.shown:
                out.append(board_line(b.robot, b.board, b.last))
                b.shown = True
            elif not b.silent_shown and now_s - b.heard_s > self.silent_s:
                out.append(
                    f"{b.robot}/{b.board} SILENT for {now_s - b.heard_s:.1f} s (last seq {b.last.get('seq')})"
                )
                b.silent_shown = True
        return out

    def table(self, now_s: float) -> tuple[list[BoardStatus], dict[str, dict[str, Any]], bool | None]:
        """(boards, sensors, joints_stale) for `outputs.view`: a silent board is DOWN and its
        sensors degraded; the joints read stale when any robot's do."""
        boards, sensors, stale = [], {}, []
        for (robot, board), b in sorted(self.boards.items()):
            name = f"{robot}/{board}"
            silent = now_s - b.heard_s > self.silent_s
            st = self._status.setdefault(name, BoardStatus(name))
            st.connected, st.frames = not silent, b.n
            st.reason = f"silent {now_s - b.heard_s:.1f} s" if silent else ""
            for sensor, s in b.last.get("sensors", {}).items():
                sensors[f"{name}/{sensor}"] = dict(s, degraded=True) if silent else s
            if b.last.get("joints_stale") is not None:
                stale.append(bool(b.last["joints_stale"]) or silent)
            boards.append(st)
        return boards, sensors, (any(stale) if stale else None)
