"""Replay: recorded device payloads and joints through the live Pipeline; CSV through OfflinePipeline.

A recording carries its configuration (metadata `run.config_toml`), so `capskin replay run.mcap`
needs no other file; `--config` overrides it (e.g. other model thresholds).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from capskin.config import Config, default_config, loads_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage, LinkEvent
from capskin.model.fusion import Decisions
from capskin.model.store import MODEL_STATE_METADATA
from capskin.outputs.base import Fanout, RecorderSink
from capskin.outputs.progress import ProgressBar
from capskin.pipeline.decisions import FusedRecords, decision_record, fused_sensors
from capskin.pipeline.live import BAD_FRAME, Pipeline
from capskin.protocol import ProtocolError, decode
from capskin.record import schemas
from capskin.record.csv_reader import CsvError, CsvHeader, CsvRow, read_csv, read_header, sample_period_s
from capskin.record.mcap_reader import Recording, RecordingError, iter_recording
from capskin.record.mcap_writer import Recorder

log = logging.getLogger(__name__)
# Hands one decision to the caller (stdout in the CLI); False = its reader is gone, stop.
Emit = Callable[[dict[str, Any]], bool]
# The same as JSON text (pipeline.decisions.FusedRecords.text: CSV and bag replay write it from the
# arrays), one or more records joined by newlines (replay_rows hands over LINES_PER_WRITE at once)
EmitLine = Callable[[str], bool]
LINES_PER_WRITE = 256  # rows made into text together (FusedRecords.block_text) and written at once


class _Collect:
    """A sink that hands decision messages to the caller; `ended` once the caller wants no more."""

    def __init__(self, emit: Emit | None) -> None:
        self.emit = emit
        self.ended = False

    def send(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int) -> None:
        if topic == schemas.DECISIONS_TOPIC and self.emit is not None and not self.ended:
            self.ended = self.emit(msg) is False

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
    collect = _Collect(emit)
    out = Fanout([collect])
    if record:
        out.add(RecorderSink(Recorder(record)))
    joints = JointInput(cfg.joints.names, cfg.joints.max_age_s) if cfg.joints.source != "none" else None
    pipe = Pipeline(cfg, out, joints, record_raw=bool(record))
    rec = Recording(path)
    bar = (
        ProgressBar(os.path.getsize(path), f"replay {os.path.basename(path)}", "bytes") if progress else None
    )
    n_bad = n_device = 0
    try:
        for i, m in enumerate(iter_recording(path, rec)):
            if m.topic.endswith("/device") and m.topic.startswith("/capskin/"):
                n_device += 1
                board = m.topic.split("/")[2]
                try:
                    msg = decode(m.data)
                except ProtocolError as exc:
                    n_bad += 1
                    log.warning("%s: message %d on %s skipped: %s", path, i, m.topic, exc)
                    continue
                pipe.on_device(DeviceMessage(board, m.data, msg, m.log_time_ns))
            elif m.topic == schemas.DECISIONS_TOPIC:
                j = m.json()  # the live run's own: only its "unknown" records are not made again here
                if "link" in j and j["link"] != BAD_FRAME:
                    out.send(schemas.DECISIONS_TOPIC, j, m.log_time_ns)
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
            if collect.ended:
                break
            if bar is not None and i % 256 == 0:
                bar.update(rec.bytes_read)
    finally:
        if bar is not None:
            bar.close(finished=not collect.ended)
        out.close()
    if n_device == 0:  # e.g. another tool's MCAP with --config: 0 decisions is not a result
        topics = sorted({ch.topic for ch in rec.channels.values()})
        shown = ", ".join(topics[:5]) + (", ..." if len(topics) > 5 else "") if topics else "none"
        raise RecordingError(
            f"{path}: no capskin device frames (/capskin/<board>/device) in this recording; topics: {shown}"
        )
    restored = sorted(
        k.removeprefix(MODEL_STATE_METADATA) for k in rec.metadata if k.startswith(MODEL_STATE_METADATA)
    )
    if restored:
        log.warning(
            "%s: the live run restored the pose model of %s from a state file; replay starts it fresh, "
            "so its first decisions may differ",
            path,
            ", ".join(restored),
        )
    problem = f"truncated at byte {rec.truncated_at}: {rec.problem}" if rec.truncated else ""
    return pipe.n_decisions, problem


@dataclass(frozen=True)
class CsvPlan:
    """How a CSV file is replayed: the configuration, the file's own sample period, and what was
    decided for the user (said on stderr)."""

    cfg: Config
    period_s: float
    notes: tuple[str, ...]


def plan_csv(path: str, cfg: Config | None) -> CsvPlan:
    """Without a config, sensors and joints from the header; with one, every configured column
    must be there (CsvError naming the missing ones). Either way time follows the file's period."""
    header = read_header(path)
    period_s = sample_period_s(path)
    period_text = f"{period_s * 1e3:g} ms"
    if cfg is None:
        if not header.cap_names:
            raise CsvError(path, 1, "header has no cap_<name> column: nothing to replay")
        if not header.joint_names:
            raise CsvError(path, 1, "header has no joint_<name> column: CSV replay needs the joint angles")
        cfg = _config_from_header(header, period_s)
        note = (
            f"{path}: no --config: sensors {', '.join(header.cap_names)} and joints "
            f"{', '.join(header.joint_names) or '(none)'} from the header, sample period {period_text} "
            "from the timestamps"
        )
        return CsvPlan(cfg, period_s, (note,))
    missing = [f"cap_{n}" for n in cfg.sensor_names() if n not in header.cap_names]
    missing += [f"joint_{n}" for n in cfg.joints.names if n not in header.joint_names]
    if missing:
        have = [f"cap_{n}" for n in header.cap_names] + [f"joint_{n}" for n in header.joint_names]
        raise CsvError(
            path,
            1,
            f"no column {', '.join(missing)} for the sensors and joints of {cfg.source} "
            f"(the file has {', '.join(have) or 'no cap_/joint_ columns'})",
        )
    notes = []
    cfg_period_us = cfg.boards[0].params.get("period_us") if cfg.boards else None
    if cfg_period_us is not None and abs(cfg_period_us * 1e-6 - period_s) > 0.01 * period_s:
        notes.append(
            f"{path}: samples are {period_text} apart, {cfg.source} says period_us = {cfg_period_us}: "
            "time-based parameters follow the file"
        )
    return CsvPlan(cfg, period_s, tuple(notes))


