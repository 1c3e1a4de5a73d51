"""Fusion: still or moving from the joints, device standstill reference vs pose model, per-sensor output.

Which reference is in charge (`mode`):

* "still": the arm stands still and has been still for `settle_s`, and the device has a valid
  standstill reference (paper eqs. 7-9): that reference is used. A trusted pose model is a second
  opinion: the safe answer (proximity max, contact or) wins and `disagree` shows any difference.
  The second opinion is the model's reference plus an offset that follows the device's reference
  at this pose: at most `follow_pf_s` (the device's own eq. (9) updates cannot move faster, so a
  drift it tracks is followed) and at once on a reference_update the device justified
  (`DeviceResult.justified`: a tremor-free held level absorbed, or the host's recalibrate). So a
  block the device has taken in stops reading as proximity, while a reference that jumped without
  a reason (a board rebooted with a hand on the skin) is still caught. The offset is dropped when
  the arm moves: it belongs to this pose, and the pose model is in charge then.
* "moving": the arm moves, or stopped less than `settle_s` ago (the device's window still holds
  motion), or the device's reference is not fresh (it has not accepted a new reference since the
  window refilled after the stop: its freeze may hold a reference from another pose), or the
  device has no valid reference: the pose model (eq. 10) is used where it is
  trusted (enough samples, pose seen). While the arm moves the device's reference belongs to another
  pose, so its proximity/contact are not used (the device is told the arm moves; its faults still
  count). While the host reports contact at a pose the fit in charge knows, the bank's arbitration
  waits (`hold_candidate`): a hand resting on the moving link stays a contact instead of being
  adopted as the environment after gamma samples (0.5 s at 100 Hz).
* "learning": neither reference is trusted. The paper assumes the environment stays as it was for
  the first seconds of motion, so that the pose model can learn it; that is exactly the time it is in
  "learning". A learning sensor is never "all clear": proximity and contact are still computed
  against the best value available (so a large change still alarms), and `base_valid` is False.
  Contact there is a step: above the reading's own floor over `learning_floor_s`, and above the
  guess only as far as the guess stands no higher than the window's readings with no hand near
  (`learning_ceiling_pf`: a guess far high, at a pose the fit does not know, hid touches).

After a stop, where the device is not fresh and the trusted pose model sees nothing
(proximity <= recal_max_proximity), `recalibrate` asks for the device's `recalibrate` command
(OfflinePipeline applies it in process; the daemon sends it).

Contact the host decides itself (moving, learning, the pose model's second opinion) is debounced
like the device's (`debounce` samples above touch, cleared below touch - `hysteresis_pf`;
`capskin.model.contact`); where the device is in charge its debounced contact wins when it says
contact.

`degraded` marks values that must not be trusted: device faults, a sample that is not finite or
out of range, joint angles that are missing, or the device's reference DEGRADED (stuck, or
absorbing a held level) where that reference would be in charge (settled) and no trusted pose model
replaces it; while the arm moves the device holds (MOVING) and its reference is not used.
Eqs. (1)-(4) with (23)-(24) give proximity and contact on the host.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from capskin.model import fusion_kernel as compiled
from capskin.model.arena import Arena, slots
from capskin.model.bank import ModelStep, PoseModelBank, rows_step
from capskin.model.config import FusionConfig, ModelConfig
from capskin.model.contact import ContactDebouncer, ProximityDebouncer, proximity_contact
from capskin.model.frame_rows import FrameBlocks, bind_rows
from capskin.model.pose_memory import EMPTY, cell_key, recall, remember
from capskin.protocol.keys import RefReason

__all__ = ["Decisions", "DeviceResult", "Fusion", "MotionDetector", "proximity_contact"]

MODE_STILL, MODE_MOVING, MODE_LEARNING = "still", "moving", "learning"
MODE_OF_CODE = (MODE_STILL, MODE_MOVING, MODE_LEARNING)  # fusion_kernel.CODE_* -> mode
FUSION_KERNELS = ("compiled", "numpy")
MODE_CACHE = 256  # mode tuples kept per Fusion (3**K combinations; a few are ever seen)
FLOOR_RING = 128  # samples kept for the learning floor (at 10 ms: 1.28 s, more than its window)
# reference_update reasons the device justified: its new reference is the environment at this pose
JUSTIFIED_REASONS = (RefReason.ABSORB, RefReason.RECALIBRATE)


@dataclass(frozen=True)
class DeviceResult:
    """The device's standstill result for one frame, in host units (arrays of length K)."""

    base_pf: np.ndarray  # NaN where the device has no reference
    proximity: np.ndarray  # 0..1
    contact: np.ndarray
    degraded: np.ndarray  # STALE, SATURATED, ERR_WD or ERR_AW: the sample itself is not to be trusted
    ref_degraded: np.ndarray | None = None  # DEGRADED (stuck timeout): only the device's reference is
    justified: np.ndarray | None = None  # a reference_update since the last frame, JUSTIFIED_REASONS

    @property
    def trusted(self) -> np.ndarray:
        trusted = np.isfinite(self.base_pf) & ~self.degraded
        return trusted if self.ref_degraded is None else trusted & ~self.ref_degraded


