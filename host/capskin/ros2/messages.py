"""A capskin decision record as standard ROS 2 messages and as one capskin_msgs/SkinFrame (pure).

Per board `/capskin/<robot>/<board>/`:
- `diagnostics` diagnostic_msgs/msg/DiagnosticArray: one status per sensor, level ERROR when
  degraded, WARN while learning or when joints are stale, else OK; values c_pf, base_pf, proximity,
  contact, mode, flags;
- `frame` capskin_msgs/msg/SkinFrame: every field of the record;
per sensor `/capskin/<robot>/<board>/<sensor>/`: `proximity` std_msgs/msg/Float32 (0..1) and
`contact` std_msgs/msg/Bool. A degraded sensor's contact is its own reading: the degraded flag is
on the diagnostics, which a safety node must watch (docs/daemon.md). An unknown record (board not
live, frames late: no reading at all) publishes no proximity or contact message, since a Bool
cannot say "unknown" and `false` would read as clear: those topics go silent (a ROS node's topic
timeout sees it) while diagnostics say ERROR and the SkinFrame says degraded.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any

from capskin.ros2.cdr import stamp, types

DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
FLOAT32 = "std_msgs/msg/Float32"
BOOL = "std_msgs/msg/Bool"
SKIN_FRAME = "capskin_msgs/msg/SkinFrame"
OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/msg/DiagnosticStatus levels


def _f32(x: Any) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else math.nan


def level_of(sensor: Mapping[str, Any], joints_stale: bool) -> int:
    if sensor.get("degraded", True):
        return ERROR
    if sensor.get("mode") == "learning" or joints_stale:
        return WARN
    return OK


def _text(x: Any) -> str:
    if x is None:
        return "nan"
    return str(x).lower() if isinstance(x, bool) else str(x)


def diagnostics(decision: Mapping[str, Any], robot: str) -> Any:
    t = types()
    board = str(decision.get("board", ""))
    stale = bool(decision.get("joints_stale", False))
    status = []
    for name, s in decision["sensors"].items():
        values = [
            t["diagnostic_msgs/msg/KeyValue"](key=k, value=_text(s.get(src)))
            for k, src in (
                ("c_pf", "c"),
                ("base_pf", "base"),
                ("proximity", "proximity"),
                ("contact", "contact"),
                ("mode", "mode"),
                ("flags", "flags"),
            )
        ]
        level = level_of(s, stale)
        message = ("degraded " if level == ERROR else "") + str(s.get("mode", ""))
        status.append(
            t["diagnostic_msgs/msg/DiagnosticStatus"](
                level=level,
                name=f"capskin/{robot}/{board}/{name}",
                message=message + (" (joints stale)" if stale else ""),
                hardware_id=board,
                values=values,
            )
        )
    header = t["std_msgs/msg/Header"](stamp=stamp(decision["timestamp"]), frame_id=board)
    return t[DIAGNOSTIC_ARRAY](header=header, status=status)


def skin_frame(decision: Mapping[str, Any], robot: str) -> Any:
    t = types()
    board = str(decision.get("board", ""))
    sensors = [
        t["capskin_msgs/msg/SensorState"](
            name=name,
            c_pf=_f32(s.get("c")),
            base_pf=_f32(s.get("base")),
            proximity=_f32(s.get("proximity")),
            contact=bool(s.get("contact", False)),
            degraded=bool(s.get("degraded", True)),
            mode=str(s.get("mode", "")),
            flags=int(s.get("flags", 0)) & 0xFFFFFFFF,
        )
        for name, s in decision["sensors"].items()
    ]
    header = t["std_msgs/msg/Header"](stamp=stamp(decision["timestamp"]), frame_id=board)
    return t[SKIN_FRAME](
        header=header,
        robot=robot,
        board=board,
        seq=int(decision.get("seq", 0)) & 0xFFFFFFFF,
        joints_stale=bool(decision.get("joints_stale", False)),
        sensors=sensors,
    )


def ros_messages(
    decision: Mapping[str, Any], robot: str, per_sensor: bool = True
) -> Iterator[tuple[str, str, Any]]:
    """(topic, type, message) for one decision record (`per_sensor`: the Float32/Bool topics too)."""
    t = types()
    board = str(decision.get("board", ""))
    base = f"/capskin/{robot}/{board}"
    yield f"{base}/diagnostics", DIAGNOSTIC_ARRAY, diagnostics(decision, robot)
    yield f"{base}/frame", SKIN_FRAME, skin_frame(decision, robot)
    if not per_sensor:
        return
    for name, s in decision["sensors"].items():
        if s.get("contact") is None or s.get("proximity") is None:  # unknown: silence, never "false"
            continue
        yield f"{base}/{name}/proximity", FLOAT32, t[FLOAT32](data=_f32(s.get("proximity")))
        yield f"{base}/{name}/contact", BOOL, t[BOOL](data=bool(s.get("contact", False)))
