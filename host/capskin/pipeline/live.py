"""From device messages (+ joints) to per-frame decisions, identically live and in replay.

Input is the sequence of (device payload, arrival time) and joint samples in the order the
daemon handled them; that order is what the MCAP file holds, so replaying a recording through
this class gives the live decisions exactly. Per board: the hello's channel constants turn counts
into pF (`counts_to_pf`), a DeviceClock maps device time onto host time, and joints are
interpolated to the frame's time. Stale or missing joints mark every output degraded; a sensor
whose flags are not "valid and healthy" is degraded too. Never "all clear" by default.

The host's side of each board is its `BoardPolicy` (capskin.pipeline.policy, the same as CSV
replay's and the scorer's): the flags as a DeviceResult, the Fusion set-up, and the requests that
act on the device through `command(board, cls, name, **fields)` (the daemon's `BoardSession.send`;
None in replay): `recalibrate` for a channel where Fusion asks (at most once per
RECAL_MIN_INTERVAL_S per channel), and `set_motion_mode` whenever the host's motion state changes
(unknown while joints are stale), so the device holds standstill updates while the arm moves.
Every record is built by capskin.pipeline.decisions. Commands change only what the device sends
next, which is recorded, so replay still gives the live decisions.

Fusion mirrors the board: its contact debounce/hysteresis are the board's parameters in force (the
hello's, with the `[boards.params]` the session sends right after it, all or none; the hello's alone
if the board refuses them), and its sample period converts `gamma_s`/`epsilon_s`. The device's
`reference_update` frames are recorded as they came and also as a JSON link event (pF), so plotting
tools show reference changes; the MOVING flag is `device_moving` per sensor.

A simulated board's arm (`device_joints[board](t_us)`) gives the angles at the frame's own device
time; they are pushed (and recorded) before the frame, so replay sees them in the same order.

Unknown is never silence: a frame the pipeline cannot use (fewer channels than configured, ...) is
counted and answered with an "unknown" record for that board's sensors, and while a board's link is
not live or its frames stop, `tick()` sends such records every UNKNOWN_EVERY_S (mode "unknown",
`degraded: true`, c/proximity/contact null, `link` = the session state). They are recorded too, so
a recording shows when its sensors were unknown; replay passes the recorded ones on (they follow
from the link and the clock, not from any frame), except "bad frame" records, which it makes again
from the recorded frame, so replay stays equal to live.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from capskin.config import Config, SensorConfig
from capskin.isolation import Faults, safe_text
from capskin.joints.sources import JointInput
from capskin.joints.timemap import DeviceClock
from capskin.link.session import DeviceMessage, LinkEvent, chip_ids
from capskin.model import configs_from_mapping
from capskin.model.contact import ProximityDebouncer
from capskin.model.fusion import JUSTIFIED_REASONS, Fusion
from capskin.model.store import ModelStore
from capskin.outputs.base import Fanout
from capskin.pipeline.decisions import (
    FusedRecords,
    decision_record,
    device_sensors,
    unknown_sensors,
)
from capskin.pipeline.device_view import DeviceView, device_view
from capskin.pipeline.json_text import JointsJson
from capskin.pipeline.policy import (
    RECAL_MIN_INTERVAL_S,
    BoardPolicy,
    device_answer,
    device_result_of_view,
)
from capskin.protocol import (
    Hello,
    MsgType,
    Nack,
    Param,
    Recalibrate,
    ReferenceUpdate,
    RefReason,
    Sample,
    SetMotionMode,
    counts_to_pf,
    enum_name,
)
from capskin.record import schemas

__all__ = [
    "RECAL_MIN_INTERVAL_S",
    "Pipeline",
    "chip_ids",
    "device_params",
    "device_view",
    "hello_metadata",
]
log = logging.getLogger(__name__)
BAD_FRAME = "bad frame"  # `link` of the unknown record a frame the pipeline cannot use gets
UNKNOWN_EVERY_S = 0.08  # while a board is unknown its sensors get a record this often (>= 10 Hz)
Command = Callable[..., "int | None"]  # (board, cls, name, **fields) -> command seq or None (link down)
DeviceJoints = Callable[[int], Sequence[float]]  # device t_us -> angles in joints.names order


@dataclass
class _Board:
    name: str
    sensors: tuple[SensorConfig, ...]
    clock: DeviceClock = field(default_factory=DeviceClock)
    hello: Hello | None = None
    fusion: Fusion | None = None
    policy: BoardPolicy | None = None  # with joints: the host's Fusion set-up and requests to the board
    view: DeviceView | None = None
    sent_params: dict[str, int] = field(default_factory=dict)  # [boards.params], sent after each hello
    params_refused: bool = False  # the board nacked set_params: its hello's values stand
    fusion_params: dict[str, int] | None = None  # the parameters the Fusion was built with
    justified: set[int] = field(default_factory=set)  # channels with an absorb/recalibrate update pending
    prox_debounce: ProximityDebouncer | None = None  # the device-only path's (Fusion has its own)
    last_frame_s: float = -math.inf  # host arrival of the last decided frame
    last_unknown_s: float = -math.inf  # when the last "unknown" record went out
    first_t_s: float | None = None  # time of the first and the last sample decided (run length)
    last_t_s: float | None = None
    names: list[str] = field(default_factory=list)  # the sensors' names, in order
    records: FusedRecords | None = None  # a fused frame's decision record and its JSON text
    device_topic: str = ""  # schemas.DEVICE_TOPIC of this board (made once, not per frame)
    none_justified: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # see __init__


def device_params(hello: Hello, sent: Mapping[str, int] | None = None) -> dict[str, int]:
    """The board's parameters in force by name (CONTRACTS.md table): the hello's, then what was sent.

    Keys a newer firmware adds (not in `Param`) are left out: the host has no use for them.
    """
    out: dict[str, int] = {}
    for key, value in hello.params.items():
        try:
            out[Param(key).name.lower()] = int(value)
        except ValueError:
            continue
    out["period_us"] = hello.period_us
    out.update(sent or {})
    return out


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _pf_text(x: float | None) -> str:
    return "none" if x is None else f"{x:.3f}"


class Pipeline:
    """Turns device messages into decisions and sends everything (raw, joints, decisions) to the outputs."""

    def __init__(
        self,
        cfg: Config,
        out: Fanout,
        joints: JointInput | None = None,
        record_raw: bool = True,
        device_joints: dict[str, DeviceJoints] | None = None,
        command: Command | None = None,
        model_store: ModelStore | None = None,
    ):
        self.cfg, self.out, self.joints = cfg, out, joints
        self.record_raw = record_raw
        self.device_joints = dict(device_joints or {})
        self.command = command
        self.model_store = model_store or ModelStore()  # without a state file: carry-over only
        self.commands_sent: dict[str, int] = {}  # command name -> count
        self.boards = {
            b.name: _Board(
                b.name,
                b.sensors,
                DeviceClock(own_time=b.clock == "device"),
                sent_params=dict(b.params),
                names=[s.name for s in b.sensors],
                records=FusedRecords([s.name for s in b.sensors]),
                device_topic=schemas.DEVICE_TOPIC.format(board=b.name),
                none_justified=np.zeros(len(b.sensors), dtype=bool),  # shared by the frames, never written
            )
            for b in cfg.boards
        }
        self.latest: dict[str, dict[str, Any]] = {}  # sensor name -> last decision (status line)
        self.joints_stale: bool | None = None
        self.n_decisions = 0
        self.n_unknown = 0  # "unknown" records sent (link down, frames late, a frame not usable)
        self.faults = Faults("pipeline")
        self._joints_json = JointsJson(joints.names if joints is not None else ())
        self._board_joints = joints is not None and cfg.joints.source == "board"  # joints in the frames
        if joints is not None:
            joints.on_push = self._joint_pushed

    def decided_span_s(self) -> float:
        """The longest stretch of board time any board's decided samples span (simulated run length)."""
        spans = [b.last_t_s - b.first_t_s for b in self.boards.values() if b.first_t_s is not None]
        return max(spans, default=0.0)

    def _joint_pushed(self, t_s: float, angles: list[float]) -> None:
        assert self.joints is not None
        names = self.joints.names
        msg = {"timestamp": t_s, "angles_rad": dict(zip(names, angles, strict=True))}
        text = self._joints_json(t_s, angles) if self.out.wants_text else None
        self.out.send(schemas.JOINTS_TOPIC, msg, _ns(t_s), text=text)

    def on_event(self, ev: LinkEvent) -> None:
        msg: dict[str, Any] = {"timestamp": ev.arrival_ns * 1e-9, "event": ev.event, "detail": ev.detail}
        if ev.event == "gap":
            msg["lost"] = ev.lost
        self.out.send(schemas.LINK_TOPIC.format(board=ev.board), msg, ev.arrival_ns)

    def on_device(self, dm: DeviceMessage) -> dict[str, Any] | None:
        """Handle one device message; returns the decision message for a sample frame.

        What one message raises stays here: counted by kind, and its board's sensors get an
        "unknown" record (live outputs), so a bad frame never reads as clear nor stops the daemon."""
        board = self.boards.get(dm.board)
        if board is None:
            raise ValueError(f"message from unknown board {dm.board!r}")
        try:
            return self._on_device(board, dm)
        except Exception as exc:  # noqa: BLE001 - the isolation boundary of one board's messages
            self.faults.add(f"{dm.board} {type(dm.msg).__name__.lower()} not usable", safe_text(exc))
            if isinstance(dm.msg, Sample):
                self._send_unknown(board, dm.arrival_ns * 1e-9, BAD_FRAME)
            return None

    def tick(self, now_ns: int, links: Mapping[str, str]) -> int:
        """Live: an "unknown" record for each board whose link (`links[board]`, the session state) is
        not live or whose frames stopped, at most every UNKNOWN_EVERY_S; returns how many went out."""
        now_s = now_ns * 1e-9
        n = 0
        for board in self.boards.values():
            link = links.get(board.name, "closed")
            period_s = board.hello.period_us * 1e-6 if board.hello is not None else 0.0
            late_after_s = max(UNKNOWN_EVERY_S, 2.5 * period_s)
            if link == "live" and now_s - board.last_frame_s < late_after_s:
                continue
            if now_s - max(board.last_unknown_s, board.last_frame_s) < UNKNOWN_EVERY_S:
                continue
            self._send_unknown(board, now_s, "late" if link == "live" else link)
            n += 1
        return n

    def _send_unknown(self, board: _Board, now_s: float, link: str) -> None:
        sensors = unknown_sensors(board.names)
        board.last_unknown_s = now_s
        self.latest.update(sensors)
        self.n_unknown += 1
        stale = None  # the same fields as a frame's record; joints never known fresh here
        if self.joints is not None:
            stale = True if self.joints_stale is None else self.joints_stale
        msg = decision_record(now_s, sensors, board=board.name, link=link, joints_stale=stale)
        self.out.send(schemas.DECISIONS_TOPIC, msg, _ns(now_s))

    def _on_device(self, board: _Board, dm: DeviceMessage) -> dict[str, Any] | None:
        msg = dm.msg
        if isinstance(msg, Sample) and board.hello is not None:  # the frame's path first
            t_s = board.clock.update(msg.t_us, dm.arrival_ns * 1e-9)
            arm = self.device_joints.get(dm.board)
            if arm is not None and self.joints is not None:
                self._push_joints(t_s, arm(msg.t_us))
            if self.record_raw:
                self.out.send(board.device_topic, dm.payload, dm.arrival_ns)
            board.last_frame_s = dm.arrival_ns * 1e-9
            return self._on_sample(board, msg, t_s)
        if self.record_raw and isinstance(msg, Hello):
            self.out.send_kept(board.device_topic, dm.payload, dm.arrival_ns)
        elif self.record_raw:
            self.out.send(board.device_topic, dm.payload, dm.arrival_ns)
        if isinstance(msg, Hello):
            board.hello = msg
            board.view = DeviceView(msg, board.sensors)
            board.clock.reset()  # a (re)connected board: its clock may have restarted
            if board.policy is not None:
                board.policy.link_restarted()  # it may have restarted: tell it again
            board.params_refused = False  # the session sends [boards.params] again
            self._follow_params(board)
            meta = hello_metadata(msg)
            meta["host_params"] = _params_text(self._params_in_force(board))
            self.out.metadata(f"board:{dm.board}", meta)
            return None
        if isinstance(msg, ReferenceUpdate) and board.hello is not None:
            self._on_reference_update(board, msg, dm.arrival_ns)
        elif isinstance(msg, Nack) and msg.cmd == int(MsgType.SET_PARAMS) and board.sent_params:
            board.params_refused = True
            self._follow_params(board)
        return None

    def _params_in_force(self, board: _Board) -> dict[str, int]:
        assert board.hello is not None
        return device_params(board.hello, {} if board.params_refused else board.sent_params)

    def _follow_params(self, board: _Board) -> None:
        """(Re)build the board's Fusion when the parameters in force differ from the ones it has."""
        if self.joints is None or board.hello is None:
            return
        params = self._params_in_force(board)
        if board.fusion is not None and params == board.fusion_params:
            return
        if board.fusion is not None:  # only when the board's values changed: the fusion restarts
            log.warning("%s: board parameters now %s: host fusion restarts", board.name, _params_text(params))
        old, board.fusion = board.fusion, self._fusion(board, params)
        board.fusion_params = params
        names = [s.name for s in board.sensors]  # the learnt pose model: carried over, or from the state file
        self.model_store.adopt(
            board.name, board.fusion.bank, names, self.joints.names, None if old is None else old.bank
        )

    def _on_reference_update(self, board: _Board, ru: ReferenceUpdate, arrival_ns: int) -> None:
        """A JSON twin of the recorded frame on the link channel, in pF, for plotting tools."""
        assert board.hello is not None
        if ru.ch >= len(board.hello.channels):
            log.debug("%s: reference_update for channel %d the board lacks: skipped", board.name, ru.ch)
            return
        ch = board.hello.channels[ru.ch]
        name = next((s.name for s in board.sensors if s.channel == ru.ch), "")
        old_pf = _finite(counts_to_pf(ru.old, ch)) if ru.old else None  # old 0: the first reference
        new_pf = _finite(counts_to_pf(ru.new, ch))
        t_s = board.clock.peek(ru.t_us)
        detail = f"{name or f'channel {ru.ch}'}: {_pf_text(old_pf)} -> {_pf_text(new_pf)} pF"
        msg = {
            "timestamp": arrival_ns * 1e-9 if t_s is None else t_s,
            "event": "reference_update",
            "detail": detail,
            "ch": ru.ch,
            "sensor": name,
            "old_pf": old_pf,
            "new_pf": new_pf,
            "window": ru.window,
            "t_us": ru.t_us,
            "reason": None if ru.reason is None else enum_name(RefReason, ru.reason),
        }
        if ru.reason in JUSTIFIED_REASONS:
            board.justified.add(ru.ch)  # Fusion takes it as the device's justified reference (next sample)
        log.debug("%s: reference_update %s", board.name, detail)
        self.out.send(schemas.LINK_TOPIC.format(board=board.name), msg, arrival_ns)

    def _push_joints(self, t_s: float, angles: Sequence[float]) -> None:
        assert self.joints is not None
        try:
            self.joints.push(t_s, angles)
        except ValueError as exc:  # JointMessageError too: counted, the frame goes on with stale joints
            self.joints.n_bad += 1
            log.debug("device joints skipped: %s", exc)

    def _on_sample(self, board: _Board, sample: Sample, t_s: float) -> dict[str, Any]:
        if self._board_joints and sample.joints_urad is not None:
            self._push_joints(t_s, [a * 1e-6 for a in sample.joints_urad])
        assert board.view is not None
        view = board.view(sample)
        joints_stale = False
        angles = None
        if self.joints is not None:
            js = self.joints.buffer.at(t_s)
            joints_stale, angles = js.stale, js.angles_rad
        self.joints_stale = joints_stale if self.joints is not None else None
        stale = joints_stale if self.joints is not None else None
        text = None  # the record's JSON text, where it is made with the record
        if board.fusion is not None and not joints_stale and angles is not None:
            d = self._fuse(board, view, t_s, angles)
            assert board.records is not None
            msg, text = board.records(
                t_s,
                view["c_pf"],
                d,
                view["flags"],
                board=board.name,
                seq=sample.seq,
                joints_stale=stale,
                text=self.out.wants_text,
            )
            sensors = msg["sensors"]
        else:  # no joints configured, or stale: the pose model is paused, the device's answer stands
            sensors = self._decide(board, view, joints_stale)
            if board.fusion is not None:
                self._act(board, None, t_s)
            msg = decision_record(t_s, sensors, board=board.name, seq=sample.seq, joints_stale=stale)
        self.latest.update(sensors)
        if board.first_t_s is None:
            board.first_t_s = t_s
        board.last_t_s = t_s
        self.n_decisions += 1
        self.out.send(schemas.DECISIONS_TOPIC, msg, _ns(t_s), text=text)
        return msg

    def _fusion(self, board: _Board, params: Mapping[str, int]) -> Fusion:
        """Per board, on its parameters in force (BoardPolicy: debounce/hysteresis as the device's,
        gamma_s/epsilon_s at its period, settle_s its window's refill time unless [model] settle_s)."""
        assert self.joints is not None
        if board.policy is None:
            model, fusion = configs_from_mapping(self.cfg.model)
            ranges = np.array(self.cfg.joints.range_rad) if self.cfg.joints.range_rad else None
            board.policy = BoardPolicy(
                len(board.sensors),
                len(self.joints.names),
                model,
                fusion,
                window_settle="settle_s" not in self.cfg.model,
                joint_range_rad=ranges,
            )
        fused = board.policy.fusion(params)
        if board.policy.problem:
            log.error(
                "%s: host contact cannot use the board's debounce/hysteresis (%s); using debounce %d, "
                "hysteresis %.3f pF",
                board.name,
                board.policy.problem,
                board.policy.config.debounce_samples,
                board.policy.config.hysteresis_pf_used,
            )
        return fused

    def _fuse(self, board: _Board, v: dict[str, np.ndarray], t_s: float, angles: np.ndarray) -> Any:
        """Device standstill result + pose model (capskin.model.Fusion); the safe answer wins there.
        Returns Fusion's Decisions (the record is made from them with the frame's c_pf and flags)."""
        assert board.fusion is not None
        justified = board.none_justified  # the usual case: no reference_update since
        if board.justified:
            justified = np.array([s.channel in board.justified for s in board.sensors], dtype=bool)
            board.justified.clear()
        device = device_result_of_view(v, justified)  # device_result(flags, base_pf, prox, justified)
        c = v["c_pf"]
        total = sum(c.tolist())  # finite unless a value is not (or the sum overflows: then np checks)
        if not total - total == 0 and not np.isfinite(c).all():
            c = np.where(np.isfinite(c), c, np.nan)
        d = board.fusion.step(t_s, c, angles, device)
        self._act(board, d, t_s)
        return d

    def _act(self, board: _Board, d: Any, t_s: float) -> None:
        """The policy's requests to the device (None: joints stale, motion unknown), sent on its link."""
        if self.command is None or board.policy is None:
            return
        req = board.policy.requests(t_s, d, joints_known=d is not None)
        if req.motion is not None:
            if self._send(board, SetMotionMode, "set_motion_mode", mode=int(req.motion)) is not None:
                board.policy.motion_told(req.motion)
        for i in req.recalibrate:
            ch = board.sensors[i].channel
            if self._send(board, Recalibrate, "recalibrate", ch=ch) is not None:
                log.info("%s: recalibrate channel %d (%s)", board.name, ch, board.sensors[i].name)

    def _send(self, board: _Board, cls: type, name: str, **fields: Any) -> int | None:
        assert self.command is not None
        seq = self.command(board.name, cls, name, **fields)
        if seq is not None:
            self.commands_sent[name] = self.commands_sent.get(name, 0) + 1
        return seq

    def _decide(self, board: _Board, v: dict[str, np.ndarray], joints_stale: bool):
        """Device decisions with the safe reading winning: untrusted flags or stale joints -> degraded.

        While joints are stale the pose model is paused (not stepped, not learning) and the device's
        standstill reference stands, marked degraded ("paused"); without joints it is "device".
        """
        sensors = board.sensors
        if board.prox_debounce is None:
            _, fusion = configs_from_mapping(self.cfg.model)
            board.prox_debounce = ProximityDebouncer(len(sensors), fusion.prox_debounce)
        a = device_answer(v["flags"], v["c_pf"], v["base_pf"], v["prox"], board.prox_debounce)
        return device_sensors(
            board.names,
            v["c_pf"],
            v["base_pf"],
            a.proximity,
            a.contact,
            "paused" if joints_stale else "device",
            ~a.trusted | joints_stale,
            v["flags"],
        )


def _ns(t_s: float) -> int:
    """Log time in ns of a time in s; a time beyond int64 ns (a hostile 1e300) clamps, never raises."""
    return int(round(min(max(t_s, 0.0), 9.2e9) * 1e9)) if math.isfinite(t_s) else 0


def _params_text(params: Mapping[str, int]) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(params.items()))


def hello_metadata(h: Hello) -> dict[str, str]:
    """Run metadata for one board (MCAP Metadata record)."""
    return {
        "board": h.board,
        "fw_version": h.fw_version,
        "protocol_minor": str(h.minor),
        "chip": f"0x{h.chip_mfr:04X}/0x{h.chip_dev:04X}",
        "chips": " ".join(chip_ids(h)),
        "period_us": str(h.period_us),
        "params": " ".join(f"{k}={v}" for k, v in sorted(h.params.items())),
        "channels": " ".join(
            f"{c.name}:L={c.l_nh}nH,C={c.c_tank_ff}fF,fref={c.f_ref_hz}Hz,fin_sel={c.fin_sel}"
            for c in h.channels
        ),
    }
