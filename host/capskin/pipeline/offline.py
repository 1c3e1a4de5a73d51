"""OfflinePipeline: what a board plus the host would decide, in process, from pF and joint angles.

Per channel the capacitance is turned into the chip's count with the channel's conversion
constants (`capskin.protocol.units.pf_to_counts`, CONTRACTS.md formula), the firmware's own
`standstill.py` tracker runs on that count (imported from `firmware/`, the same code as on a board),
the host sees the count back as pF (quantised as on the wire), and `Fusion` combines the device's
standstill result with the pose model. CSV and bag replay and the scorer use it.

The host's side is the daemon's (`capskin.pipeline.policy.BoardPolicy`: flags to DeviceResult,
Fusion set-up, requests); its requests reach the trackers as the daemon's commands reach a board,
after the frame that caused them, so they act from the next sample on: `set_motion_mode` on every
change of the host's motion state (unknown, i.e. not moving, while the joint angles are not
finite: the daemon then pauses the model and says "unknown"), and `recalibrate` where Fusion asks,
at most once per RECAL_MIN_INTERVAL_S per channel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from capskin.model.config import FusionConfig, ModelConfig
from capskin.model.fusion import JUSTIFIED_REASONS, Decisions
from capskin.paths import import_firmware_module
from capskin.pipeline import counts_kernel
from capskin.pipeline.device_view import channel_arrays
from capskin.pipeline.policy import RECAL_MIN_INTERVAL_S, RESULT_BITS, BoardPolicy, device_result_of_rows
from capskin.protocol.keys import TANK_DEFAULTS, MotionMode
from capskin.protocol.messages import ChannelConfig

__all__ = ["RECAL_MIN_INTERVAL_S", "OfflinePipeline"]

# Defaults of firmware/standstill.py's Channel: 18 uH, 33 pF tank, 40 MHz reference, fin_sel 2
DEFAULT_CHANNEL = TANK_DEFAULTS


class OfflinePipeline:
    """Board (pF -> count -> standstill tracker) plus host (Fusion) for K channels and L joints."""

    def __init__(
        self,
        sensor_names: Sequence[str],
        joint_names: Sequence[str],
        period_s: float = 0.01,
        *,
        channels: Sequence[ChannelConfig] | None = None,
        model: ModelConfig | None = None,
        fusion: FusionConfig | None = None,
        standstill_params: Mapping[str, int] | None = None,
        window_settle: bool | None = None,
        **bank_kw,
    ) -> None:
        """`window_settle` (default: when `fusion` is None) sets the fusion's settle_s to the device
        window's refill time (n * k samples + 0.5 s), as the daemon does unless [model] settle_s."""
        k, n_joints = len(sensor_names), len(joint_names)
        if k < 1 or n_joints < 1:
            raise ValueError(f"need >= 1 sensor and >= 1 joint, got {k} sensors and {n_joints} joints")
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        if channels is None:
            channels = [ChannelConfig(name=name, **DEFAULT_CHANNEL) for name in sensor_names]
        if len(channels) != k:
            raise ValueError(f"{len(channels)} channel constants for {k} sensors")
        self.sensor_names, self.joint_names = list(sensor_names), list(joint_names)
        self.channels = list(channels)
        self.ss = import_firmware_module("standstill")
        params = {"period_us": int(round(period_s * 1e6)), **(standstill_params or {})}  # window step k
        self.trackers = [
            self.ss.Channel(
                l_nh=ch.l_nh, c_tank_ff=ch.c_tank_ff, f_ref_hz=ch.f_ref_hz, fin_sel=ch.fin_sel, **params
            )
            for ch in self.channels
        ]
        if window_settle is None:
            window_settle = fusion is None
        # the device's window must refill after a stop before its reference counts (settle_s), and
        # the host's contact uses the board's debounce at its period: the board's parameters in force
        board_params = {**self.trackers[0].params(), "period_us": self.trackers[0].period_us}
        self.policy = BoardPolicy(k, n_joints, model, fusion, window_settle=window_settle)
        self.fusion = self.policy.fusion(board_params, period_s, **bank_kw)
        if self.policy.problem:
            raise ValueError(self.policy.problem)
        self._consts = counts_kernel.channel_table(channel_arrays(self.channels))  # (4, K) constants
        # the per-row arrays, made once: the trackers' rows (raw, base where valid, prox, flags) as
        # one flat list is written into `_state`; the device result is rows of `_dev` and `_bits`
        self._state = np.zeros((4, k), dtype=np.int64)
        self._state_flat = self._state.reshape(-1)
        self._raw = np.zeros(k, dtype=np.int64)
        self._fresh = np.zeros(k, dtype=bool)  # a conversion this period, per channel
        self._dev, self._bits = np.empty((2, k)), np.empty((len(RESULT_BITS), k), dtype=bool)
        self._no_event = np.zeros(k, dtype=bool)  # read only: no reference_update this frame
        # the same DeviceResult (its arrays are the rows above) on every row without an event:
        # Fusion checks its arrays once, not every frame
        self._device = device_result_of_rows(self._dev[0], self._dev[1], self._bits, self._no_event)
        self.commands_sent: dict[str, int] = {}  # command name -> count, as the daemon's Pipeline

    @property
    def motion_sent(self) -> MotionMode | None:
        """The last set_motion_mode applied (None: the trackers' motion state is unknown)."""
        return self.policy.motion_sent

    def step(self, t_s: float, c_pf, angles_rad) -> Decisions:
        """One sample period: every channel's tracker, then the host fusion."""
        c = np.asarray(c_pf, dtype=np.float64)
        k = len(self.trackers)
        if c.shape != (k,):
            raise ValueError(f"c_pf has shape {c.shape}, expected ({k},)")
        # a capacitance that is not finite, or not above -c_tank, is no conversion this period: the
        # count is repeated and flagged STALE; the others as the chip would count them (all at once)
        fresh, consts = self._fresh, self._consts
        if not counts_kernel.to_counts(c, consts, self._raw, fresh):
            raise ValueError("pf_to_counts: electrode + tank capacitance must be positive")
        raws, fresh_l = self._raw.tolist(), fresh.tolist()
        ss = self.ss
        stale, valid_bit = ss.STALE, ss.BASE_VALID
        rows = raws + [0] * (3 * k)  # the _state rows: raw, base where valid (else 0), prox, flags
        device = self._device
        for j, tracker in enumerate(self.trackers):
            f = rows[3 * k + j] = tracker.step(raws[j], 0 if fresh_l[j] else stale)
            if f & valid_bit and tracker.base > 0:
                rows[k + j] = int(tracker.base)
            rows[2 * k + j] = tracker.prox
            if tracker.event:  # main.py sends it as a reference_update frame and clears it
                if device is self._device:
                    justified = np.zeros(k, dtype=bool)
                    device = device_result_of_rows(self._dev[0], self._dev[1], self._bits, justified)
                device.justified[j] = tracker.event in JUSTIFIED_REASONS  # EV_* are the keys' REASON_*
                tracker.event = 0
        # to_pf, prox / PROX_SCALE and device_result's flag rows in one compiled pass
        self._state_flat[:] = rows
        seen_pf = np.empty(k)  # the frame's own: Fusion's numpy path may keep it
        counts_kernel.device_frame(
            self._state, fresh, consts, ss.PROX_SCALE, RESULT_BITS, seen_pf, self._dev, self._bits
        )
        d = self.fusion.step(t_s, seen_pf, angles_rad, device)
        self._act(t_s, d, angles_rad)
        return d

    def _act(self, t_s: float, d: Decisions, angles_rad) -> None:
        """The policy's requests (as the daemon sends them to a board), applied to the trackers."""
        if type(angles_rad) is list and len(angles_rad) == len(self.joint_names):  # a replay row's
            known = all(map(math.isfinite, angles_rad))
        else:
            q = np.asarray(angles_rad, dtype=np.float64)
            known = q.shape == (len(self.joint_names),) and bool(np.isfinite(q).all())
        req = self.policy.requests(t_s, d, joints_known=known)
        if req.motion is not None:
            for tracker in self.trackers:  # firmware/commands.py: moving only for MOVING
                tracker.set_moving(req.motion == MotionMode.MOVING)
            self.policy.motion_told(req.motion)
            self._count("set_motion_mode")
        for j in req.recalibrate:  # what the daemon's `recalibrate` command does on a board
            self.trackers[j].recalibrate()
            self._count("recalibrate")

    def _count(self, name: str) -> None:
        self.commands_sent[name] = self.commands_sent.get(name, 0) + 1
