"""PoseModelBank: the paper's pose-dependent reference with split-and-score arbitration, for K sensors.

Paper section III.B, eqs. (10)-(22), per sensor k, vectorised over all sensors:

* eq. (10): the reference is c_base = f_{k;i_s,i}(Theta_i), a ridge fit of c against the pose basis
  over the window from i_s;
* eq. (11): |c - f(Theta_i)| > beta triggers a split; eqs. (12)-(13): i_e^- = i - eps, i_e^+ = i + eps;
  the old fit f_{k;i_s,i_e^-} is frozen and a candidate f_{k;i_e^+,i} grows from i_e^+;
* eqs. (14)-(15): errors delta of both fits at each new sample; eqs. (16)-(18) score the old fit,
  (19)-(21) the candidate, (22) the draw; the first score to exceed gamma wins: old -> kept (data
  after i_e^- ignored), candidate -> adopted (i_s = i_e^+), draw -> the candidate restarts at
  i_e^{++} = i.

Choices the paper leaves open, made explicit:

* every fit is evaluated a priori: the prediction at sample i comes from the fit through i - 1, so a
  fit is never scored on a sample it has already absorbed (a one-sample candidate would otherwise
  have delta = 0 by construction);
* scoring starts once the candidate has a sample (it does not exist before i_e^+);
* a trigger needs a trusted fit (>= min_samples) at a pose it has seen. Until then the sample is
  learnt, not judged: this is the paper's assumption that the environment stays as it was while the
  arm first moves, and the step output says `ready`/`seen` False so the caller reports "learning";
* a sample that is not finite or beyond c_limit_pf, or a frame without finite joint angles, is
  neither learnt nor scored, and is reported `valid` False;
* every fit is read at the pose clipped to the box of the poses it has learnt (past its data, the
  value at the data's edge, not a degree-4 extrapolation), and a pose counts as seen only where
  its leverage n phi^T (G + ridge I)^-1 phi / P is at most `leverage_max` (inside the box but off
  the path the data took, a fit can be pF off);
* a sample more than `rise_band_pf` above the trusted fit is learnt on every `rise_every`-th frame
  only (rises slowly, drops at once, as commercial baselines track): the paper learns a hand that
  hovers below beta into the reference (the cost: a real rise below beta is taken in slowly, and
  reads as proximity meanwhile; docs/daemon.md);
* with `hold_drop`, a learning fit does not learn a sample more than hold_above_pf below its
  prediction on the first such frame, only from the second in a row (`update`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from capskin.model import kernel as compiled
from capskin.model.arena import Arena, slots
from capskin.model.basis import PoseBasis, default_masks
from capskin.model.config import ModelConfig
from capskin.model.fits import FitStats, GrowingFits, seen
from capskin.model.frame_rows import FrameBlocks, bind_rows
from capskin.model.state import StateValue, load_object_state, object_state

EVENT_NONE, EVENT_TRIGGER, EVENT_KEPT, EVENT_ADOPTED, EVENT_DRAW = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class ModelStep:
    """What the bank says about one frame, per sensor (arrays of length K)."""

    ref_pf: np.ndarray  # reference of the fit in charge (finite; meaningful only where ok)
    candidate_pf: np.ndarray  # candidate's prediction while arbitrating, else equal to ref_pf
    valid: np.ndarray  # the sample was usable
    ready: np.ndarray  # the fit in charge has >= min_samples samples
    seen: np.ndarray  # the fit in charge has seen this pose
    arbitrating: np.ndarray  # split open: old fit in charge, candidate being scored
    n_fit: np.ndarray  # samples in the fit in charge
    n_candidate: np.ndarray  # samples in the candidate (0 when not arbitrating)
    score_old: np.ndarray  # p_{k;i_s,i_e^-}, eq. (18)
    score_new: np.ndarray  # p_{k;i_e^+,i}, eq. (21)
    score_draw: np.ndarray  # p_{k,draw}, eq. (22)
    event: np.ndarray  # EVENT_* this frame
    pose_ok: bool  # the joint angles were finite
    above: np.ndarray | None = None  # learning fit, sample above its prediction + hold_above_pf

    @property
    def ok(self) -> np.ndarray:
        """The reference may be used: valid sample, trusted fit, pose seen."""
        return self.valid & self.ready & self.seen


class RowsStep(ModelStep):
    """The compiled path's ModelStep: frame j's rows of the output blocks (capskin.model.frame_rows:
    `kernel.evaluate`'s fout, iout, bout, and the event row), each view taken when first read."""


def rows_step(out: FrameBlocks, j: int, pose_ok: bool) -> RowsStep:
    """Frame j's ModelStep over the blocks `out` holds now (`kernel.evaluate` wrote its rows)."""
    step = object.__new__(RowsStep)
    step.__dict__.update(_blocks=out.blocks, _j=j, pose_ok=pose_ok)
    return step


EVENT_ROW = 0  # the int8 block's row of ModelStep.event (0: EVENT_NONE until _transitions)
STEP_BLOCK_ROWS = (2, 5, 7, 1)  # the bank's rows of each block: fout, iout, bout, event
_STEP_ROWS = {  # ModelStep field -> (block: f, i, b, c; row)
    "ref_pf": (0, compiled.F_REF),
    "candidate_pf": (0, compiled.F_CAND),
    "n_fit": (1, compiled.I_N_FIT),
    "n_candidate": (1, compiled.I_N_CAND),
    "score_old": (1, compiled.I_SCORE_OLD),
    "score_new": (1, compiled.I_SCORE_NEW),
    "score_draw": (1, compiled.I_SCORE_DRAW),
    "valid": (2, compiled.B_VALID),
    "ready": (2, compiled.B_READY),
    "seen": (2, compiled.B_SEEN),
    "arbitrating": (2, compiled.B_ARB),
    "above": (2, compiled.B_ABOVE),
    "event": (3, EVENT_ROW),
}
bind_rows(RowsStep, _STEP_ROWS)


class PoseModelBank:
    """Pose-dependent reference for K sensors on an arm with L joints; `update` once per frame.

    `kernel`: "compiled" (default) runs the per-frame path in model/kernel.py (numba) where the
    config allows (not with local cells, velocity or direction terms); "numpy" is the reference
    path it is tested against (tests/host/model/test_model_kernel.py).
    """

    def __init__(
        self,
        n_sensors: int,
        n_joints: int,
        config: ModelConfig | None = None,
        *,
        joint_masks: np.ndarray | None = None,
        sensor_links: Sequence[int] | None = None,
        joint_range_rad: np.ndarray | None = None,
        period_s: float | None = None,
        kernel: str = "compiled",
    ) -> None:
        if kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {', '.join(KERNELS)}, got {kernel!r}")
        if n_sensors < 1 or n_joints < 1:
            raise ValueError(f"need >= 1 sensor and >= 1 joint, got {n_sensors} sensors, {n_joints} joints")
        cfg = config or ModelConfig()
        if cfg.in_seconds:  # gamma_s / epsilon_s: converted with the sample period
            if period_s is None:
                raise ValueError("gamma_s/epsilon_s need the sample period: pass period_s")
            cfg = cfg.in_samples(period_s)
        self.config = cfg
        if joint_masks is None:
            masks = default_masks(n_sensors, n_joints, sensor_links)
        else:
            masks = np.asarray(joint_masks, dtype=bool)
            if masks.shape != (n_sensors, n_joints):
                raise ValueError(f"joint_masks must be ({n_sensors}, {n_joints}), got {masks.shape}")
        self.basis = PoseBasis(
            masks,
            cfg.degree,
            joint_range_rad,
            cfg.max_interaction,
            cfg.velocity_terms,
            cfg.velocity_scale_rad_s,
            cfg.coverage_bins,
            cfg.combo_bins,
            cfg.combo_cells,
            cfg.direction_terms,
            cfg.local_cell_rad,
            cfg.local_cells,
        )
        k, p, nj, nb = n_sensors, self.basis.n_terms, n_joints, cfg.coverage_bins
        self.n_sensors, self.n_joints, self.n_terms = k, nj, p
        self.n_min = cfg.min_samples or 2 * p
        ring = cfg.epsilon - 1  # samples i_e^- + 1 .. i - 1 leave the old fit at a trigger
        nc, nl, nx = self.basis.n_cells, self.basis.local_cells, nj + self.basis.n_extra
        self.fits = GrowingFits(
            self.basis.term_mask, nj, nb, cfg.ridge, ring, cfg.refresh_per_frame, nc, nl, nx
        )
        self.c0_pf = np.zeros(k)  # centring offset: the first valid sample of each sensor
        self._has_c0 = np.zeros(k, dtype=bool)
        self.split = np.zeros(k, dtype=bool)
        self.dropped = np.zeros(k, dtype=bool)  # last frame was a learning fit's drop (hold_drop)
        self.gap = np.zeros(k, dtype=np.int64)  # frames until the candidate starts (i_e^+)
        self.score_old = np.zeros(k, dtype=np.int64)
        self.score_new = np.zeros(k, dtype=np.int64)
        self.score_draw = np.zeros(k, dtype=np.int64)
        self.theta_old = np.zeros((k, p))
        self.old = _FrozenFit(
            np.zeros((k, p, p)),
            np.zeros((k, p)),
            np.zeros(k),
            np.zeros((k, nj, nb)),
            np.zeros((k, nc), np.float32),
            np.zeros((k, nl), np.float32),
            np.zeros((k, nl), np.float32),
            np.zeros((k, nl, nx), np.float32),
        )
        self.old_box = self.fits.box.copy()  # the frozen fit's box of learnt poses (GrowingFits.box)
        self.old_chol = np.zeros((k, p, p))  # the frozen fit's Cholesky factor of G + ridge I (leverage)
        self.i = 0  # index of the next frame
        self.i_s = np.zeros(k, dtype=np.int64)  # window starts, for reports and tests
        self.i_e_minus = np.full(k, -1, dtype=np.int64)
        self.i_e_plus = np.full(k, -1, dtype=np.int64)
        self.i_resume = np.full(k, -1, dtype=np.int64)  # kept fit resumed here (gap since i_e^-)
        self._prev_q: np.ndarray | None = None
        self._prev_t: float | None = None
        self.direction = np.zeros(nj)  # play-type direction state per joint (direction_terms)
        self._dir_q = np.full(nj, np.nan)  # the pose the direction state was last moved from
        # the compiled per-frame path (model/kernel.py) covers the defaults; the opt-in local cells,
        # velocity and direction terms run on the numpy path
        opt_in = self.basis.local_cells or cfg.velocity_terms or cfg.direction_terms
        self._compiled = kernel == "compiled" and not opt_in
        self._exps = np.ascontiguousarray(self.basis.exps)
        self._fpar = np.zeros(6 + 4 * nj)  # the kernels' float parameters (`_set_fpar`)
        self._set_fpar()
        self._k_true, self._k_false = np.ones(k, np.bool_), np.zeros(k, np.bool_)  # read-only flags
        self._k_zero = np.zeros(k)
        degree, bins, n_cells = cfg.degree, self.basis.bins, self.basis.n_cells
        ipar = (degree, bins, cfg.combo_bins, n_cells, cfg.min_seen, self.n_min, cfg.gamma, cfg.rise_every)
        ipar += (int(cfg.hold_drop),)
        self._ipar = np.array(ipar, dtype=np.int64)  # compiled.Q_*
        self._scalar_arrays: dict[tuple[object, str], np.ndarray] = {}
        self._arena = self._pack(nb, ring, nx)
        self._out = FrameBlocks(k, STEP_BLOCK_ROWS)  # the compiled steps' arrays
        self._split_base = np.zeros((p, p))  # `compiled.split_off_packed`'s gc less the ring's sum
        # frozen fits whose old_gd the trigger frame left for later (`_write_old_gd`): sensors, their
        # groups then, the base then, the trigger's frame; and how many to write per frame
        self._pend: tuple[np.ndarray, np.ndarray, np.ndarray, int] | None = None
        self._pend_step = 0

    def update(
        self,
        c_pf,
        angles_rad,
        t_s: float | None = None,
        learn: bool | np.ndarray = True,
        hold_above_pf: float | np.ndarray | None = None,
        release: np.ndarray | None = None,
        hold_candidate: np.ndarray | None = None,
    ) -> ModelStep:
        """Evaluate and learn one frame: capacitance per sensor (pF) and joint angles (rad).

        `learn` (all sensors or one flag per sensor) False: evaluate only, the sample is not learnt.
        `hold_above_pf` (None: the paper, learn everything): where the fit in charge is not yet
        trusted (not ready or pose not seen: no eq. (11) judges the sample), a sample more than this
        above the fit's a priori prediction is not learnt (`above` in the step): the paper assumes the
        environment unchanged while it learns, and a hand arriving then must not become the reference.
        `release` True for a sensor: such samples are still reported `above` but learnt (Fusion: a
        level that stays is the environment). With the config's `hold_drop`, a sample more than
        hold_above_pf below that prediction is not learnt either where it is the first such frame
        (a negative spike at an unseen pose would otherwise pull the fit down at once); the second
        in a row is learnt, as every drop is without it (`release` does not apply; not reported).
        `hold_candidate` True for a sensor (None: the paper): its arbitration scores nothing this
        frame (eqs. 16-22: no points for the old fit, the candidate or a draw), so the candidate
        cannot be adopted; Fusion holds it while it reports contact, so a hand resting on a moving
        link is not taken into the reference after gamma samples, and when it leaves the old fit
        (which the candidate, having learnt the hand, now misses by far) is kept.
        """
        cfg, b = self.config, self.basis
        c = np.asarray(c_pf, dtype=np.float64)
        q = np.asarray(angles_rad, dtype=np.float64)
        if c.shape != (self.n_sensors,):
            raise ValueError(f"c_pf has shape {c.shape}, expected ({self.n_sensors},)")
        if q.shape != (self.n_joints,):
            raise ValueError(f"angles_rad has shape {q.shape}, expected ({self.n_joints},)")
        if cfg.velocity_terms and t_s is None:
            raise ValueError("velocity_terms needs t_s on every update")
        if self._compiled:  # (the kernel asks for the fit range to grow first)
            return self._update_compiled(c, q, learn, hold_above_pf, release, hold_candidate)
        if compiled.leaves_fit_range(q, self._fpar):  # the fit range grows first (basis.py)
            self._rebase(b.observe(q))
        pose_ok = bool(np.all(np.isfinite(q)))
        if pose_ok:
            u, inside = b.scale(q)
            uf = b.fit_u(q)
            phi = b.features(uf, self._velocity(q, t_s), self._direction(q))
            x = np.concatenate([uf, phi[b.n_poly :]])  # the basis inputs, for the local cells' centroids
            bins = b.bin_of(u)
            cell = b.cell_of(u)
            near = b.near_cells(u)
            slot = b.local_slots(q)
        else:
            phi, inside = np.zeros(self.n_terms), np.zeros(self.n_joints, dtype=bool)
            uf = None
            x = np.zeros(self.n_joints + b.n_extra)
            bins = np.zeros(self.n_joints, dtype=np.int64)
            cell = np.zeros(self.n_sensors, dtype=np.int64)
            near = cell
            slot = np.full(self.n_sensors, -1, dtype=np.int64)
        phik = phi * self.fits.tmask
        with np.errstate(invalid="ignore"):
            valid = pose_ok & np.isfinite(c) & (np.abs(c) <= cfg.c_limit_pf)
        first = valid & ~self._has_c0
        self.c0_pf[first] = c[first]
        self._has_c0 |= first
        cc = np.where(valid, c - self.c0_pf, 0.0)
        c_safe = np.where(valid, c, self.c0_pf)

        split, fits = self.split, self.fits
        local_g = self._local(fits.lc_n, fits.lc_c, fits.lc_x, fits.theta, slot)
        # a priori, each fit at the pose clipped to the box of poses it has learnt
        phik_g = phik if uf is None else self._rows_in_box(phik, uf, phi, fits.box)
        phik_o = (
            phik if uf is None or not split.any() else self._rows_in_box(phik, uf, phi, self.old_box, split)
        )
        pred_g = self.c0_pf + fits.predict(phik_g) + local_g
        pred_o = self.c0_pf + np.einsum("kp,kp->k", phik_o, self.theta_old)
        if split.any():
            pred_o += self._local(self.old.lc_n, self.old.lc_c, self.old.lc_x, self.theta_old, slot, split)
        seen_g = seen(fits.hist, bins, b.joint_masks, inside, cfg.min_seen, fits.cells, near)
        if split.any():
            seen_o = seen(self.old.hist, bins, b.joint_masks, inside, cfg.min_seen, self.old.cells, near)
        else:
            seen_o = split
        if cfg.leverage_max > 0 and pose_ok:  # seen also by the pose's leverage in each fit (basis.py)
            n_terms = np.maximum(fits.tmask.sum(axis=1), 1.0)
            h_g = np.einsum("kp,kpq,kq->k", phik, fits.gpinv[fits.g], phik)
            seen_g = seen_g & (fits.n * h_g <= cfg.leverage_max * n_terms)
            if split.any():
                y = np.linalg.solve(self.old_chol[split], phik[split][:, :, None])[:, :, 0]
                h_o = np.zeros(self.n_sensors)
                h_o[split] = np.sum(y * y, axis=1)
                seen_o = seen_o & (self.old.n * h_o <= cfg.leverage_max * n_terms)
        ready_g = fits.n >= self.n_min
        # eq. (11): the fit in charge misses the new sample by more than beta
        trig = ~split & valid & ready_g & seen_g & (np.abs(c_safe - pred_g) > cfg.beta_pf)
        above = np.zeros(self.n_sensors, dtype=bool)
        first_drop = np.zeros(self.n_sensors, dtype=bool)
        if hold_above_pf is not None:  # learning, nothing judges the sample: do not learn a rise
            learning = ~split & valid & ~(ready_g & seen_g) & (fits.n > 0)
            with np.errstate(invalid="ignore"):
                rise = c_safe - pred_g > hold_above_pf
                fall = pred_g - c_safe > hold_above_pf
            above = learning & rise
            if cfg.hold_drop:  # nor a first drop (a spike); a second in a row is learnt (a real change)
                drop = learning & fall
                first_drop = drop & ~self.dropped
                self.dropped = drop
        # a rise above the trusted fit by more than rise_band_pf (a hand hovering below beta, which the
        # paper learns) is learnt on every rise_every-th frame only: rises slowly, drops at once
        slow = np.zeros(self.n_sensors, dtype=bool)
        if cfg.rise_band_pf > 0 and cfg.rise_every > 1 and self.i % cfg.rise_every:
            with np.errstate(invalid="ignore"):
                slow = ~split & valid & ready_g & seen_g & (c_safe - pred_g > cfg.rise_band_pf)
        # eqs. (14)-(22): score old fit, candidate, or draw
        scoring = split & (self.gap == 0) & (fits.n >= 1) & valid
        if hold_candidate is not None:  # the arbitration waits: no points for old, candidate or draw
            scoring = scoring & ~np.asarray(hold_candidate, dtype=bool)
        d_old = np.abs(pred_o - c_safe)  # |delta_{k;i_s,i_e^-}|, eq. (14)
        d_new = np.abs(pred_g - c_safe)  # |delta_{k;i_e^+,i}|, eq. (15)
        m = cfg.tie_margin_pf  # a tie within m is the old fit's point (0: the paper)
        inc_o = scoring & (d_new + m > d_old) & (cfg.beta_pf > d_old)  # eqs. (16)-(18)
        inc_n = scoring & (d_old > d_new + m) & (cfg.beta_pf > d_new)  # eqs. (19)-(21)
        inc_d = scoring & ~inc_o & ~inc_n  # eq. (22)
        self.score_old += inc_o
        self.score_new += inc_n
        self.score_draw += inc_d
        step = ModelStep(
            ref_pf=np.where(split, pred_o, pred_g),
            candidate_pf=np.where(
                split & (self.gap == 0) & (fits.n >= 1), pred_g, np.where(split, pred_o, pred_g)
            ),
            valid=valid,
            ready=np.where(split, self.old.n >= self.n_min, ready_g),
            seen=np.where(split, seen_o, seen_g),
            arbitrating=split.copy(),
            n_fit=np.where(split, self.old.n, fits.n).astype(np.int64),
            n_candidate=np.where(split & (self.gap == 0), fits.n, 0).astype(np.int64),
            score_old=self.score_old.copy(),
            score_new=self.score_new.copy(),
            score_draw=self.score_draw.copy(),
            event=np.zeros(self.n_sensors, dtype=np.int8),
            pose_ok=pose_ok,
            above=above,
        )
        self._transitions(trig, step.event)
        w = (
            valid
            & ~(self.split & (self.gap > 0))
            & np.broadcast_to(np.asarray(learn, dtype=bool), valid.shape)
            & ~(above & (False if release is None else ~np.asarray(release, dtype=bool)))
            & ~slow
            & ~first_drop
        )
        wf = w.astype(np.float64)
        w_local = wf
        if self.basis.local_cells and cfg.local_above_weight < 1.0:
            # a reading above the trusted fit by more than local_above_pf (a hand hovering below
            # beta, which the paper learns) enters its local cell with a small weight, so a cell is
            # not taken over by it while the polynomial, which spreads it over the pose range, learns it
            own = fits.lc_n[np.arange(self.n_sensors), np.maximum(slot, 0)] >= max(cfg.min_seen, 1)
            with np.errstate(invalid="ignore"):  # only where the cell itself already reads the level
                high = ready_g & seen_g & (slot >= 0) & own & (c_safe - pred_g > cfg.local_above_pf)
            w_local = np.where(high, wf * cfg.local_above_weight, wf)
        fits.add(phi, phik, bins, cell, cc, wf, slot, x, w_local, uf)
        self.i += 1
        return step

    def _update_compiled(
        self,
        c: np.ndarray,
        q: np.ndarray,
        learn: bool | np.ndarray,
        hold_above_pf: float | np.ndarray | None,
        release: np.ndarray | None,
        hold_candidate: np.ndarray | None,
    ) -> ModelStep:
        """`update` by the compiled kernels (same arithmetic and decisions as the numpy path), over
        the arena's four buffers (with the ~50 arrays themselves, numba's dispatch took ~3 us); the
        step's arrays are rows of `self._out`'s blocks."""
        c, q = np.ascontiguousarray(c), np.ascontiguousarray(q)
        out = self._out
        j = out.take()
        every, none = self._k_true, self._k_false
        hold = self._k_zero if hold_above_pf is None else self._per_sensor(hold_above_pf, np.float64)
        wait = none if hold_candidate is None else self._per_sensor(hold_candidate, np.bool_)
        learn_k = every if learn is True else self._per_sensor(learn, np.bool_)
        release_k = every if release is None else self._per_sensor(release, np.bool_)
        sf, si, sb, s32 = self._arena.buffers
        fout, iout, bout = out.f[j], out.i[j], out.b[j]
        while True:
            pose_ok, busy, anyw, mixed, ring_pos = compiled.evaluate(
                c, q, sf, si, sb, s32, hold, hold_above_pf is not None, wait, learn_k, release_k,
                fout, iout, bout, *self._frame_scalars(),
            )  # fmt: skip
            if ring_pos != -2:
                break
            self._grow_range(q)  # the pose left the fit range (nothing was touched): grow it, then again
        step = rows_step(out, j, pose_ok)
        self._after_evaluate(step, busy, anyw, mixed, ring_pos, learn_k, release_k, bout)
        return step

    def _frame_scalars(self) -> tuple[int, bool, int, int]:
        """`compiled.evaluate`'s last four arguments: the frame index, whether the groups are compact
        (then it learns the frame itself), how many there are, the ring's position."""
        fits = self.fits
        return self.i, not fits._dirty, fits._ng, fits._ring_pos

    def _grow_range(self, q: np.ndarray) -> None:
        """The fit range grows to cover pose q (`evaluate` said ring position -2)."""
        self._rebase(self.basis.observe(q))
        if compiled.leaves_fit_range(q, self._fpar):  # observe covers the pose as the kernel reads it
            b = self.basis
            raise RuntimeError(f"fit range {b.fit_lo_rad} + {b.fit_span_rad} does not cover pose {q}")

    def _after_evaluate(  # noqa: PLR0913
        self,
        step: ModelStep,
        busy: bool,
        anyw: bool,
        mixed: bool,
        ring_pos: int,
        learn_k: np.ndarray,
        release_k: np.ndarray,
        bout: np.ndarray,
    ) -> None:
        """The rest of a compiled frame after `evaluate` (its flags and rows `bout`): on the common
        frame (ring_pos >= 0, learnt by the kernel) the ring and the 1-in-16 refresh; else the
        transitions, the learning weights, regrouping, `add` and the pending frozen G."""
        fits = self.fits
        if ring_pos >= 0:  # learnt by `evaluate` already
            fits._ring_pos = ring_pos
            if fits._tick == 15:  # _refresh_some's own 1-in-16 count, without the call on the others
                fits._refresh_some(compiled=True)
            else:
                fits._tick += 1
            self.i += 1
            return
        sf, si, sb, s32 = self._arena.buffers
        if busy:  # the weights follow the transitions (a split waiting for i_e^+ does not learn)
            self._transitions(bout[compiled.B_TRIG], step.event)
            anyw, mixed = compiled.learn_weights_packed(sf, si, sb, s32, learn_k, release_k, bout)
        if anyw:  # learning changes the offsets (gs) of the groups that do not learn, and regroups
            self._write_old_gd()
        if mixed:
            fits._split_mixed(self._arena.views["w"])
        ng = fits._index() if anyw else 0
        fits._ring_pos = compiled.add_packed(sf, si, sb, s32, anyw, ng, fits._ring_pos)
        fits._refresh_some(compiled=True)
        if (
            self._pend is not None and self._pend[3] < self.i
        ):  # the trigger's old_gd, a share per frame after it
            self._write_old_gd(self._pend_step)
        self.i += 1

    def _rows_in_box(
        self,
        phik: np.ndarray,
        uf: np.ndarray,
        phi: np.ndarray,
        box: np.ndarray,
        among: np.ndarray | None = None,
    ) -> np.ndarray:
        """phi_k at the pose clipped to each sensor's box (kernel._outside / _dot_in_box): a pose
        past the data reads the fit at the data's edge, not a degree-4 extrapolation. Rows of
        sensors whose box holds the pose (on their joints), or that have learnt nothing, are phik's."""
        lo, hi = box[0], box[1]
        learnt = np.all(lo <= hi, axis=1)
        out = learnt & np.any(((uf < lo) | (uf > hi)) & self.basis.joint_masks, axis=1)
        if among is not None:
            out &= among
        if not out.any():
            return phik
        rows = phik.copy()
        b = self.basis
        for k in np.flatnonzero(out):
            row = b.features(np.clip(uf, lo[k], hi[k]))
            row[b.n_poly :] = phi[b.n_poly :]  # the velocity and direction inputs are the frame's
            rows[k] = row * self.fits.tmask[k]
        return rows

    def _set_fpar(self) -> None:
        """c_limit_pf, beta_pf, the grid, the fit range, leverage_max, rise_band_pf, tie_margin_pf, the ridge
        (`compiled.evaluate`)."""
        b = self.basis
        cfg = self.config
        fpar = [
            [cfg.c_limit_pf, cfg.beta_pf],
            b.lo_rad,
            b.span_rad,
            b.fit_lo_rad,
            b.fit_span_rad,
            [cfg.leverage_max, cfg.rise_band_pf, cfg.tie_margin_pf, cfg.ridge],
        ]
        self._fpar[:] = np.concatenate(fpar)

    def _rebase(self, growth: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> None:
        """The fit range grew (phi_new = A phi_old, u_new = a u + b): carry the growing and the
        frozen fits over exactly and re-solve them (ridge in the new basis; basis.py). None: the
        range was just set."""
        self._write_old_gd()
        if growth is not None:
            a, ua, ub = growth
            nj = self.n_joints
            self.fits.rebase(a, (ua, ub))
            at = a.T
            self.old.gd = a @ self.old.gd @ at
            self.old.r = (self.old.r @ at) * self.fits.tmask
            if self.basis.local_cells:
                x = self.old.lc_x[:, :, :nj].astype(np.float64)
                self.old.lc_x[:, :, :nj] = x * ua + self.old.lc_n[:, :, None].astype(np.float64) * ub
            self.old_box = self.old_box * ua + ub
            frozen = np.flatnonzero(self.split)
            if frozen.size:
                st = self._old_stats(frozen)
                self.theta_old[frozen], _ = self.fits.solve(frozen, st)
                self.old_chol[frozen] = self.fits.cholesky(frozen, st)
        self._set_fpar()

    def _old_stats(self, idx: np.ndarray) -> FitStats:
        """The frozen fits' statistics of sensors idx (copies of the per-cell counts)."""
        self._write_old_gd()
        o = self.old
        return FitStats(
            o.gd[idx], o.r[idx], o.n[idx], o.hist[idx].copy(), o.cells[idx].copy(),
            o.lc_n[idx].copy(), o.lc_c[idx].copy(), o.lc_x[idx].copy(),
        )  # fmt: skip

    def _per_sensor(self, value: object, dtype: type) -> np.ndarray:
        """`_per_sensor` for the kernels; a plain scalar's (k,) array is made once and reused
        (the kernels only read these)."""
        if not isinstance(value, bool | int | float):
            return _per_sensor(value, self.n_sensors, dtype)
        key = (value, np.dtype(dtype).char)
        got = self._scalar_arrays.get(key)
        if got is None:
            if len(self._scalar_arrays) > 16:
                self._scalar_arrays.clear()
            got = self._scalar_arrays[key] = np.full(self.n_sensors, value, dtype=dtype)
        return got

    def _local(
        self,
        lc_n: np.ndarray,
        lc_c: np.ndarray,
        lc_x: np.ndarray,
        theta: np.ndarray,
        slot: np.ndarray,
        among: np.ndarray | None = None,
    ) -> np.ndarray:
        """The local cell's correction of a fit's polynomial at this pose, per sensor (K,).

        Where the pose's cell holds >= min_seen of the fit's samples: their mean residual against
        the polynomial, mean(c) - phi(centroid) . theta (phi is smooth over a cell, so this is the
        mean residual to first order, and exact for the terms linear in the inputs). The
        polynomial then gives the slope inside the cell and the cell the level: a pose curve
        narrower than a degree-4 polynomial can follow is still read right where it was seen.
        Elsewhere 0 (the polynomial alone). `among`: only these sensors (else all).
        """
        out = np.zeros(self.n_sensors)
        if not self.basis.local_cells:
            return out
        ok = slot >= 0
        if among is not None:
            ok &= among
        idx = np.flatnonzero(ok)
        if not idx.size:
            return out
        s = slot[idx]
        n = lc_n[idx, s].astype(np.float64)
        has = n >= max(self.config.min_seen, 1)
        idx, s, n = idx[has], s[has], n[has]
        if not idx.size:
            return out
        xc = lc_x[idx, s].astype(np.float64) / n[:, None]
        phic = self.basis.features_many(xc) * self.fits.tmask[idx]
        out[idx] = lc_c[idx, s] / n - np.einsum("mp,mp->m", phic, theta[idx])
        return out

    def _direction(self, q: np.ndarray) -> np.ndarray | None:
        """Each joint's direction state (cable and fabric hysteresis, issue 12 item 3): +1 after
        travelling up, -1 after travelling down, relaxing from one to the other exponentially over
        `direction_relax_rad` of travel after a turn (a play operator on the joint angle)."""
        if not self.config.direction_terms:
            return None
        if np.all(np.isfinite(self._dir_q)):
            dq = q - self._dir_q
            d = np.sign(dq)
            relax = np.exp(-np.abs(dq) / self.config.direction_relax_rad)
            self.direction = np.where(dq != 0, d + (self.direction - d) * relax, self.direction)
        self._dir_q = q.copy()
        return self.direction.copy()

    def _transitions(self, trig: np.ndarray, event: np.ndarray) -> None:
        """Apply this frame's trigger and arbitration outcomes (before the sample is learnt)."""
        cfg, fits, i = self.config, self.fits, self.i
        if self._pend is not None and self._pend_blocked(trig):
            self._write_old_gd()
        waiting = np.flatnonzero(self.split & (self.gap > 0))
        self.gap[waiting] -= 1
        self._reset(waiting[self.gap[waiting] == 0])  # eq. (13): the candidate starts at i_e^+
        t = np.flatnonzero(trig)
        if t.size:  # eqs. (12)-(13): freeze f_{k;i_s,i_e^-}, open the split
            if not (self._compiled and self._split_off_compiled(t)):  # the kernel does all of this
                st = fits.split_off(t)
                self.theta_old[t], _ = fits.solve(t, st)
                self.old_chol[t] = fits.cholesky(t, st)
                self.old.gd[t], self.old.r[t], self.old.n[t], self.old.hist[t] = st.gd, st.r, st.n, st.hist
                self.old.cells[t] = st.cells
                self.old.lc_n[t], self.old.lc_c[t], self.old.lc_x[t] = st.lc_n, st.lc_c, st.lc_x
                self.old_box[:, t] = fits.box[:, t]  # the box then (with the ring's last eps - 1 poses)
                self.split[t] = True
                self.gap[t] = cfg.epsilon
                self._clear_scores(t)
            self.i_e_minus[t] = i - cfg.epsilon
            self.i_e_plus[t] = i + cfg.epsilon
            event[t] = EVENT_TRIGGER
        won_old = np.flatnonzero(self.score_old > cfg.gamma)
        won_new = np.flatnonzero(self.score_new > cfg.gamma)
        draw = np.flatnonzero(self.score_draw > cfg.gamma)
        if won_new.size:  # candidate adopted: i_s = i_e^+
            self.split[won_new] = False
            self.i_s[won_new] = self.i_e_plus[won_new]
            self.i_resume[won_new] = -1
            self._clear_scores(won_new)
            event[won_new] = EVENT_ADOPTED
        if won_old.size:  # old fit kept; samples after i_e^- are ignored, learning resumes now
            st = self._old_stats(won_old)
            theta, inv = fits.solve(won_old, st)
            fits.restore(won_old, st, theta, inv, self.old_box[:, won_old])
            self.split[won_old] = False
            self.i_resume[won_old] = i
            self._clear_scores(won_old)
            event[won_old] = EVENT_KEPT
        if draw.size:  # draw: the candidate restarts at i_e^{++} = i
            self._reset(draw)
            self.i_e_plus[draw] = i
            self._clear_scores(draw)
            event[draw] = EVENT_DRAW

    def _reset(self, idx: np.ndarray) -> None:
        """`GrowingFits.reset`; on the compiled path its array work in one kernel call (1024
        candidates restarting at i_e^+ cost ~0.3 ms of numpy indexing)."""
        fits = self.fits
        if not (self._compiled and idx.size) or fits.n_local:
            fits.reset(idx)
            return
        new = np.unique(fits._regroup(idx, by_mask=True))  # same start, same mask: one group
        compiled.reset_packed(idx, new, *self._arena.buffers)

    def _split_off_compiled(self, t: np.ndarray) -> bool:
        """The frozen fits of sensors t by the compiled kernel (Cholesky solve), their boxes, and the
        splits opened (split, gap = epsilon, scores 0); False: not done. The old_gd the kernel
        leaves for later is written over the next frames (`_write_old_gd`)."""
        pend = np.zeros(t.size, dtype=np.bool_)
        base = self._split_base
        if not compiled.split_off_packed(t, self.config.epsilon, *self._arena.buffers, base, pend):
            return False
        if pend.any():  # (no other is pending: `_transitions` wrote them before any trigger)
            later = t[pend]
            self._pend = (later, self.fits.g[later], base.copy(), self.i)
            self._pend_step = -(-later.size // max(1, self.config.epsilon - 1))  # done within the gap
        return True

    def _pend_blocked(self, trig: np.ndarray) -> bool:
        """This frame's transitions may change the groups' offsets (gs) or read the frozen G: a
        trigger, a candidate starting (gap reaching 0) or an arbitration won."""
        cfg = self.config
        if trig.any() or np.any(self.split & (self.gap == 1)):
            return True
        return bool(np.any(self.score_old > cfg.gamma) or np.any(self.score_new > cfg.gamma)) or bool(
            np.any(self.score_draw > cfg.gamma)
        )

    def _write_old_gd(self, limit: int | None = None) -> None:
        """Write the frozen G (old_gd) that `split_off_packed` left for later, of all pending sensors
        or the next `limit`: old_gd = base - gs[g] with base and the groups of the trigger frame,
        whose gs rows nothing has changed since (the bank calls this before anything that changes
        gs, regroups, or reads old_gd: learning, a candidate's start, an arbitration's end, rebase,
        state and load_state). The same arithmetic as at the trigger, so the same values."""
        if self._pend is None:
            return
        later, groups, base, frame = self._pend
        n = later.size if limit is None else min(limit, later.size)
        compiled.old_gd_pending(later[:n], groups[:n], base, self.fits.gs, self.old.gd)
        self._pend = None if n == later.size else (later[n:], groups[n:], base, frame)

    def _clear_scores(self, idx: np.ndarray) -> None:
        self.score_old[idx] = 0
        self.score_new[idx] = 0
        self.score_draw[idx] = 0

    def _velocity(self, q: np.ndarray, t_s: float | None) -> np.ndarray | None:
        if not self.config.velocity_terms:
            return None
        v = np.zeros(self.n_joints)
        if self._prev_q is not None and self._prev_t is not None and t_s is not None and t_s > self._prev_t:
            v = (q - self._prev_q) / (t_s - self._prev_t)
        self._prev_q, self._prev_t = q.copy(), t_s
        return v

    def active_coefficients(self) -> np.ndarray:
        """(K, P) coefficients of the fit in charge; f(Theta) = c0_pf + phi_k(Theta) . theta."""
        return np.where(self.split[:, None], self.theta_old, self.fits.theta)

    def candidate_coefficients(self) -> np.ndarray:
        """(K, P) coefficients of the candidate (rows of sensors not arbitrating are meaningless)."""
        return self.fits.theta.copy()

    def state(self) -> dict[str, StateValue]:
        """The learnt state (fits, frozen fit, arbitration, counters, the basis' local-cell table):
        every array and scalar attribute, found by enumeration (capskin.model.state); the config
        is what the bank was built from (a state file's fingerprint checks it), the basis' lookup
        dicts follow from its arrays."""
        self._write_old_gd()
        return object_state(self, skip=_NOT_STATE)

    def load_state(self, state: Mapping[str, StateValue]) -> None:
        """Restore a `state()` of a bank built alike; checked whole first (ValueError), then assigned."""
        self._write_old_gd()  # (a state that does not load leaves the bank as it was, whole)
        load_object_state(self, state, skip=_NOT_STATE, may_lack=_ADDED_STATE)
        self.basis.rebuild_local_index()
        self._set_fpar()
        self._copy_constants(self._arena)

    def _pack(self, bins: int, ring: int, n_inputs: int) -> Arena:
        """Move the arrays the kernels use into one buffer per dtype (capskin.model.arena): the
        attributes become views into it, and a kernel call takes the four buffers."""
        k, p, nj = self.n_sensors, self.n_terms, self.n_joints
        shapes = compiled.state_shapes(k, p, nj, bins, self.basis.n_cells, ring, n_inputs, self.basis.n_poly)
        arena = Arena(compiled.STATE_FIELDS, shapes)
        owners = {"": self, "fits": self.fits, "old": self.old}
        for name, (owner, attr) in _BOUND.items():
            arena.bind(owners[owner], attr, name)
        self._copy_constants(arena)
        return arena

    def _copy_constants(self, arena: Arena) -> None:
        """The basis' arrays the kernels read, copied into the arena (a loaded state may set them)."""
        self._exps[...] = self.basis.exps
        arena.views["cell_w"][...] = self.basis._cell_w
        arena.views["joint_masks"][...] = self.basis.joint_masks


# state keys added after state files were saved, none of them learnt (a file without one keeps the
# fresh value): "dropped", hold_drop's flag of the frame before
_ADDED_STATE = ("dropped",)
_NOT_STATE = (
    "_arena",
    "_out",
    "config",
    "basis._local_groups",
    "basis._local_index",
    "_compiled",
    "_exps",
    "_scalar_arrays",
    "_fpar",
    "_ipar",
    "_split_base",
    "_pend",
    "_pend_step",
)
KERNELS = ("compiled", "numpy")

# arena field (compiled.STATE_FIELDS): (owner: the bank "", its fits or its frozen fit "old", attribute)
_BOUND = {
    "fpar": ("", "_fpar"),
    "tmask": ("fits", "tmask"),
    "c0_pf": ("", "c0_pf"),
    "theta_old": ("", "theta_old"),
    "old_n": ("old", "n"),
    "old_hist": ("old", "hist"),
    "old_gd": ("old", "gd"),
    "old_r": ("old", "r"),
    "theta": ("fits", "theta"),
    "n": ("fits", "n"),
    "hist": ("fits", "hist"),
    "box": ("fits", "box"),
    "rc": ("fits", "rc"),
    "rs": ("fits", "rs"),
    "old_box": ("", "old_box"),
    "old_chol": ("", "old_chol"),
    "gc": ("fits", "gc"),
    "gs": ("fits", "gs"),
    "gpinv": ("fits", "gpinv"),
    "gmask": ("fits", "gmask"),
    "ring_phi": ("fits", "_ring_phi"),
    "ring_w": ("fits", "_ring_w"),
    "ring_c": ("fits", "_ring_c"),
    "ring_wl": ("fits", "_ring_wl"),
    "ring_x": ("fits", "_ring_x"),
    "ipar": ("", "_ipar"),
    "exps": ("", "_exps"),
    "gap": ("", "gap"),
    "score_old": ("", "score_old"),
    "score_new": ("", "score_new"),
    "score_draw": ("", "score_draw"),
    "g": ("fits", "g"),
    "ring_bin": ("fits", "_ring_bin"),
    "ring_cell": ("fits", "_ring_cell"),
    "ring_slot": ("fits", "_ring_slot"),
    "has_c0": ("", "_has_c0"),
    "split": ("", "split"),
    "dropped": ("", "dropped"),
    "old_cells": ("old", "cells"),
    "cells": ("fits", "cells"),
}
_BANK_SLOTS = tuple(attr for owner, attr in _BOUND.values() if owner == "")
slots(PoseModelBank, _BANK_SLOTS)


class _FrozenFit(FitStats):
    """The bank's frozen fit f_{k;i_s,i_e^-}: FitStats whose arrays live in the arena."""


slots(_FrozenFit, tuple(attr for owner, attr in _BOUND.values() if owner == "old"))


def _per_sensor(value: object, k: int, dtype: type) -> np.ndarray:
    """A flag or value for all sensors or one per sensor, as a contiguous (k,) array."""
    a = np.asarray(value, dtype=dtype)
    return a if a.shape == (k,) and a.flags.c_contiguous else np.ascontiguousarray(np.broadcast_to(a, (k,)))
