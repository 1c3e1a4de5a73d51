"""`capskin run --view`: a live per-sensor table in the terminal (rich), like python-can's viewer.

One row per sensor (capacitance and reference in pF, proximity, contact, whose reference is in
charge, degraded, and the one-word state of the status line, `status.sensor_state`), one row
per board (link, frames/s, sequence drops, CRC errors, undecodable messages, reference updates,
reconnects), and the joints' state. `view_renderable` is pure (tests render it on given states);
`LiveView` redraws it a few times a second and leaves the final state on screen.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from capskin.app.status import BoardStatus, sensor_state

STATE_STYLE = {"CONTACT": "bold red", "prox": "yellow", "clear": "green"}  # anything else: unsure


def _pf(x: Any) -> str:
    return "-" if x is None else f"{x:.3f}"


def _state(word: str) -> Text:
    return Text(word, style=STATE_STYLE.get(word, "bold magenta"))


def view_renderable(boards: list[BoardStatus], sensors: dict[str, dict[str, Any]], joints_stale: bool | None):
    """The whole view for one moment: boards table, sensors table, joints line."""
    bt = Table(title="boards", title_justify="left", expand=False)
    for col in ("board", "link", "fr/s", "drops", "CRC err", "bad", "ref upd", "reconn"):
        bt.add_column(col, justify="left" if col in ("board", "link") else "right")
    for b in boards:
        link = (
            Text("up", style="green")
            if b.connected
            else Text("DOWN" + (f" ({b.reason})" if b.reason else ""), style="bold red")
        )
        if b.note:  # e.g. a simulated board behind real time
            link.append(f" {b.note}", style="yellow")
        bt.add_row(
            b.name,
            link,
            f"{b.fps:.1f}",
            str(b.dropped),
            str(b.crc_errors),
            str(b.bad_messages),
            str(b.reference_updates),
            str(b.reconnects),
        )
    st = Table(title="sensors", title_justify="left", expand=False)
    for col in ("sensor", "c (pF)", "ref (pF)", "prox", "contact", "mode", "degraded", "state"):
        st.add_column(col, justify="right" if col in ("c (pF)", "ref (pF)", "prox") else "left")
    for name, s in sensors.items():
        st.add_row(
            name,
            _pf(s.get("c")),
            _pf(s.get("base")),
            "-" if s.get("proximity") is None else f"{s['proximity']:.2f}",  # None: unknown record
            Text("CONTACT", style="bold red") if s.get("contact") else "",
            str(s.get("mode", "")),
            Text("DEGRADED", style="bold magenta") if s.get("degraded") else "",
            _state(sensor_state(s)),
        )
    if not sensors:
        st.add_row("(no frames yet)", *[""] * 7)
    parts: list[Any] = [bt, st]
    if joints_stale is not None:
        parts.append(
            Text(
                "joints STALE: every sensor degraded" if joints_stale else "joints ok",
                style="bold red" if joints_stale else "green",
            )
        )
    return Group(*parts)


class LiveView:
    """The daemon's live view on stderr; the same calls as StatusLine (update, write, close)."""

    def __init__(
        self,
        console: Console | None = None,
        every_s: float = 0.25,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.console = console if console is not None else Console(stderr=True)
        self.every_s, self.clock = every_s, clock
        self._last = -1e18
        self._state: tuple[list[BoardStatus], dict[str, Any], bool | None] = ([], {}, None)
        self._live = Live(
            console=self.console, auto_refresh=False, redirect_stdout=False, redirect_stderr=False
        )
        self._live.start()

    def update(self, boards: list[BoardStatus], sensors: dict[str, Any], joints_stale: bool | None) -> bool:
        now = self.clock()
        for b in boards:
            b.tick(now)
        self._state = (boards, sensors, joints_stale)
        if now - self._last < self.every_s:
            return False
        self._last = now
        self._live.update(view_renderable(*self._state), refresh=True)
        return True

    def write(self, text: str) -> None:
        """The status line's final text: the view shows its own final state in `close` instead."""

    def close(self) -> None:
        self._live.update(view_renderable(*self._state), refresh=True)
        self._live.stop()