def _config_from_header(header: CsvHeader, period_s: float) -> Config:
    """The built-in board with one sensor per cap_ column (channels 0..) and the file's joints."""
    base = default_config("CSV header")
    board = base.boards[0]
    template = board.sensors[0]
    sensors = tuple(dataclasses.replace(template, name=n, channel=c) for c, n in enumerate(header.cap_names))
    params = dict(board.params, period_us=int(round(period_s * 1e6)))
    chips = max(1, -(-len(sensors) // 4))
    board = dataclasses.replace(board, sensors=sensors, params=params, chips=chips)
    joints = dataclasses.replace(base.joints, source="file", names=tuple(header.joint_names), range_rad=())
    return dataclasses.replace(base, boards=(board,), joints=joints)


def replay_csv_file(
    path: str,
    plan: CsvPlan,
    emit: Emit | None,
    stop_on_error: bool,
    progress: bool,
    on_bad_row: Callable[[CsvError], None] | None = None,
    emit_line: EmitLine | None = None,
) -> int:
    """CSV capacitances (+ joints) through OfflinePipeline; returns the number of malformed rows.
    Decisions go to `emit_line` as JSON text if given, else to `emit` as dicts.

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

    if not plan.cfg.joints.names:
        raise ValueError(
            f"{path}: no joint_<name> column (and no joints.names in the config): CSV replay needs "
            "the joint angles of the pose model"
        )
    bar = ProgressBar(_count_lines(path), f"replay {os.path.basename(path)}", "lines") if progress else None
    rows = read_csv(path, stop_on_error=stop_on_error, on_error=report)
    replay_rows(rows, plan.cfg, plan.period_s, emit, bar, emit_line)
    return len(errors)


def replay_rows(
    rows: Iterable[CsvRow],
    cfg: Config,
    period_s: float,
    emit: Emit | None,
    bar: ProgressBar | None = None,
    emit_line: EmitLine | None = None,
) -> int:
    """Rows (t, pF per sensor, rad per joint: a CSV or a ROS bag) through OfflinePipeline; returns
    the rows replayed. `period_s` is the input's real sample period (gamma_s, epsilon_s, settle_s,
    the window step follow it). Each decision goes to `emit_line` as JSON text if given (written
    from the arrays), else to `emit` as a dict."""
    from capskin.model import configs_from_mapping
    from capskin.pipeline.offline import OfflinePipeline
    from capskin.protocol import ChannelConfig

    sensors = [s for b in cfg.boards for s in b.sensors]
    channels = [ChannelConfig(s.name, s.l_nh, s.c_tank_ff, s.f_ref_hz, s.fin_sel) for s in sensors]
    params = dict(cfg.boards[0].params) if cfg.boards else {}
    params.pop("period_us", None)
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
    names = [s.name for s in sensors]
    joint_names = list(cfg.joints.names)
    nan = math.nan
    lines = _LineBlock(FusedRecords(names), emit_line) if emit_line is not None else None
    ended = False
    n_rows = 0
    try:
        for row in rows:
            cap, joints = row.cap_pf, row.joints_rad
            c_pf = [cap.get(n, nan) for n in names]
            angles = [joints.get(n, nan) for n in joint_names]
            d = pipeline.step(row.t_s, c_pf, angles)
            n_rows += 1
            if lines is not None:
                ended = not lines.add(row.t_s, c_pf, d)
            elif emit is not None:
                ended = emit(decision_record(row.t_s, fused_sensors(names, c_pf, d))) is False
            if ended:
                break
            if bar is not None and row.line % 256 == 0:
                bar.update(row.line)
    finally:
        if lines is not None:  # also the rows before a malformed one that stops the replay
            ended = not lines.flush() or ended
        if bar is not None:
            bar.close(finished=not ended)
    return n_rows


class _LineBlock:
    """Decided rows not written yet: LINES_PER_WRITE of them become text together
    (FusedRecords.block_text) and go out in one write."""

    def __init__(self, records: FusedRecords, emit_line: EmitLine) -> None:
        self.records, self.emit_line = records, emit_line
        self.t_s: list[float] = []
        self.c_pf: list[list[float]] = []
        self.decisions: list[Decisions] = []

    def add(self, t_s: float, c_pf: list[float], d: Decisions) -> bool:
        """False once the reader is gone."""
        self.t_s.append(t_s)
        self.c_pf.append(c_pf)
        self.decisions.append(d)
        return len(self.decisions) < LINES_PER_WRITE or self.flush()

    def flush(self) -> bool:
        if not self.decisions:
            return True
        text = self.records.block_text(self.t_s, self.c_pf, self.decisions)
        self.t_s, self.c_pf, self.decisions = [], [], []
        return self.emit_line(text) is not False


def replay_bag_file(
    path: str, cfg: Config, emit: Emit | None, emit_line: EmitLine | None = None
) -> tuple[int, dict[str, int]]:
    """A ROS 1 / ROS 2 bag mapped by `[bag]`; returns (rows replayed, skipped messages by reason)."""
    from capskin.joints.buffer import JointBuffer
    from capskin.record.bag_reader import BagRows

    if not cfg.joints.names:
        raise ValueError(
            f"{cfg.source}: joints.names is empty: bag replay needs the joints of the pose model"
        )
    bag = BagRows(path, cfg, JointBuffer)
    n = replay_rows(bag.rows(), cfg, bag.period_s(), emit, emit_line=emit_line)
    return n, dict(bag.bad)


def _count_lines(path: str) -> int:
    with open(path, "rb") as fh:
        return sum(1 for _ in fh)
