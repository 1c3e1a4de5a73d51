"""Replay: recorded device payloads and joints through the live Pipeline; CSV through OfflinePipeline.

A recording carries its configuration (metadata `run.config_toml`), so `capskin replay run.mcap`
needs no other file; `--config` overrides it (e.g. other model thresholds).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Iterable
from typing import Any

from capskin.config import Config, loads_config
from capskin.joints.sources import JointInput
from capskin.link.pipeline import Pipeline
from capskin.link.session import DeviceMessage, LinkEvent
from capskin.outputs.base import Fanout, RecorderSink
from capskin.outputs.status import ProgressLine
from capskin.protocol import ProtocolError, decode
from capskin.record import schemas
from capskin.record.csv_reader import CsvError, CsvRow, read_csv
from capskin.record.mcap_reader import Recording, iter_recording
from capskin.record.mcap_writer import Recorder

log = logging.getLogger(__name__)
Emit = Callable[[dict[str, Any]], None]


class _Collect:
    """A sink that hands decision messages to the caller (stdout in the CLI)."""

    def __init__(self, emit: Emit | None) -> None:
        self.emit = emit

    def send(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> None:
        if topic == schemas.DECISIONS_TOPIC and self.emit is not None:
            self.emit(msg)

    def close(self) -> None:
        pass


def config_of_recording(path: str) -> Config:
    """The configuration the recording was made with (from its run metadata)."""
    rec = Recording(path)
    for _ in iter_recording(path, rec):
        if "run" in rec.metadata:
            break
    text = rec.metadata.get("run", {}).get("config_toml")
    if not text:
        raise ValueError(f"{path}: recording has no run.config_toml metadata; pass --config")
    return loads_config(text, f"{path} (run metadata)")


def replay_recording(
    path: str, cfg: Config | None, emit: Emit | None, record: str = "", progress: bool = False
) -> tuple[int, str]:
    """Run the recording through the Pipeline; returns (decisions made, truncation problem or '')."""
    cfg = cfg or config_of_recording(path)
    out = Fanout([_Collect(emit)])
    if record:
        out.add(RecorderSink(Recorder(record)))
    joints = JointInput(cfg.joints.names, cfg.joints.max_age_s) if cfg.joints.source != "none" else None
    pipe = Pipeline(cfg, out, joints, record_raw=bool(record))
    rec = Recording(path)
    bar = ProgressLine(os.path.getsize(path)) if progress else None
    n_bad = 0
    try:
        for i, m in enumerate(iter_recording(path, rec)):
            if m.topic.endswith("/device"):
                board = m.topic.split("/")[2]
                try:
                    msg = decode(m.data)
                except ProtocolError as exc:
                    n_bad += 1
                    log.warning("%s: message %d on %s skipped: %s", path, i, m.topic, exc)
                    continue
                pipe.on_device(DeviceMessage(board, m.data, msg, m.log_time_ns))
            elif m.topic == schemas.JOINTS_TOPIC and joints is not None and cfg.joints.source != "board":
                j = m.json()
                joints.push(j["timestamp"], j["angles_rad"])
            elif m.topic.endswith("/link") and record:
                j = m.json()
                if j["event"] == "reference_update":
                    continue  # the pipeline makes it again from the recorded device frame
                ev = LinkEvent(
                    m.topic.split("/")[2], j["event"], j.get("detail", ""), m.log_time_ns, j.get("lost", 0)
                )
                pipe.on_event(ev)
            if bar is not None and i % 256 == 0:
                bar.update(i, "messages")
    finally:
        if bar is not None:
            bar.close()
        out.close()
    problem = f"truncated at byte {rec.truncated_at}: {rec.problem}" if rec.truncated else ""
    return pipe.n_decisions, problem


def replay_csv_file(
    path: str,
    cfg: Config,
    emit: Emit | None,
    stop_on_error: bool,
    progress: bool,
    on_bad_row: Callable[[CsvError], None] | None = None,
) -> int:
    """CSV capacitances (+ joints) through OfflinePipeline; returns the number of malformed rows.

    With `stop_on_error` the first malformed row raises CsvError (naming file and line); otherwise
    each goes to `on_bad_row` (default: a warning in the log) and the replay goes on.
    """
    errors: list[CsvError] = []

    def report(err: CsvError) -> None:
        errors.append(err)
        if on_bad_row is not None:
            on_bad_row(err)
        else:
            log.warning("skipped row: %s", err)

    replay_rows(read_csv(path, stop_on_error=stop_on_error, on_error=report), path, cfg, emit, progress)
    return len(errors)


def replay_rows(rows: Iterable[CsvRow], path: str, cfg: Config, emit: Emit | None, progress: bool) -> int:
    """Rows (t, pF per sensor, rad per joint: CSV or a ROS bag) through OfflinePipeline; returns rows."""
    from capskin.model import configs_from_mapping
    from capskin.model.offline import OfflinePipeline
    from capskin.protocol import ChannelConfig

    sensors = [s for b in cfg.boards for s in b.sensors]
    if not cfg.joints.names:
        raise ValueError(
            f"{cfg.source}: joints.names is empty; CSV replay needs the joints of the pose model"
        )
    channels = [ChannelConfig(s.name, s.l_nh, s.c_tank_ff, s.f_ref_hz, s.fin_sel) for s in sensors]
    params = dict(cfg.boards[0].params) if cfg.boards else {}
    period_s = params.pop("period_us", 10000) * 1e-6
    model, fusion = configs_from_mapping(cfg.model)
    pipeline = OfflinePipeline(
        [s.name for s in sensors],
        list(cfg.joints.names),
        period_s,
        channels=channels,
        model=model,
        fusion=fusion,
        window_settle="settle_s" not in cfg.model,  # else the device's window refill time, as live
        standstill_params=params,
        joint_range_rad=[list(r) for r in cfg.joints.range_rad] or None,
    )
    bar = ProgressLine(os.path.getsize(path)) if progress and os.path.isfile(path) else None
    n_rows = 0
    try:
        for row in rows:
            c_pf = [row.cap_pf.get(s.name, math.nan) for s in sensors]
            angles = [row.joints_rad.get(n, math.nan) for n in cfg.joints.names]
            d = pipeline.step(row.t_s, c_pf, angles)
            n_rows += 1
            if emit is not None:
                emit(decisions_to_json(row.t_s, [s.name for s in sensors], c_pf, d))
            if bar is not None and row.line % 256 == 0:
                bar.update(row.line, "lines")
    finally:
        if bar is not None:
            bar.close()
    return n_rows


def replay_bag_file(path: str, cfg: Config, emit: Emit | None, progress: bool) -> tuple[int, dict[str, int]]:
    """A ROS 1 / ROS 2 bag mapped by `[bag]`; returns (rows replayed, skipped messages by reason)."""
    from capskin.record.bag_reader import BagRows

    bag = BagRows(path, cfg)
    n = replay_rows(bag.rows(), path, cfg, emit, progress)
    return n, dict(bag.bad)


def decisions_to_json(t_s: float, names: list[str], c_pf: list[float], d: Any) -> dict[str, Any]:
    """The replay JSON object for one OfflinePipeline step."""
    sensors = {}
    for i, n in enumerate(names):
        base = float(d.base_pf[i])
        sensors[n] = {
            "c": c_pf[i] if math.isfinite(c_pf[i]) else None,
            "base": base if math.isfinite(base) else None,
            "proximity": float(d.proximity[i]),
            "contact": bool(d.contact[i]),
            "mode": d.mode[i],
            "degraded": bool(d.degraded[i]),
            "disagree": bool(d.disagree[i]),
        }
    return {"t": t_s, "timestamp": t_s, "sensors": sensors}
