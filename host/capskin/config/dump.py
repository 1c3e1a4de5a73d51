"""Config -> TOML text, so a recording carries the configuration the run actually used.

`capskin run` changes the loaded file (ports from `--port`, sensors and joints of a simulated
board's scenario); replay must see those, not the file on disk. `loads_config(dumps_config(c))`
gives `c` back (tested), except `source`.
"""

from __future__ import annotations

from typing import Any

from capskin.config.schema import Config


def _string(v: str) -> str:
    """A TOML basic string: quote, backslash and control characters escaped, the rest as is."""
    out = []
    for ch in v:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _table(lines: list[str], header: str, items: dict[str, Any]) -> None:
    lines.append("")
    lines.append(header)
    lines.extend(f"{k} = {_value(v)}" for k, v in items.items())


def dumps_config(cfg: Config) -> str:
    """The configuration as a TOML document that `loads_config` reads back to the same values."""
    lines = [f"# capskin configuration as run (from {cfg.source})", f"log_level = {_value(cfg.log_level)}"]
    for b in cfg.boards:
        _table(
            lines,
            "[[boards]]",
            {
                "name": b.name,
                "port": b.port,
                "baudrate": b.baudrate,
                "reconnect_s": b.reconnect_s,
                "handshake_timeout_s": b.handshake_timeout_s,
                "chips": b.chips,
                "clock": b.clock,
            },
        )
        _table(lines, "[boards.params]", dict(b.params))
        for s in b.sensors:
            _table(
                lines,
                "[[boards.sensors]]",
                {
                    "name": s.name,
                    "channel": s.channel,
                    "l_nh": s.l_nh,
                    "c_tank_ff": s.c_tank_ff,
                    "f_ref_hz": s.f_ref_hz,
                    "fin_sel": s.fin_sel,
                },
            )
    j = cfg.joints
    _table(
        lines,
        "[joints]",
        {
            "source": j.source,
            "names": list(j.names),
            "max_age_s": j.max_age_s,
            "udp_host": j.udp_host,
            "udp_port": j.udp_port,
            "file": j.file,
            **({"range_rad": [list(r) for r in j.range_rad]} if j.range_rad else {}),
        },
    )
    _table(lines, "[joints.zenoh]", {"topic": j.zenoh.topic, "type_hash": j.zenoh.type_hash})
    for m in j.mapping:
        _table(
            lines,
            f"[joints.map.{m.name}]",
            {"from": m.source, "scale": m.scale, "offset_rad": m.offset_rad},
        )
    ms = cfg.model_state
    state = {"state_file": ms.state_file, "save_interval_s": ms.save_interval_s} if ms.state_file else {}
    _table(lines, "[model]", {**cfg.model, **state})
    o = cfg.outputs
    _table(lines, "[outputs]", {"status": o.status})
    r = o.record
    _table(
        lines,
        "[outputs.record]",
        {
            "path": r.path,
            "flush_s": r.flush_s,
            "chunk_kb": r.chunk_kb,
            "rotate_mb": r.rotate_mb,
            "rotate_s": r.rotate_s,
        },
    )
    _table(
        lines,
        "[outputs.foxglove]",
        {"enabled": o.foxglove, "host": o.foxglove_host, "port": o.foxglove_port},
    )
    _table(
        lines,
        "[outputs.udp]",
        {"enabled": o.udp, "host": o.udp_host, "port": o.udp_port, "encoding": o.udp_encoding},
    )
    _table(lines, "[outputs.jsonl]", {"enabled": o.jsonl})
    z = o.zenoh
    _table(
        lines,
        "[outputs.zenoh]",
        {"enabled": z.enabled, "robot": z.robot, "ros2": z.ros2, "per_sensor": z.per_sensor},
    )
    zs = cfg.zenoh
    session: dict[str, Any] = (
        {"config_file": zs.config_file}
        if zs.config_file
        else {
            "mode": zs.mode,
            "listen": list(zs.listen),
            "connect": list(zs.connect),
            "multicast_scouting": zs.multicast_scouting,
        }
    )
    _table(lines, "[zenoh]", {**session, "layout": zs.layout, "domain": zs.domain})
    b = cfg.bag
    _table(
        lines,
        "[bag]",
        {
            "capacitance_topic": b.capacitance_topic,
            "capacitance_unit": b.capacitance_unit,
            "capacitance_scale": b.capacitance_scale,
            "joint_topic": b.joint_topic,
            "joint_kind": b.joint_kind,
            "tf_axis": list(b.tf_axis),
        },
    )
    _table(lines, "[bag.tf_frames]", dict(b.tf_frames))
    return "\n".join(lines) + "\n"