@dataclass(frozen=True)
class Decisions:
    """One frame's output per sensor (arrays of length K, `mode` a tuple of strings)."""

    t_s: float
    moving: bool  # the arm moves (from the joint angles)
    base_pf: np.ndarray  # reference in use; always finite
    base_valid: np.ndarray  # the reference is trusted (False in "learning")
    proximity: np.ndarray  # eq. (4), 0..1
    contact: np.ndarray  # eq. (3)
    mode: tuple[str, ...]
    degraded: np.ndarray
    disagree: np.ndarray  # device and pose model both trusted and they differ
    recalibrate: np.ndarray  # ask the device to take its window mean as reference now
    model: ModelStep  # pose model state: arbitrating, candidate, scores, ...

    @property
    def all_clear(self) -> np.ndarray:
        """Nothing near, and the sensor is sure of it."""
        learning = np.array([m == MODE_LEARNING for m in self.mode], dtype=bool)
        return self.base_valid & ~learning & ~self.degraded & ~self.contact & (self.proximity == 0)


class MotionDetector:
    """Moving when any joint is faster than the threshold; still after `still_hold_s` below it."""

    def __init__(self, cfg: FusionConfig) -> None:
        self.cfg = cfg
        self.moving = False
        self.t_stop_s = -math.inf  # when the arm last became still
        self._last_fast_s = -math.inf
        self._prev: tuple[float, np.ndarray] | None = None

    def update(self, t_s: float, angles_rad: np.ndarray) -> bool:
        if not np.all(np.isfinite(angles_rad)) or not math.isfinite(t_s):
            return self.moving  # unknown: keep the last decision (the frame is degraded anyway)
        if self._prev is not None and t_s > self._prev[0]:
            with np.errstate(over="ignore", invalid="ignore"):  # absurd angles (1e300): inf is "fast"
                speed = np.max(np.abs(angles_rad - self._prev[1])) / (t_s - self._prev[0])
            if speed > self.cfg.motion_threshold_rad_s:
                self._last_fast_s = t_s
                self.moving = True
            elif self.moving and t_s - self._last_fast_s >= self.cfg.still_hold_s:
                self.moving = False
                self.t_stop_s = t_s
        if self._prev is None or t_s > self._prev[0]:
            self._prev = (t_s, angles_rad.copy())
        return self.moving

    def settled(self, t_s: float) -> bool:
        return not self.moving and t_s - self.t_stop_s >= self.cfg.settle_s

    def reset(self) -> None:
        """As built: not moving, no previous sample."""
        self.__init__(self.cfg)  # type: ignore[misc]


