"""The host's policy for one board, the same live, in replay and in the scorer.

What a board's flags mean to the host (`device_result` for Fusion, `device_answer` where the pose
model is not used), how the host's Fusion is set up from the board's parameters in force
(debounce/hysteresis as the device's, the sample period for gamma_s/epsilon_s, settle_s the device
window's refill time unless `[model] settle_s` is set), and what the host asks of the board
(`set_motion_mode` on every change of its motion state, unknown while the joint angles are not
known; `recalibrate` where Fusion asks, at most once per RECAL_MIN_INTERVAL_S per sensor). The
daemon's Pipeline sends these requests over the link; the OfflinePipeline applies them to the
in-process trackers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from capskin.model.config import FusionConfig, ModelConfig
from capskin.model.contact import ProximityDebouncer
from capskin.model.fusion import Decisions, DeviceResult, Fusion
from capskin.paths import import_firmware_module
from capskin.protocol.keys import Flag, MotionMode

RECAL_MIN_INTERVAL_S = 1.0  # the device recalibrates at once; a repeat waits for its answer to arrive
SETTLE_MARGIN_S = 0.5  # beyond the window's refill time before the device's reference counts again
HARDWARE_FAULTS = int(Flag.ERR_WD | Flag.ERR_AW | Flag.STALE | Flag.SATURATED)  # the sample itself is bad
UNTRUSTED = int(Flag.DEGRADED | Flag.ERR_WD | Flag.STALE | Flag.SATURATED)  # device-only path: not clear
MOVING = int(Flag.MOVING)  # the device holds standstill updates: the host told it the arm moves
BASE_VALID, CONTACT, STUCK = int(Flag.BASE_VALID), int(Flag.CONTACT), int(Flag.DEGRADED)
# device_result's bits, one row each: base valid, contact, a hardware fault, a stuck reference
RESULT_BITS = np.array([BASE_VALID, CONTACT, HARDWARE_FAULTS, STUCK], dtype=np.int64)
_RESULT_BITS = RESULT_BITS[:, None]


def device_result(
    flags: np.ndarray, base_pf: np.ndarray, prox: np.ndarray, justified: np.ndarray | None = None
) -> DeviceResult:
    """The device's standstill answer in host terms, from its flag bits (CONTRACTS.md flags table)."""
    bits = (np.asarray(flags, dtype=np.int64) & _RESULT_BITS) != 0  # (4, K): one operation per frame
    return device_result_of_rows(
        np.where(bits[0], base_pf, np.nan), np.asarray(prox, dtype=float), bits, justified
    )


def device_result_of_view(view: dict[str, np.ndarray], justified: np.ndarray | None = None) -> DeviceResult:
    """device_result(view["flags"], view["base_pf"], view["prox"], justified) from the rows the
    DeviceView made with the frame (its "device": base_pf where valid, the RESULT_BITS rows)."""
    base_pf, bits = view["device"]
    return device_result_of_rows(base_pf, view["prox"], bits, justified)


def device_result_of_rows(
    base_pf: np.ndarray, proximity: np.ndarray, bits: np.ndarray, justified: np.ndarray | None = None
) -> DeviceResult:
    """The DeviceResult of rows made already: base_pf (NaN where not BASE_VALID), proximity 0..1
    and the RESULT_BITS rows (`bits[r] = flags & RESULT_BITS[r] != 0`)."""
    result = object.__new__(DeviceResult)  # the frozen dataclass' fields without its per-field __setattr__
    result.__dict__.update(
        base_pf=base_pf,
        proximity=proximity,
        contact=bits[1],
        degraded=bits[2],
        ref_degraded=bits[3],  # stuck reference: matters only where the device is in charge
        justified=justified,
    )
    return result


@dataclass(frozen=True)
class DeviceAnswer:
    """The device's own decision, used where the pose model is not (no joints, or joints stale)."""

    proximity: np.ndarray  # 0..1, debounced (a one-conversion spike is no alarm); 1 in contact
    contact: np.ndarray
    trusted: np.ndarray  # a valid reference, no untrusted flag, finite capacitance and reference


def device_answer(
    flags: np.ndarray, c_pf: np.ndarray, base_pf: np.ndarray, prox: np.ndarray, debounce: ProximityDebouncer
) -> DeviceAnswer:
    """The device's decision with the safe reading winning: any untrusted flag, or no pF, is not
    trusted (raw/base 0 give no pF); the caller marks untrusted sensors degraded."""
    flags = np.asarray(flags, dtype=np.int64)
    trusted = ((flags & BASE_VALID) != 0) & ((flags & UNTRUSTED) == 0)
    trusted &= np.isfinite(c_pf) & np.isfinite(base_pf)
    contact = (flags & CONTACT) != 0
    proximity = np.where(contact, 1.0, debounce.update(np.asarray(prox, dtype=float)))
    return DeviceAnswer(proximity, contact, trusted)


