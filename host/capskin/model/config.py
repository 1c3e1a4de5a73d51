"""Parameters of the pose model and the fusion, with the paper's Table I defaults, validated once.

Validation happens here so the per-frame code can trust its parameters; each bad field raises a
`ValueError` naming the field and what is wrong with it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from capskin.protocol.keys import PARAMS

# The board's run-time parameter defaults (protocol/keys.toml [param], CONTRACTS.md), which the
# host takes for a board whose hello lacks one
DEVICE_DEBOUNCE = PARAMS["debounce"].default  # floor, samples
DEVICE_DEBOUNCE_US = PARAMS["debounce_us"].default  # contact must persist this long
DEVICE_PERIOD_US = PARAMS["period_us"].default
DEVICE_HYSTERESIS_FF = PARAMS["hysteresis_ff"].default
DEVICE_MAX_OFFSET_FF = PARAMS["max_offset_ff"].default  # eq. (23)
DEVICE_TOUCH_OFFSET_FF = PARAMS["touch_offset_ff"].default  # eq. (24)
# Upper bounds of fields that size buffers or can silence detection (a prox_debounce of 10^5 never
# reports proximity; 10^9 allocates ~30 GiB at the first frame): generous, far above any use.
MAX_DEBOUNCE = PARAMS["debounce"].high  # samples, the board's own `debounce` range (one range)
# the board's `debounce_us` range: at any period it is at most MAX_DEBOUNCE conversions (keys.toml)
MAX_DEBOUNCE_MS = PARAMS["debounce_us"].high / 1000
MAX_EPSILON = 10_000  # samples (a ring of this per sensor)
MAX_GAMMA = 1_000_000  # samples
MAX_TIME_S = 3600.0  # gamma_s, epsilon_s (converted to samples), settle_s, still_hold_s
MAX_DEGREE = 12
MAX_CEILING_PF = 100.0  # learning_ceiling_pf (pF above the window's highest reading)
MAX_BINS = 4096  # coverage_bins (a histogram per joint per sensor)
MAX_COMBO_BINS = 256
MAX_COMBO_CELLS = 1_000_000  # cells per sensor
MAX_REFRESH = 4096
MAX_LOCAL_CELLS = 1_000_000  # per sensor (a few floats each)  # exact re-solves per frame
MAX_MEMORY_RAD = 2 * math.pi  # learning_memory_rad (a cell wider than a turn is one cell)
MAX_MEMORY_CELLS = 65_536  # learning_memory_cells per sensor (16 bytes each)


@dataclass(frozen=True)
class ModelConfig:
    """Pose-dependent reference model (paper section III.B, Table I).

    gamma and epsilon are in samples, as in Table I. The paper sampled every 0.15 s, so its 50 and
    10 samples were 7.5 s and 1.5 s; at this system's 100 Hz the same numbers are 0.5 s and 0.1 s: an
    object that stays still for more than about (epsilon + gamma) samples = 0.6 s while the arm
    moves is adopted into the reference (Fusion excepts a contact: while it reports one, the
    arbitration waits, so a resting hand stays a contact), and a trigger discards only 0.1 s either
    side. To keep the
    paper's times instead, set `gamma_s`/`epsilon_s` (seconds); `in_samples(period_s)` converts them
    with the sample period (PoseModelBank does so when given `period_s`), rounding to >= 1 sample.
    """

    beta_pf: float = 0.5  # eq. (11), (17), (20): trigger and acceptance threshold
    gamma: int = 50  # score a fit must exceed to win the arbitration (samples)
    epsilon: int = 10  # eqs. (12)-(13): samples left out either side of the trigger
    gamma_s: float | None = None  # gamma in seconds (overrides gamma once converted; paper: 7.5 s)
    epsilon_s: float | None = None  # epsilon in seconds (paper: 1.5 s)
    degree: int = 4  # total degree of the polynomial in the scaled joint angles
    max_interaction: int | None = None  # most joints in one term (None: all; 1: additive model)
    ridge: float = 1e-2  # ridge weight on every coefficient, in units of one unit-feature sample
    velocity_terms: bool = False  # add one linear term per joint in scaled joint velocity
    velocity_scale_rad_s: float = 1.0  # joint speed mapped to feature value 1 (clipped at +-1)
    direction_terms: bool = False  # one term per joint in its direction state (hysteresis, bank.py)
    direction_relax_rad: float = 0.15  # travel after a turn over which the direction state flips
    local_cell_rad: float = 0.0  # local cells this wide per joint correct the fit's level (0: none)
    local_cells: int = 4096  # most local cells per joint mask (each costs ~4 floats per sensor + X)
    local_above_pf: float = 0.1  # a sample this far above the trusted fit ...
    local_above_weight: float = 1.0  # ... enters its local cell with this weight (1: as any other)
    coverage_bins: int = 32  # bins over each joint's range for "has the model seen this pose"
    min_seen: int = 3  # samples in the pose's bin (or a neighbour) for the pose to count as seen
    combo_bins: int = 8  # joint-combination grid: cells per joint over a sensor's joints ("seen together")
    combo_cells: int = 4096  # most cells per sensor (beyond: hashed, see PoseBasis.cell_of)
    min_samples: int = 0  # samples before a fit is trusted (0: twice the number of basis terms)
    c_limit_pf: float = 1e4  # |c| above this is not a capacitance this system measures
    refresh_per_frame: int = 0  # exact re-solves per frame against drift (0: ceil(K/256))
    learn_while_still: bool = True  # the bank keeps learning while the arm stands still
    leverage_max: float = (
        10.0  # a pose is seen only where n * phi^T (G + ridge I)^-1 phi / P <= this (0: off)
    )
    rise_band_pf: float = 0.1  # a sample this far above the trusted fit ... (0: off)
    rise_every: int = 16  # ... is learnt on every rise_every-th frame only (rises slowly, drops at once)
    tie_margin_pf: float = 0.0  # eqs. (16)-(21): the candidate scores only if better by more than this
    # learning (no eq. (11) judges the sample; `update`'s hold_above_pf given): a sample more than
    # hold_above_pf below the fit's prediction is not learnt on the first such frame, only from the
    # second in a row (a single negative spike at an unseen pose is not taken in; a real drop is).
    # On by measurement (100 seeds of each family): fewer false contact events (moving 131 -> 120,
    # mixed 96 -> 91) and missed touches (moving 2 -> 1, one of them a new seed), medians and tails
    # no worse; the standstill scenarios alike
    hold_drop: bool = True

    def __post_init__(self) -> None:
        _positive("beta_pf", self.beta_pf)
        _int_in("gamma", self.gamma, 1, MAX_GAMMA)
        _int_in("epsilon", self.epsilon, 1, MAX_EPSILON)
        if self.gamma_s is not None:
            _positive("gamma_s", self.gamma_s)
            _at_most("gamma_s", self.gamma_s, MAX_TIME_S)
        if self.epsilon_s is not None:
            _positive("epsilon_s", self.epsilon_s)
            _at_most("epsilon_s", self.epsilon_s, MAX_EPSILON * 0.01)  # MAX_EPSILON samples at 100 Hz
        _int_in("degree", self.degree, 0, MAX_DEGREE)
        if self.max_interaction is not None:
            _int_at_least("max_interaction", self.max_interaction, 1)
        _positive("ridge", self.ridge)
        _positive("velocity_scale_rad_s", self.velocity_scale_rad_s)
        _positive("direction_relax_rad", self.direction_relax_rad)
        if not (self.local_cell_rad >= 0 and math.isfinite(self.local_cell_rad)):
            raise ValueError(f"local_cell_rad must be finite and >= 0 (0: off), got {self.local_cell_rad!r}")
        _int_in("local_cells", self.local_cells, 1, MAX_LOCAL_CELLS)
        _positive("local_above_pf", self.local_above_pf)
        if not 0.0 <= self.local_above_weight <= 1.0:
            raise ValueError(f"local_above_weight must be in 0..1, got {self.local_above_weight!r}")
        _int_in("coverage_bins", self.coverage_bins, 1, MAX_BINS)
        _int_at_least("min_seen", self.min_seen, 0)
        _int_in("combo_bins", self.combo_bins, 1, MAX_COMBO_BINS)
        _int_in("combo_cells", self.combo_cells, 1, MAX_COMBO_CELLS)
        _int_at_least("min_samples", self.min_samples, 0)
        _positive("c_limit_pf", self.c_limit_pf)
        _int_in("refresh_per_frame", self.refresh_per_frame, 0, MAX_REFRESH)
        for name in ("leverage_max", "rise_band_pf", "tie_margin_pf"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be finite and >= 0 (0: off), got {value!r}")
        _int_in("rise_every", self.rise_every, 1, MAX_GAMMA)

    @property
    def in_seconds(self) -> bool:
        return self.gamma_s is not None or self.epsilon_s is not None

    def in_samples(self, period_s: float) -> ModelConfig:
        """gamma_s/epsilon_s converted to samples at this sample period (then cleared)."""
        _positive("period_s", period_s)
        kw: dict[str, object] = {"gamma_s": None, "epsilon_s": None}
        if self.gamma_s is not None:  # clamped: a fast board must not turn seconds into a bound error
            kw["gamma"] = min(MAX_GAMMA, max(1, round(self.gamma_s / period_s)))
        if self.epsilon_s is not None:
            kw["epsilon"] = min(MAX_EPSILON, max(1, round(self.epsilon_s / period_s)))
        return replace(self, **kw)


@dataclass(frozen=True)
class FusionConfig:
    """Still/moving decision and the thresholds of eqs. (1)-(4), (23)-(24) on the host."""

    motion_threshold_rad_s: float = 0.02  # any joint faster than this: the arm moves
    still_hold_s: float = 0.3  # below threshold this long before the arm counts as still
    settle_s: float = 1.5  # after a stop, the pose model stays in charge this long (device re-settles)
    max_offset_pf: float = DEVICE_MAX_OFFSET_FF * 1e-3  # eq. (23): c_max = base + this
    touch_offset_pf: float = DEVICE_TOUCH_OFFSET_FF * 1e-3  # eq. (24): c_touch = base + this
    disagree_proximity: float = 0.5  # device and host proximity further apart than this: disagreement
    recal_max_proximity: float = 0.2  # after a stop, ask the device to recalibrate if the model sees less
    # Second opinion at standstill (fusion.py): the pose model's reference follows the device's by at
    # most this rate (the device's own eq. (9) updates move at most freeze_ff + drift_ff per 15 s
    # window, ~0.033 pF/s at the defaults), and at once on a reference_update the device justified
    # (absorbed a tremor-free held level, or the host's recalibrate)
    follow_pf_s: float = 0.05
    # host contact where the host decides (firmware/DESIGN.md (b)); None: the device's `debounce`,
    # `debounce_us` and `hysteresis_ff` (hello / standstill parameters, see `with_device_params`),
    # else 20 ms (at least 2 samples) and 0.15 pF
    # "learning": contact also against the reading's own minimum over this long (a touch is a step,
    # a hover is not: proximity is judged against the best guess; fusion.py); 0: the best guess alone
    learning_floor_s: float = 0.5
    # "learning": contact is judged against at most this much above the highest reading with no hand
    # near over the floor's window: a guess extrapolating high at a pose it does not know hid touches
    # (docs/daemon.md: over 200 seeds of moving and mixed it found 4 of 5 missed touches, for 18-23 %
    # more false contacts); < 0: off
    learning_ceiling_pf: float = 0.0
    # "learning": contact also against this pose cell's lowest reading with no hand near (cells this
    # wide in rad in every joint; a steep pose curve seen before is no touch: model/pose_memory.py);
    # 0: off (the default: over 100 seeds a family it cut false contacts but delayed one touch,
    # docs/daemon.md). learning_memory_cells cells kept per sensor (a full table forgets old cells)
    learning_memory_rad: float = 0.0
    learning_memory_cells: int = 1024
    prox_debounce: int = 2  # proximity level = min of the last this many samples (1: none); contact.py
    debounce: int | None = None  # samples above touch before contact (exact; overrides the time)
    debounce_ms: float | None = None  # contact must persist this long (>= the device's floor, 2 samples)
    hysteresis_pf: float | None = None  # contact clears below touch - this
    # eqs. (23)-(24) offsets from the device's `max_offset_ff`/`touch_offset_ff` (so host and board
    # judge one electrode by one threshold); False keeps max_offset_pf/touch_offset_pf above
    thresholds_from_device: bool = True

    def __post_init__(self) -> None:
        _positive("motion_threshold_rad_s", self.motion_threshold_rad_s)
        _non_negative("still_hold_s", self.still_hold_s)
        _non_negative("settle_s", self.settle_s)
        _positive("max_offset_pf", self.max_offset_pf)
        _positive("touch_offset_pf", self.touch_offset_pf)
        _positive("disagree_proximity", self.disagree_proximity)
        _non_negative("recal_max_proximity", self.recal_max_proximity)
        _non_negative("follow_pf_s", self.follow_pf_s)
        _int_in("prox_debounce", self.prox_debounce, 1, MAX_DEBOUNCE)
        _non_negative("learning_floor_s", self.learning_floor_s)
        _at_most("learning_floor_s", self.learning_floor_s, MAX_TIME_S)
        _finite("learning_ceiling_pf", self.learning_ceiling_pf)
        _at_most("learning_ceiling_pf", self.learning_ceiling_pf, MAX_CEILING_PF)
        _non_negative("learning_memory_rad", self.learning_memory_rad)
        _at_most("learning_memory_rad", self.learning_memory_rad, MAX_MEMORY_RAD)
        _int_in("learning_memory_cells", self.learning_memory_cells, 1, MAX_MEMORY_CELLS)
        if self.debounce is not None:
            _int_in("debounce", self.debounce, 1, MAX_DEBOUNCE)
        if self.debounce_ms is not None:
            _non_negative("debounce_ms", self.debounce_ms)
            _at_most("debounce_ms", self.debounce_ms, MAX_DEBOUNCE_MS)
        _at_most("still_hold_s", self.still_hold_s, MAX_TIME_S)
        _at_most("settle_s", self.settle_s, MAX_TIME_S)
        if self.hysteresis_pf is not None:
            _non_negative("hysteresis_pf", self.hysteresis_pf)
            if self.hysteresis_pf >= self.touch_offset_pf:
                raise ValueError(
                    f"hysteresis_pf: must be below touch_offset_pf ({self.touch_offset_pf}), "
                    f"got {self.hysteresis_pf!r}"
                )

    @property
    def debounce_samples(self) -> int:
        """Samples above touch before contact; the time resolved at the default period until
        `with_device_params` resolves it at the board's."""
        if self.debounce is not None:
            return self.debounce
        return self.with_device_params({}).debounce_samples

    @property
    def hysteresis_pf_used(self) -> float:
        return DEVICE_HYSTERESIS_FF * 1e-3 if self.hysteresis_pf is None else self.hysteresis_pf

    def with_device_params(self, params: Mapping[str, int]) -> FusionConfig:
        """Fill the fields left None from the device's parameters (hello `params`, CONTRACTS.md)."""
        kw: dict[str, object] = {}
        if self.debounce is None:  # the time in conversions at the board's period (firmware's rule)
            floor = int(params.get("debounce", DEVICE_DEBOUNCE))
            if self.debounce_ms is not None:
                time_us = int(round(self.debounce_ms * 1000))
            else:  # a firmware without debounce_us (older recordings): its `debounce` alone, as then
                time_us = int(
                    params.get("debounce_us", DEVICE_DEBOUNCE_US if "debounce" not in params else 0)
                )
            period_us = int(params.get("period_us", DEVICE_PERIOD_US))
            # in the table's ranges this is at most MAX_DEBOUNCE; a recording from outside them is
            # capped there (contact reported sooner, the safe side) instead of refusing to replay it
            kw["debounce"] = min(MAX_DEBOUNCE, debounce_samples(floor, time_us, period_us))
        if self.hysteresis_pf is None and params.get("hysteresis_ff") is not None:
            kw["hysteresis_pf"] = int(params["hysteresis_ff"]) * 1e-3
        if self.thresholds_from_device:
            for name in ("max_offset", "touch_offset"):
                if params.get(name + "_ff") is not None:
                    kw[name + "_pf"] = int(params[name + "_ff"]) * 1e-3
        return replace(self, **kw) if kw else self