class Fusion:
    """Runs the pose model bank and combines it with the device's result, one frame per `step`.

    `fusion_kernel`: "compiled" (default) runs the per-frame logic around the bank in
    model/fusion_kernel.py (numba); "numpy" is the reference path it is tested against
    (tests/host/model/test_model_fusion_kernel.py). Both give the same Decisions. The bank's own
    `kernel` is a separate choice (`**bank_kw`).
    """

    def __init__(
        self,
        n_sensors: int,
        n_joints: int,
        model: ModelConfig | None = None,
        config: FusionConfig | None = None,
        *,
        fusion_kernel: str = "compiled",
        **bank_kw,
    ) -> None:
        if fusion_kernel not in FUSION_KERNELS:
            raise ValueError(
                f"fusion_kernel must be one of {', '.join(FUSION_KERNELS)}, got {fusion_kernel!r}"
            )
        self._built_with = (n_sensors, n_joints, model, config, fusion_kernel, bank_kw)  # for reset()
        self.config = config or FusionConfig()
        self.bank = PoseModelBank(n_sensors, n_joints, model, **bank_kw)
        self.motion = MotionDetector(self.config)
        self.n_sensors = n_sensors
        self._last_base = np.zeros(n_sensors)
        self._fresh = np.ones(n_sensors, dtype=bool)  # device reference accepted since the last stop
        self._base_at_settle = np.full(n_sensors, np.nan)
        self._was_settled = True
        self._contact = ContactDebouncer(n_sensors, self.config)  # on the reference in use
        self._m_contact = ContactDebouncer(n_sensors, self.config)  # on the pose model (second opinion)
        self._prox = ProximityDebouncer(n_sensors, self.config.prox_debounce)  # on what is reported
        self._learning = np.ones(n_sensors, dtype=bool)  # "learning" on the last frame
        self._held_run = np.zeros(n_sensors, dtype=np.int64)  # consecutive samples held out of learning
        self._offset = np.zeros(n_sensors)  # second opinion: device minus model reference accepted here
        self._justified = np.zeros(n_sensors, dtype=bool)  # a justified device update not yet applied
        self._last_t_s = math.nan
        self._knew_pose = np.zeros(n_sensors, dtype=bool)  # the fit in charge was trusted last frame
        # recent samples for the "learning" floor (see step): times and values, a ring
        self._recent_t = np.full(FLOOR_RING, -math.inf)
        self._recent_c = np.full((FLOOR_RING, n_sensors), np.nan)
        self._recent_h = np.full((FLOOR_RING, n_sensors), np.nan)  # the same, NaN where a hand was near
        self._recent_pos = 0
        # the lowest reading with no hand near at each pose cell, per sensor (see step; pose_memory.py)
        cells = self.config.learning_memory_cells if self.config.learning_memory_rad > 0 else 1
        self._mem_key = np.full((n_sensors, cells), EMPTY, dtype=np.int64)
        self._mem_val = np.full((n_sensors, cells), np.nan)
        self._compiled = fusion_kernel == "compiled"
        if self._compiled:
            self._init_compiled()

    def reset(self) -> None:
        """As built: a fresh pose model (learning), no motion, no debounce history."""
        n_sensors, n_joints, model, config, fusion_kernel, bank_kw = self._built_with
        self.__init__(n_sensors, n_joints, model, config, fusion_kernel=fusion_kernel, **bank_kw)  # type: ignore[misc]

    def _init_compiled(self) -> None:
        """The compiled path's parameters and the state it keeps outside the numpy path's attributes
        (the motion detector's, the scalars, the bank's flags), all in one arena (compiled.FUSION_FIELDS):
        the arrays both paths name become its views."""
        cfg, k, c = self.config, self.n_sensors, self._contact
        fpar = np.zeros(compiled.N_FPAR)
        fpar[compiled.P_MOTION] = cfg.motion_threshold_rad_s
        fpar[compiled.P_STILL_HOLD] = cfg.still_hold_s
        fpar[compiled.P_SETTLE] = cfg.settle_s
        fpar[compiled.P_TOUCH] = c.touch_pf
        fpar[compiled.P_CLEAR] = c.clear_pf
        fpar[compiled.P_MAX_OFFSET] = cfg.max_offset_pf
        fpar[compiled.P_FLOOR_S] = cfg.learning_floor_s
        fpar[compiled.P_CEILING] = cfg.learning_ceiling_pf
        fpar[compiled.P_FOLLOW] = cfg.follow_pf_s
        fpar[compiled.P_RECAL_MAX] = cfg.recal_max_proximity
        fpar[compiled.P_DISAGREE] = cfg.disagree_proximity
        self._fpar = fpar
        ipar = np.zeros(compiled.N_IPAR, dtype=np.int64)
        ipar[compiled.Q_GAMMA] = self.bank.config.gamma
        ipar[compiled.Q_DEBOUNCE] = c.debounce
        ipar[compiled.Q_LEARN_STILL] = self.bank.config.learn_while_still
        self._ipar = ipar
        self._motion_state = np.array([0.0, -math.inf, -math.inf, math.nan, 0.0])  # compiled.M_*
        self._prev_q = np.zeros(self.bank.n_joints)
        self._scalars = np.array([1.0, math.nan, 0.0, 0.0])  # compiled.S_*: as the numpy path starts
        self._learn = np.zeros(k, dtype=bool)  # the bank's flags, written by the kernel each frame
        self._release = np.zeros(k, dtype=bool)
        self._hold = np.zeros(k, dtype=bool)
        self._no_device = (np.full(k, np.nan), np.zeros(k), np.zeros(k, dtype=bool))  # base, prox, flags
        # the last DeviceResult whose own arrays the kernels read as they are, and those arrays: a
        # caller that passes the same DeviceResult (its rows refilled) is not checked again
        self._device_checked: tuple[DeviceResult | None, tuple[np.ndarray, ...]] = (None, ())
        self._modes: dict[bytes, tuple[str, ...]] = {}
        shapes = compiled.fusion_shapes(
            k, self.bank.n_joints, FLOOR_RING, self._prox._last.shape[0], self._mem_key.shape[1]
        )
        self._arena = arena = Arena(compiled.FUSION_FIELDS, shapes)
        owners = {"": self, "contact": self._contact, "m_contact": self._m_contact, "prox": self._prox}
        for name, (owner, attr) in _BOUND.items():
            arena.bind(owners[owner], attr, name)
        arena.views["hold_above"][:] = self.bank.config.beta_pf  # the bank's hold_above_pf
        # one call a frame where the bank is compiled too (compiled.frame), else the three
        self._one_call = self.bank._compiled
        self._buffers = (*arena.buffers[:3], *self.bank._arena.buffers)  # (neither is ever replaced)
        self._out = FrameBlocks(k, compiled.OUT_ROWS)

    def _follow(
        self,
        t_s: float,
        settled: bool,
        both: np.ndarray,
        dev_base: np.ndarray,
        model_ref: np.ndarray,
        device: DeviceResult | None,
    ) -> np.ndarray:
        """The second opinion's offset at this pose (module docstring, "still"), per sensor."""
        both = np.asarray(both, dtype=bool)
        dt = t_s - self._last_t_s if math.isfinite(t_s) and t_s > self._last_t_s else 0.0
        if math.isfinite(t_s):
            self._last_t_s = t_s
        if device is not None and device.justified is not None:
            self._justified |= np.asarray(device.justified, dtype=bool)
        if not settled:  # the arm moves or re-settles: the offset belonged to the last pose
            self._offset[:] = 0.0
            self._justified[:] = False
            return self._offset
        with np.errstate(invalid="ignore"):
            gap = np.where(both, dev_base - model_ref, self._offset)
        gap = np.where(np.isfinite(gap), gap, self._offset)
        jump = both & self._justified
        step = self.config.follow_pf_s * dt
        self._offset = np.where(jump, gap, self._offset + np.clip(gap - self._offset, -step, step))
        self._justified &= ~both
        return self._offset

    def _window(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Per sensor, over the valid samples of the last learning_floor_s: the lowest (a hand near
        repeats the value before it), and the highest with no hand near (NaN: none)."""
        recent = self._recent_t >= t_s - self.config.learning_floor_s
        if not recent.any():
            none = np.full(self.n_sensors, np.nan)
            return none, none
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: no floor
            return np.nanmin(self._recent_c[recent], axis=0), np.nanmax(self._recent_h[recent], axis=0)

    def _cell(self, q: np.ndarray) -> int:
        """This frame's pose memory cell (pose_memory.EMPTY: the memory is off, or no finite pose)."""
        width = self.config.learning_memory_rad
        if width <= 0 or q.shape != (self.bank.n_joints,):
            return EMPTY
        return cell_key(q.tolist(), width)

    def _remember(self, t_s: float, c: np.ndarray, contact: np.ndarray) -> None:
        """Keep this frame's samples for the floor, except where a hand is near (above c_max, or in
        contact: frozen there, the value before it is repeated; NaN in the ceiling's ring)."""
        if not math.isfinite(t_s):
            return
        j = self._recent_pos
        prev = self._recent_c[j - 1] if self._recent_t[j - 1] > -math.inf else np.full(self.n_sensors, np.nan)
        self._recent_c[j] = np.where(contact, prev, c)  # a held contact repeats the value before it
        self._recent_h[j] = np.where(contact, np.nan, c)  # the ceiling's: no reading while a hand is near
        self._recent_t[j] = t_s
        self._recent_pos = (j + 1) % FLOOR_RING

    def step(self, t_s: float, c_pf, angles_rad, device: DeviceResult | None = None) -> Decisions:
        """One frame: capacitance per sensor (pF), joint angles (rad), the device's result if any."""
        if self._compiled:
            return self._step_compiled(t_s, c_pf, angles_rad, device)
        return self._step_numpy(t_s, c_pf, angles_rad, device)

    def _step_compiled(self, t_s: float, c_pf, angles_rad, device: DeviceResult | None) -> Decisions:
        """`step` by the kernels in model/fusion_kernel.py (same arithmetic and decisions as numpy)."""
        k = self.n_sensors
        c = np.ascontiguousarray(c_pf, dtype=np.float64)
        q = np.ascontiguousarray(angles_rad, dtype=np.float64)
        if c.shape != (k,) or q.shape != (self.bank.n_joints,):
            return self._step_numpy(t_s, c, q, device)  # the bank raises, naming the shape
        t = float(t_s)
        if device is None:
            base_d, prox_d, no = self._no_device
            contact_d = degraded_d = stuck_d = justified_d = no
        elif device is self._device_checked[0]:
            base_d, prox_d, contact_d, degraded_d, stuck_d, justified_d = self._device_checked[1]
        else:
            arrays, as_given = _device_arrays(device, k, self._no_device[2])
            base_d, prox_d, contact_d, degraded_d, stuck_d, justified_d = arrays
            if as_given:  # (a converted field would not follow the caller's later changes)
                self._device_checked = (device, arrays)
        has_device = device is not None
        out = self._out
        j = out.take()
        if not self._one_call:
            return self._step_three_calls(
                t, c, q, has_device, (base_d, prox_d, contact_d, degraded_d, stuck_d, justified_d), j
            )
        bank = self.bank
        again = False
        while True:
            moving, pose_ok, busy, anyw, mixed, ring_pos = compiled.frame(
                t, c, q, *self._buffers, has_device, base_d, prox_d, contact_d, degraded_d, stuck_d,
                justified_d, out.f, out.i, out.b, out.c, j, *bank._frame_scalars(), again,
                self._cell(q),
            )  # fmt: skip
            if ring_pos != -2:
                break
            bank._grow_range(q)  # the pose left the fit range (before_bank has run): grow it, then again
            again = True
        ms = rows_step(out, j, pose_ok)
        bank._after_evaluate(ms, busy, anyw, mixed, ring_pos, self._learn, self._release, out.b[j])
        return self._decisions(t, moving, j, ms)

    def _step_three_calls(
        self, t: float, c: np.ndarray, q: np.ndarray, has_device: bool, dev: tuple[np.ndarray, ...], j: int
    ) -> Decisions:
        """The compiled Fusion around a bank on its numpy path: before_bank, bank.update, after_bank."""
        base_d, prox_d, contact_d, degraded_d, stuck_d, justified_d = dev
        moving, settled = compiled.before_bank(
            t, q, c, self._last_base, self._fpar, self._ipar, self._motion_state, self._prev_q,
            has_device, contact_d, prox_d, self._contact.state, self._held_run, self._knew_pose, self._learn,
            self._release, self._hold,
        )  # fmt: skip
        ms = self.bank.update(
            c,
            q,
            t,
            learn=self._learn,
            hold_above_pf=self.bank.config.beta_pf,
            release=self._release,
            hold_candidate=self._hold,
        )
        above = ms.above if ms.above is not None else self._no_device[2]
        out = self._out
        compiled.after_bank(
            t, settled, c, has_device, base_d, prox_d, contact_d, degraded_d, stuck_d, justified_d,
            ms.ref_pf, ms.valid, ms.ready, ms.seen, ms.n_fit, above, self._fpar, self._ipar,
            self._scalars, self._knew_pose, self._held_run, self._fresh, self._base_at_settle,
            self._last_base, self._learning, self._offset, self._justified, self._recent_t,
            self._recent_c, self._recent_h, self._cell(q), self._mem_key, self._mem_val, self._contact.run,
            self._contact.state, self._m_contact.run,
            self._m_contact.state, self._prox._last, out.f[j, compiled.OUT_F0 :],
            out.b[j, compiled.OUT_B0 :], out.c[j, compiled.OUT_MODE],
        )  # fmt: skip
        return self._decisions(t, moving, j, ms)

    def _decisions(self, t: float, moving: bool, j: int, ms: ModelStep) -> Decisions:
        """Frame j's Decisions: rows of the output blocks (compiled.OUT_*), read when asked."""
        d = object.__new__(RowsDecisions)  # the frozen dataclass' fields without its per-field __setattr__
        d.__dict__.update(_blocks=self._out.blocks, _j=j, _modes=self._modes, t_s=t, moving=moving, model=ms)
        return d

    def _step_numpy(self, t_s: float, c_pf, angles_rad, device: DeviceResult | None) -> Decisions:
        cfg, k = self.config, self.n_sensors
        c = np.asarray(c_pf, dtype=np.float64)
        q = np.asarray(angles_rad, dtype=np.float64)
        moving = self.motion.update(float(t_s), q) if q.shape == (self.bank.n_joints,) else self.motion.moving
        settled = self.motion.settled(float(t_s))
        dev_ok = device.trusted if device is not None else np.zeros(k, dtype=bool)
        learn: bool | np.ndarray = True
        if not moving:
            learn = self.bank.config.learn_while_still
            if device is not None:  # do not learn what the device sees as an object (cf. its freeze)
                learn = learn & ~(device.contact | (device.proximity > 0))
        # While learning nothing judges a sample (no eq. 11): a sample rising more than beta above the
        # running fit, or in contact, is held out, so a hand arriving then is not learnt as the
        # environment (the paper's assumption made safe); one that stays gamma samples is the
        # environment after all (as the arbitration would adopt it, eqs. 18-22) and is learnt.
        mcfg = self.bank.config
        # ... except a contact: a hand resting on the link is never learnt as the environment, by any
        # fit. Where the fit in charge knew the pose the arbitration waits (hold_candidate below), and
        # the candidate does not take the touch in either, nor a sample above c_touch of last frame's
        # reference before the debounce reports it: a candidate that had learnt a touch was adopted
        # after it and read it into the reference (docs/scores.md, "a contact learnt by no fit")
        release = (self._held_run >= mcfg.gamma) & ~self._contact.state
        touched = np.zeros(k, dtype=bool)
        if c.shape == (k,):  # (else the bank raises, naming the shape)
            with np.errstate(invalid="ignore"):
                touched = self._knew_pose & (c > self._last_base + self._contact.touch_pf)
        learn = learn & ~self._contact.state & ~touched
        # a contact (last frame's, on the reference in use) where the fit in charge knows the pose is
        # never scored into a new environment fit; where it does not ("learning": an extrapolating
        # fit may read as contact) the arbitration goes on, or a wrong fit would hold a false contact
        ms = self.bank.update(
            c,
            q,
            t_s,
            learn=learn,
            hold_above_pf=mcfg.beta_pf,
            release=release,
            hold_candidate=self._contact.state & self._knew_pose,
        )
        self._knew_pose = ms.ok.copy()
        held = ms.above if ms.above is not None else np.zeros(k, dtype=bool)
        held = ms.valid & (held | (self._contact.state & self._learning))
        self._held_run = np.where(held, np.minimum(self._held_run + 1, mcfg.gamma), 0)
        model_ok = ms.ok
        dev_base = device.base_pf if device is not None else np.full(k, np.nan)
        if settled and not self._was_settled:  # the window has refilled since the stop
            self._base_at_settle = dev_base.copy()
            self._fresh[:] = False
        self._was_settled = settled
        with np.errstate(invalid="ignore"):
            self._fresh |= np.isfinite(dev_base) & (dev_base != self._base_at_settle)
        use_dev = dev_ok & settled & self._fresh
        use_model = ~use_dev & model_ok
        # best finite value for a learning sensor: the model's fit, the device's, the sample, the last
        fallback = np.where(ms.valid & (ms.n_fit > 0), ms.ref_pf, dev_base)
        fallback = np.where(np.isfinite(fallback), fallback, np.where(ms.valid, c, self._last_base))
        base = np.where(use_dev, dev_base, np.where(use_model, ms.ref_pf, fallback))
        base = np.where(np.isfinite(base), base, self._last_base)
        self._last_base = base
        c_eval = np.where(ms.valid, c, base)
        judge = base
        learning = ~use_dev & ~use_model
        if cfg.learning_floor_s > 0 and learning.any():
            # "learning": the guess (a fit at a pose it does not know) can be far low, and a contact
            # against it alone is then a false alarm. A touch is a step: the reading also has to
            # stand above its own minimum over the last learning_floor_s (frozen while a contact is
            # held, so the contact lasts as long as the touch). A hover is no step: proximity is
            # judged against the guess alone (measured: the floor cost proximity recall, README)
            low, high = self._window(float(t_s))
            judge = np.where(learning, np.fmax(base, low), base)
            if cfg.learning_ceiling_pf >= 0:
                # ... but at most learning_ceiling_pf above the window's highest reading with no hand
                # near: a guess extrapolating high at a pose it does not know hid touches. A hand near
                # enters no reading, so after a window of one the guess stands again (no latch)
                with np.errstate(invalid="ignore"):
                    lowered = high + cfg.learning_ceiling_pf
                    judge = np.where(learning & (lowered < judge), lowered, judge)
        at_floor = judge  # what a hand near is judged against (the floor's ring, the memory)
        cell = self._cell(q)
        if cell != EMPTY and learning.any():
            # ... and above this pose's lowest reading with no hand near: a steep pose curve seen
            # before (by any fit) is the environment, not a touch (model/pose_memory.py)
            seen = np.array([recall(self._mem_key, self._mem_val, i, cell) for i in range(k)])
            judge = np.where(learning, np.fmax(judge, seen), judge)
        _, prox = proximity_contact(c_eval, base, cfg)
        contact = self._contact.update(c_eval, judge, ms.valid)  # eq. (3), debounced as on the device
        with np.errstate(invalid="ignore"):  # above c_max (a hand near), or contact: the floor holds
            near = contact | (c_eval > at_floor + cfg.max_offset_pf)
        self._remember(float(t_s), np.where(ms.valid, c, np.nan), near)
        if cell != EMPTY:
            for i in np.flatnonzero(ms.valid & ~near).tolist():
                remember(self._mem_key, self._mem_val, i, cell, float(c[i]))
        prox = np.where(contact, 1.0, prox)
        disagree = np.zeros(k, dtype=bool)
        both = use_dev & model_ok
        second = ms.ref_pf + self._follow(float(t_s), settled, both, dev_base, ms.ref_pf, device)
        _, m_prox = proximity_contact(c_eval, second, cfg)
        m_contact = self._m_contact.update(c_eval, second, ms.valid & model_ok)
        m_prox = np.where(m_contact, 1.0, m_prox)
        recal = np.zeros(k, dtype=bool)
        if device is not None:
            clear = model_ok & ~m_contact & (m_prox <= cfg.recal_max_proximity)
            recal = settled & ~self._fresh & ~device.degraded & clear  # also frees a stuck reference
            disagree = both & (
                (m_contact != device.contact) | (np.abs(m_prox - device.proximity) > cfg.disagree_proximity)
            )
            dev_contact = device.contact | contact  # the device's debounced answer wins, or ours on its base
            contact = np.where(use_dev, dev_contact | (both & m_contact), contact)
            prox = np.where(
                use_dev, np.maximum(np.maximum(device.proximity, prox), np.where(both, m_prox, 0)), prox
            )
        # entry debounce of the reported level (a spike is no alarm); debounced contact is 1.0 at once
        prox = np.where(contact, 1.0, self._prox.update(prox))
        mode = tuple(
            MODE_STILL if d else (MODE_MOVING if m else MODE_LEARNING)
            for d, m in zip(use_dev, use_model, strict=True)
        )
        self._learning = ~use_dev & ~use_model
        degraded = ~ms.valid  # includes frames without finite joint angles
        if device is not None:
            # The device's DEGRADED (stuck, or absorbing a held level: "unsure") is about its
            # reference, which is in charge only while the arm has settled at this pose; while moving
            # (or re-settling) that reference belongs to another pose and is not used, and a pose
            # model in charge replaces it. Elsewhere the mode already says "learning".
            stuck = device.ref_degraded if device.ref_degraded is not None else np.zeros(k, dtype=bool)
            degraded = degraded | device.degraded | (stuck & settled & ~use_model)
        return Decisions(
            t_s=float(t_s),
            moving=moving,
            base_pf=base,
            base_valid=use_dev | use_model,
            proximity=prox,
            contact=contact,
            mode=mode,
            degraded=np.asarray(degraded, dtype=bool),
            disagree=disagree,
            recalibrate=recal,
            model=ms,
        )


# Fusion's rows of the output blocks (compiled.OUT_*)
_F_BASE, _F_PROX = compiled.OUT_F0 + compiled.F_BASE, compiled.OUT_F0 + compiled.F_PROX
_B_BASE_VALID, _B_CONTACT = compiled.OUT_B0 + compiled.B_BASE_VALID, compiled.OUT_B0 + compiled.B_CONTACT
_B_DEGRADED, _B_DISAGREE = compiled.OUT_B0 + compiled.B_DEGRADED, compiled.OUT_B0 + compiled.B_DISAGREE
_B_RECAL = compiled.OUT_B0 + compiled.B_RECAL
_C_MODE = compiled.OUT_MODE


class _ModeRow:
    """RowsDecisions.mode: the tuple of frame `_j`'s mode codes (its int8 row), one tuple per
    combination kept in the Fusion's cache `_modes`; made at the first read."""

    def __get__(self, d: object, owner: type | None = None) -> object:
        if d is None:
            return self
        dd = d.__dict__
        codes = dd["_blocks"][3][dd["_j"], _C_MODE]
        modes = dd["_modes"]
        mode = modes.get(key := codes.tobytes())
        if mode is None:
            if len(modes) >= MODE_CACHE:
                modes.clear()
            mode = modes[key] = tuple(MODE_OF_CODE[m] for m in codes.tolist())
        dd["mode"] = mode
        return mode


class RowsDecisions(Decisions):
    """The compiled path's Decisions: frame `_j`'s rows of Fusion's output blocks (frame_rows), each
    field's view taken when first read (a replay writes them from the blocks: `decision_columns`)."""

    mode = _ModeRow()


_DECISION_ROWS = {  # Decisions field -> (block: f, i, b, c; row)
    "base_pf": (0, _F_BASE),
    "proximity": (0, _F_PROX),
    "base_valid": (2, _B_BASE_VALID),
    "contact": (2, _B_CONTACT),
    "degraded": (2, _B_DEGRADED),
    "disagree": (2, _B_DISAGREE),
    "recalibrate": (2, _B_RECAL),
}
bind_rows(RowsDecisions, _DECISION_ROWS)


def decision_columns(ds: list[Decisions]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Of n Decisions of one Fusion's compiled path (RowsDecisions), the (n, K) blocks taken at
    once instead of a view per field and frame: base_pf and proximity (float), contact, degraded
    and disagree (bool, (n, 3, K)), the mode codes (int8; MODE_OF_CODE names them). None if one is
    not a RowsDecisions."""
    parts: list[tuple[tuple[np.ndarray, ...], int, int]] = []
    blocks: tuple[np.ndarray, ...] | None = None
    j0 = end = 0
    for d in ds:
        if type(d) is not RowsDecisions:
            return None
        dd = d.__dict__
        if dd["_blocks"] is blocks and dd["_j"] == end:
            end += 1
            continue
        if blocks is not None:
            parts.append((blocks, j0, end))
        blocks, j0 = dd["_blocks"], dd["_j"]
        end = j0 + 1
    if blocks is None:
        return None
    parts.append((blocks, j0, end))
    f = np.concatenate([b[0][a:e][:, [_F_BASE, _F_PROX]] for b, a, e in parts])
    flags = np.concatenate([b[2][a:e][:, [_B_CONTACT, _B_DEGRADED, _B_DISAGREE]] for b, a, e in parts])
    codes = np.concatenate([b[3][a:e, _C_MODE] for b, a, e in parts])
    return f[:, 0], f[:, 1], flags, codes


# arena field (compiled.FUSION_FIELDS): (owner: Fusion "", its debouncers, attribute); hold_above
# is the arena's own
_BOUND = {
    "fpar": ("", "_fpar"),
    "motion": ("", "_motion_state"),
    "prev_q": ("", "_prev_q"),
    "scalars": ("", "_scalars"),
    "last_base": ("", "_last_base"),
    "base_at_settle": ("", "_base_at_settle"),
    "offset": ("", "_offset"),
    "recent_t": ("", "_recent_t"),
    "recent_c": ("", "_recent_c"),
    "recent_h": ("", "_recent_h"),
    "mem_val": ("", "_mem_val"),
    "mem_key": ("", "_mem_key"),
    "prox_last": ("prox", "_last"),
    "ipar": ("", "_ipar"),
    "held_run": ("", "_held_run"),
    "c_run": ("contact", "run"),
    "m_run": ("m_contact", "run"),
    "knew_pose": ("", "_knew_pose"),
    "learn": ("", "_learn"),
    "release": ("", "_release"),
    "hold": ("", "_hold"),
    "fresh": ("", "_fresh"),
    "learning": ("", "_learning"),
    "justified": ("", "_justified"),
    "c_state": ("contact", "state"),
    "m_state": ("m_contact", "state"),
}
# the numpy path assigns whole arrays to some of these: they copy into the arena's storage
slots(Fusion, tuple(attr for owner, attr in _BOUND.values() if owner == ""))


_F8, _B1 = np.dtype(np.float64), np.dtype(np.bool_)


def _device_arrays(device: DeviceResult, k: int, no: np.ndarray) -> tuple[tuple[np.ndarray, ...], bool]:
    """The device's fields as the kernels read them: (k,) float64 base and proximity, bool contact,
    degraded, ref_degraded and justified (`no`, all False, for those None), and whether they are
    the device's own arrays. Arrays of these dtypes and shape are passed as they are (one check of
    all six: the usual case, rows of the device's blocks); numba's dispatch takes any memory
    layout. Anything else through `_sensor_array`."""
    base, prox, contact, degraded = device.base_pf, device.proximity, device.contact, device.degraded
    stuck = no if device.ref_degraded is None else device.ref_degraded
    justified = no if device.justified is None else device.justified
    arrays = (base, prox, contact, degraded, stuck, justified)
    try:
        if (
            base.dtype is _F8
            and prox.dtype is _F8
            and contact.dtype is degraded.dtype is stuck.dtype is justified.dtype is _B1
            and base.shape == prox.shape == contact.shape == degraded.shape == stuck.shape == (k,)
            and justified.shape == (k,)
            and type(base) is type(prox) is type(contact) is type(degraded) is np.ndarray
            and type(stuck) is type(justified) is np.ndarray
        ):
            return arrays, True
    except AttributeError:  # (a list or a scalar)
        pass
    dtypes = (np.float64, np.float64, np.bool_, np.bool_, np.bool_, np.bool_)
    return tuple(_sensor_array(a, k, dt) for a, dt in zip(arrays, dtypes, strict=True)), False


def _sensor_array(value: object, k: int, dtype: type) -> np.ndarray:
    """A device field as the kernels read it: a contiguous (k,) array of `dtype` (as given if it is one)."""
    if (
        isinstance(value, np.ndarray)
        and value.dtype == dtype
        and value.shape == (k,)
        and value.flags.c_contiguous
    ):
        return value
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=dtype), (k,)))
