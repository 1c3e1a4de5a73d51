"""From device messages (+ joints) to per-frame decisions, identically live and in replay.

Input is the sequence of (device payload, arrival time) and joint samples in the order the
daemon handled them; that order is what the MCAP file holds, so replaying a recording through
this class gives the live decisions exactly. Per board: the hello's channel constants turn counts
into pF (`counts_to_pf`), a DeviceClock maps device time onto host time, and joints are
interpolated to the frame's time. Stale or missing joints mark every output degraded; a sensor
whose flags are not "valid and healthy" is degraded too. Never "all clear" by default.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from capskin.config import Config, SensorConfig
from capskin.joints.sources import JointInput
from capskin.joints.timemap import DeviceClock
from capskin.link.session import DeviceMessage, LinkEvent
from capskin.model import configs_from_mapping
from capskin.model.fusion import DeviceResult, Fusion
from capskin.outputs.base import Fanout
from capskin.protocol import Flag, Hello, Sample, counts_to_pf
from capskin.protocol.keys import PROX_SCALE
from capskin.record import schemas

log = logging.getLogger(__name__)
UNTRUSTED = int(Flag.DEGRADED | Flag.ERR_WD | Flag.STALE | Flag.SATURATED)


@dataclass
class _Board:
    name: str
    sensors: tuple[SensorConfig, ...]
    clock: DeviceClock = field(default_factory=DeviceClock)
    hello: Hello | None = None
    fusion: Fusion | None = None


def device_view(hello: Hello, sample: Sample, sensors: Sequence[SensorConfig]) -> dict[str, np.ndarray]:
    """Per configured sensor: c_pf, base_pf (nan if none yet), prox 0..1 and flags, from one frame."""
    idx = [s.channel for s in sensors]
    if max(idx) >= len(sample.raw):
        raise ValueError(f"sample has {len(sample.raw)} channels, sensors need channel {max(idx)}")
    c = np.array([counts_to_pf(sample.raw[i], hello.channels[i]) for i in idx])
    base = np.array(
        [counts_to_pf(sample.base[i], hello.channels[i]) if sample.base[i] else np.nan for i in idx]
    )
    prox = np.array([sample.prox[i] / PROX_SCALE for i in idx])
    flags = np.array([sample.flags[i] for i in idx], dtype=np.int64)
    return {"c_pf": c, "base_pf": base, "prox": prox, "flags": flags}


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


class Pipeline:
    """Turns device messages into decisions and sends everything (raw, joints, decisions) to the outputs."""

    def __init__(self, cfg: Config, out: Fanout, joints: JointInput | None = None, record_raw: bool = True):
        self.cfg, self.out, self.joints = cfg, out, joints
        self.record_raw = record_raw
        self.boards = {b.name: _Board(b.name, b.sensors) for b in cfg.boards}
        self.latest: dict[str, dict[str, Any]] = {}  # sensor name -> last decision (status line)
        self.joints_stale: bool | None = None
        self.n_decisions = 0
        if joints is not None:
            joints.on_push = self._joint_pushed

    def _joint_pushed(self, t_s: float, angles: list[float]) -> None:
        assert self.joints is not None
        msg = {"timestamp": t_s, "angles_rad": dict(zip(self.joints.names, angles, strict=True))}
        self.out.send(schemas.JOINTS_TOPIC, msg, int(round(t_s * 1e9)))

    def on_event(self, ev: LinkEvent) -> None:
        msg: dict[str, Any] = {"timestamp": ev.arrival_ns * 1e-9, "event": ev.event, "detail": ev.detail}
        if ev.event == "gap":
            msg["lost"] = ev.lost
        self.out.send(schemas.LINK_TOPIC.format(board=ev.board), msg, ev.arrival_ns)

    def on_device(self, dm: DeviceMessage) -> dict[str, Any] | None:
        """Handle one device message; returns the decision message for a sample frame."""
        board = self.boards.get(dm.board)
        if board is None:
            raise ValueError(f"message from unknown board {dm.board!r}")
        if self.record_raw:
            self.out.send(schemas.DEVICE_TOPIC.format(board=dm.board), dm.payload, dm.arrival_ns)
        msg = dm.msg
        if isinstance(msg, Hello):
            board.hello = msg
            board.clock.reset()  # a (re)connected board: its clock may have restarted
            if self.joints is not None and board.fusion is None:
                board.fusion = self._fusion(len(board.sensors), msg)
            self.out.metadata(f"board:{dm.board}", hello_metadata(msg))
            return None
        if isinstance(msg, Sample) and board.hello is not None:
            return self._on_sample(board, msg, dm.arrival_ns)
        return None

    def _on_sample(self, board: _Board, sample: Sample, arrival_ns: int) -> dict[str, Any]:
        t_s = board.clock.update(sample.t_us, arrival_ns * 1e-9)
        if self.joints is not None and self.cfg.joints.source == "board" and sample.joints_urad is not None:
            try:
                self.joints.push_urad(t_s, sample.joints_urad)
            except ValueError as exc:
                self.joints.n_bad += 1
                log.debug("board joints skipped: %s", exc)
        assert board.hello is not None
        view = device_view(board.hello, sample, board.sensors)
        joints_stale = False
        angles = None
        if self.joints is not None:
            js = self.joints.buffer.at(t_s)
            joints_stale, angles = js.stale, js.angles_rad
        self.joints_stale = joints_stale if self.joints is not None else None
        if board.fusion is not None and not joints_stale and angles is not None:
            sensors = self._fuse(board, view, t_s, angles)
        else:  # no joints configured, or stale: the pose model is paused, the device's answer stands
            sensors = self._decide(view, board.sensors, joints_stale)
        self.latest.update(sensors)
        msg = {"timestamp": t_s, "t": t_s, "board": board.name, "seq": sample.seq, "sensors": sensors}
        if self.joints is not None:
            msg["joints_stale"] = joints_stale
        self.n_decisions += 1
        self.out.send(schemas.DECISIONS_TOPIC, msg, int(round(t_s * 1e9)))
        return msg

    def _fusion(self, k: int, hello: Hello) -> Fusion:
        """Per board; settle_s defaults to the device's window refill time, as in OfflinePipeline."""
        assert self.joints is not None
        model, fusion = configs_from_mapping(self.cfg.model)
        if "settle_s" not in self.cfg.model:
            n = hello.param("n") or 100
            fusion = dataclasses.replace(fusion, settle_s=n * hello.period_us * 1e-6 + 0.5)
        return Fusion(k, len(self.joints.names), model, fusion)

    def _fuse(self, board: _Board, v: dict[str, np.ndarray], t_s: float, angles: np.ndarray):
        """Device standstill result + pose model (capskin.model.Fusion); the safe answer wins there."""
        assert board.fusion is not None
        flags = v["flags"]
        device = DeviceResult(
            base_pf=np.where((flags & int(Flag.BASE_VALID)) != 0, v["base_pf"], np.nan),
            proximity=v["prox"],
            contact=(flags & int(Flag.CONTACT)) != 0,
            degraded=(flags & (UNTRUSTED | int(Flag.ERR_AW))) != 0,
        )
        c = np.where(np.isfinite(v["c_pf"]), v["c_pf"], np.nan)
        d = board.fusion.step(t_s, c, angles, device)
        out: dict[str, dict[str, Any]] = {}
        for i, s in enumerate(board.sensors):
            out[s.name] = {
                "c": _finite(v["c_pf"][i]),
                "base": _finite(d.base_pf[i]),
                "proximity": float(d.proximity[i]),
                "contact": bool(d.contact[i]),
                "mode": d.mode[i],
                "degraded": bool(d.degraded[i]),
                "flags": int(flags[i]),
                "disagree": bool(d.disagree[i]),
            }
        return out

    def _decide(self, v: dict[str, np.ndarray], sensors: Sequence[SensorConfig], joints_stale: bool):
        """Device decisions with the safe reading winning: untrusted flags or stale joints -> degraded.

        While joints are stale the pose model is paused (not stepped, not learning) and the device's
        standstill reference stands, marked degraded ("paused"); without joints it is "device".
        """
        out: dict[str, dict[str, Any]] = {}
        for i, s in enumerate(sensors):
            f = int(v["flags"][i])
            valid = bool(f & Flag.BASE_VALID) and not (f & UNTRUSTED)
            out[s.name] = {
                "c": _finite(v["c_pf"][i]),
                "base": _finite(v["base_pf"][i]),
                "proximity": float(v["prox"][i]),
                "contact": bool(f & Flag.CONTACT),
                "mode": "paused" if joints_stale else "device",
                "degraded": (not valid) or joints_stale,
                "flags": f,
            }
        return out


def hello_metadata(h: Hello) -> dict[str, str]:
    """Run metadata for one board (MCAP Metadata record)."""
    return {
        "board": h.board,
        "fw_version": h.fw_version,
        "protocol_minor": str(h.minor),
        "chip": f"0x{h.chip_mfr:04X}/0x{h.chip_dev:04X}",
        "period_us": str(h.period_us),
        "params": " ".join(f"{k}={v}" for k, v in sorted(h.params.items())),
        "channels": " ".join(
            f"{c.name}:L={c.l_nh}nH,C={c.c_tank_ff}fF,fref={c.f_ref_hz}Hz,fin_sel={c.fin_sel}"
            for c in h.channels
        ),
    }