def window_settle_s(params: Mapping[str, int], period_s: float) -> float:
    """The device window's refill time: n entries, every k-th sample (firmware `window_step`)."""
    ss = import_firmware_module("standstill")
    n = params.get("n", ss.PARAMS["n"][0])
    step = ss.window_step(params.get("window_step_us", ss.PARAMS["window_step_us"][0]), params["period_us"])
    return n * step * period_s + SETTLE_MARGIN_S


def board_fusion_config(
    fusion: FusionConfig, params: Mapping[str, int], period_s: float, window_settle: bool
) -> tuple[FusionConfig, str]:
    """The FusionConfig for a board on `params` (its parameters in force, with `period_us`), and
    why the board's debounce/hysteresis could not be used ('' when they were)."""
    if window_settle:
        fusion = dataclasses.replace(fusion, settle_s=window_settle_s(params, period_s))
    try:
        return fusion.with_device_params(params), ""
    except ValueError as exc:  # e.g. the board's hysteresis is not below the host's touch offset
        return fusion, str(exc)


@dataclass(frozen=True)
class Requests:
    """What the host asks of a board after one frame: a motion mode to send (None: nothing new)
    and the sensors (indices) to recalibrate."""

    motion: MotionMode | None
    recalibrate: tuple[int, ...]


NOTHING = Requests(None, ())  # the usual answer (frozen: one shared instance)


class BoardPolicy:
    """One board's host side: builds its Fusion and decides the requests to it."""

    def __init__(
        self,
        n_sensors: int,
        n_joints: int,
        model: ModelConfig | None,
        fusion: FusionConfig | None,
        *,
        window_settle: bool,
        joint_range_rad: Sequence[Sequence[float]] | np.ndarray | None = None,
        recal_min_interval_s: float = RECAL_MIN_INTERVAL_S,
    ) -> None:
        self.n_sensors, self.n_joints = n_sensors, n_joints
        self.model, self.fusion_cfg = model, fusion or FusionConfig()
        self.window_settle = window_settle
        self.joint_range_rad = joint_range_rad
        self.recal_min_interval_s = recal_min_interval_s
        self.motion_sent: MotionMode | None = None  # what the board was last told (None: it starts unknown)
        self._recal_sent_s = np.full(n_sensors, -np.inf)
        self.config = self.fusion_cfg  # the FusionConfig of the last Fusion built
        self.problem = ""  # why the board's debounce/hysteresis are not used ('' when they are)

    def fusion(self, params: Mapping[str, int], period_s: float | None = None, **bank_kw) -> Fusion:
        """A Fusion for the board's parameters in force (`params` with `period_us`)."""
        period_s = params["period_us"] * 1e-6 if period_s is None else period_s
        cfg, self.problem = board_fusion_config(self.fusion_cfg, params, period_s, self.window_settle)
        self.config = cfg  # the FusionConfig in use
        bank_kw.setdefault("period_s", period_s)  # gamma_s / epsilon_s in seconds
        if self.joint_range_rad is not None:
            bank_kw.setdefault("joint_range_rad", self.joint_range_rad)
        return Fusion(self.n_sensors, self.n_joints, self.model, cfg, **bank_kw)

    def link_restarted(self) -> None:
        """A new hello: the board may have restarted, it knows no motion state and no recalibration."""
        self.motion_sent = None
        self._recal_sent_s[:] = -np.inf

    def motion_request(self, mode: MotionMode) -> MotionMode | None:
        """The mode to send, or None when the board has it already (it starts in "unknown")."""
        if mode == self.motion_sent or (self.motion_sent is None and mode == MotionMode.UNKNOWN):
            return None
        return mode

    def motion_told(self, mode: MotionMode) -> None:
        self.motion_sent = mode

    def requests(self, t_s: float, d: Decisions | None, joints_known: bool) -> Requests:
        """After one frame: the motion mode (moving/still from `d`; unknown without a decision or
        known joints) and the recalibrations Fusion asks for, rate-limited per sensor (counted as
        sent: a repeat waits for the board's answer)."""
        if d is None:
            motion = self.motion_request(MotionMode.UNKNOWN)
            return NOTHING if motion is None else Requests(motion, ())
        mode = (MotionMode.MOVING if d.moving else MotionMode.STILL) if joints_known else MotionMode.UNKNOWN
        recal: list[int] = []
        for i in np.flatnonzero(d.recalibrate) if any(d.recalibrate.tolist()) else ():  # (.any(): numpy)
            if t_s - self._recal_sent_s[i] < self.recal_min_interval_s:
                continue
            self._recal_sent_s[i] = t_s
            recal.append(int(i))
        motion = self.motion_request(mode)
        return NOTHING if motion is None and not recal else Requests(motion, tuple(recal))