def debounce_samples(floor: int, debounce_us: int, period_us: int) -> int:
    """firmware/standstill.py `debounce_samples`: the conversions spanning debounce_us, >= floor."""
    return max(floor, 1 + max(0, debounce_us) // max(1, period_us))


def configs_from_mapping(values: Mapping[str, float]) -> tuple[ModelConfig, FusionConfig]:
    """Split a flat `[model]` table (config file) into the two configs; unknown names are errors."""
    model_names = {f.name: f for f in fields(ModelConfig)}
    fusion_names = {f.name: f for f in fields(FusionConfig)}
    model_kw: dict[str, object] = {}
    fusion_kw: dict[str, object] = {}
    for key, value in values.items():
        if key in model_names:
            model_kw[key] = _coerce(key, value, model_names[key].type)
        elif key in fusion_names:
            fusion_kw[key] = _coerce(key, value, fusion_names[key].type)
        else:
            raise ValueError(f"model.{key}: unknown parameter")
    return ModelConfig(**model_kw), FusionConfig(**fusion_kw)  # type: ignore[arg-type]


def _coerce(key: str, value: float, type_name: object) -> object:
    text = str(type_name)
    if "bool" in text:
        return bool(value)
    if "int" in text:
        if float(value) != int(value):
            raise ValueError(f"model.{key}: must be a whole number, got {value}")
        return int(value)
    return float(value)


def _finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not (isinstance(value, int | float) and math.isfinite(value)):
        raise ValueError(f"{name}: must be a finite number, got {value!r}")


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")


def _int_in(name: str, value: int, low: int, high: int) -> None:
    _int_at_least(name, value, low)
    if value > high:
        raise ValueError(f"{name}: must be a whole number in {low}..{high}, got {value!r}")


def _at_most(name: str, value: float, high: float) -> None:
    if value > high:
        raise ValueError(f"{name}: must be at most {high:g}, got {value!r}")


def _int_at_least(name: str, value: int, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name}: must be a whole number >= {low}, got {value!r}")
