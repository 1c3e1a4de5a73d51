"""The live view's rendering on given states: every column a user reads, unsure states visible."""

from __future__ import annotations

import io

from capskin.app.status import BoardStatus
from capskin.app.view import LiveView, view_renderable
from rich.console import Console


def _text(renderable, width: int = 120) -> str:
    console = Console(file=io.StringIO(), width=width, record=True, color_system=None)
    console.print(renderable)
    return console.export_text()


def _rows(text: str) -> dict[str, list[str]]:
    """Table rows by their first cell (rich's box characters as separators)."""
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.replace("┃", "│").split("│")[1:-1]]
        if cells:
            rows[cells[0]] = cells
    return rows


SENSORS = {
    "link1": {
        "c": 70.2567,
        "base": 68.2,
        "proximity": 1.0,
        "contact": True,
        "mode": "still",
        "degraded": False,
    },
    "link2": {
        "c": 68.5,
        "base": 68.2,
        "proximity": 0.42,
        "contact": False,
        "mode": "moving",
        "degraded": False,
    },
    "link3": {
        "c": None,
        "base": None,
        "proximity": 0.0,
        "contact": False,
        "mode": "learning",
        "degraded": True,
    },
    "link4": {
        "c": 68.0,
        "base": 68.0,
        "proximity": 0.0,
        "contact": False,
        "mode": "still",
        "degraded": False,
    },
}


def test_sensor_rows_show_values_and_states():
    b = BoardStatus("board0", connected=True, frames=100, crc_errors=3, dropped=7, bad_messages=1)
    b.fps, b.reference_updates, b.reconnects = 99.5, 2, 1
    rows = _rows(_text(view_renderable([b], SENSORS, joints_stale=False)))
    assert rows["link1"] == ["link1", "70.257", "68.200", "1.00", "CONTACT", "still", "", "CONTACT"]
    assert rows["link2"][1:4] == ["68.500", "68.200", "0.42"] and rows["link2"][-1] == "prox"
    assert rows["link3"] == ["link3", "-", "-", "0.00", "", "learning", "DEGRADED", "DEGRADED"]
    assert rows["link4"][-1] == "clear"
    assert rows["board0"] == ["board0", "up", "99.5", "7", "3", "1", "2", "1"]


def test_a_down_board_says_why_and_stale_joints_show():
    b = BoardStatus("board0", connected=False, reason="at the MicroPython REPL")
    text = _text(view_renderable([b], {}, joints_stale=True))
    assert "DOWN (at the MicroPython REPL)" in text
    b = BoardStatus("board0", connected=True, note="SIM BEHIND 2.0 s")
    assert "up SIM BEHIND 2.0 s" in _text(view_renderable([b], {}, joints_stale=None))
    assert "(no frames yet)" in text and "joints STALE: every sensor degraded" in text


def test_live_view_leaves_the_final_state():
    out = io.StringIO()
    t = [0.0]
    view = LiveView(Console(file=out, width=120, color_system=None), clock=lambda: t[0])
    b = BoardStatus("board0", connected=True)
    sensors = {"link1": dict(SENSORS["link4"])}
    assert view.update([b], sensors, None)
    t[0] = 0.1
    sensors["link1"]["contact"] = True  # the pipeline updates its dict in place
    assert not view.update([b], sensors, None)  # redrawn at most every 0.25 s
    view.close()  # the final state, also where nothing was redrawn in between
    assert "CONTACT" in out.getvalue().rsplit("sensors", 1)[-1]


def test_unknown_records_show_unknown_never_a_number_or_clear():
    unknown = {"c": None, "base": None, "proximity": None, "contact": None}
    unknown |= {"mode": "unknown", "degraded": True}
    b = BoardStatus("board0", connected=False)
    rows = _rows(_text(view_renderable([b], {"link1": unknown}, joints_stale=None)))
    assert rows["link1"] == ["link1", "-", "-", "-", "", "unknown", "DEGRADED", "UNKNOWN"]
