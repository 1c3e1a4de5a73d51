"""The online estimators through one conformance suite (support/estimator_checks.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.config import FusionConfig
from capskin.model.contact import ContactDebouncer, ProximityDebouncer
from capskin.model.estimator import OnlineEstimator
from capskin.model.fusion import DeviceResult, Fusion, MotionDetector
from hypothesis import given, settings
from hypothesis import strategies as st
from support.estimator_checks import (
    Frame,
    Verdict,
    check_estimator,
    check_never_clear_while_unsure,
    check_reset,
    make_frames,
)

K, L = 3, 2
SMALL = ModelConfig(gamma=8, epsilon=3, degree=2, coverage_bins=8, combo_bins=4, min_seen=2)
FUSION = FusionConfig(settle_s=0.3, still_hold_s=0.1)
REF_PF = 20.0  # the debouncers' fixed reference


def _invalid_c(f: Frame, limit_pf: float = SMALL.c_limit_pf) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return ~(np.isfinite(f.c_pf) & (np.abs(f.c_pf) <= limit_pf))


def _invalid_frame(f: Frame) -> np.ndarray:
    return _invalid_c(f) | ~np.all(np.isfinite(f.angles_rad))


class BankAdapter:
    learns = True
    name = "PoseModelBank"

    def __init__(self) -> None:
        self.est = PoseModelBank(K, L, SMALL)
        self._as_built = self.est.state()  # the bank's reset: its construction-time state again

    def update(self, f: Frame) -> Verdict:
        s = self.est.update(f.c_pf, f.angles_rad, f.t_s, hold_above_pf=SMALL.beta_pf)
        with np.errstate(invalid="ignore"):
            fits = np.abs(f.c_pf - s.ref_pf) <= SMALL.beta_pf
        values = {n: np.asarray(getattr(s, n)) for n in s.__dataclass_fields__}
        return Verdict(s.ok & fits, values, {"ref_pf": (s.ref_pf, -1e6, 1e6)})

    def reset(self) -> None:
        self.est.load_state(self._as_built)

    def invalid(self, f: Frame) -> np.ndarray:
        return _invalid_frame(f)


class FusionAdapter:
    learns = True
    name = "Fusion"

    def __init__(self, with_device: bool = True) -> None:
        self.est = Fusion(K, L, SMALL, FUSION)
        self.with_device = with_device

    def _device(self, f: Frame) -> DeviceResult | None:
        if not self.with_device:
            return None
        bad = _invalid_c(f)
        with np.errstate(invalid="ignore", over="ignore"):
            prox = np.clip(np.nan_to_num(f.c_pf - f.device_base_pf) / 0.5, 0.0, 1.0)
        return DeviceResult(f.device_base_pf, np.where(bad, 0.0, prox), prox >= 1.0, bad)

    def update(self, f: Frame) -> Verdict:
        d = self.est.step(f.t_s, f.c_pf, f.angles_rad, self._device(f))
        values = {
            "base_pf": d.base_pf,
            "proximity": d.proximity,
            "contact": d.contact,
            "mode": np.array(d.mode),
            "degraded": d.degraded,
            "recalibrate": d.recalibrate,
            "moving": np.array(d.moving),
        }
        bounded = {"proximity": (d.proximity, 0.0, 1.0), "base_pf": (d.base_pf, -1e6, 1e6)}
        return Verdict(d.all_clear, values, bounded)

    def reset(self) -> None:
        self.est.reset()

    def invalid(self, f: Frame) -> np.ndarray:
        return _invalid_frame(f)


class ContactAdapter:
    learns = False
    name = "ContactDebouncer"

    def __init__(self) -> None:
        self.est = ContactDebouncer(K, FusionConfig(debounce=3, hysteresis_pf=0.3))

    def update(self, f: Frame) -> Verdict:
        state = self.est.update(f.c_pf, np.full(K, REF_PF), np.ones(K, dtype=bool))
        return Verdict(np.zeros(K, dtype=bool), {"contact": state, "run": self.est.run.copy()}, held=state)

    def reset(self) -> None:
        self.est.reset()

    def invalid(self, f: Frame) -> np.ndarray:
        return ~np.isfinite(f.c_pf)  # 1e300 is a (huge) difference: contact, as on the device


class ProximityAdapter:
    learns = False
    name = "ProximityDebouncer"

    def __init__(self, samples: int = 3) -> None:
        self.est = ProximityDebouncer(K, samples)

    def update(self, f: Frame) -> Verdict:
        with np.errstate(invalid="ignore"):
            level = (f.c_pf - REF_PF) / 0.5  # unclipped: the debouncer bounds it
        out = self.est.update(level)
        return Verdict(out == 0, {"proximity": out}, {"proximity": (out, 0.0, 1.0)})

    def reset(self) -> None:
        self.est.reset()

    def invalid(self, f: Frame) -> np.ndarray:
        return ~np.isfinite(f.c_pf)


class MotionAdapter:
    learns = False
    name = "MotionDetector"

    def __init__(self) -> None:
        self.est = MotionDetector(FUSION)

    def update(self, f: Frame) -> Verdict:
        moving = np.array([self.est.update(f.t_s, f.angles_rad)])
        settled = np.array([self.est.settled(f.t_s)])
        return Verdict(np.zeros(1, dtype=bool), {"moving": moving, "settled": settled}, held=moving)

    def reset(self) -> None:
        self.est.reset()

    def invalid(self, f: Frame) -> np.ndarray:
        return np.array([not (math.isfinite(f.t_s) and np.all(np.isfinite(f.angles_rad)))])


ADAPTERS = {
    "bank": BankAdapter,
    "fusion": FusionAdapter,
    "fusion_no_device": lambda: FusionAdapter(with_device=False),
    "contact": ContactAdapter,
    "proximity": ProximityAdapter,
    "proximity_off": lambda: ProximityAdapter(samples=1),
    "motion": MotionAdapter,
}


@pytest.mark.parametrize("name", sorted(ADAPTERS))
@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**20), bad_rate=st.sampled_from([0.0, 0.02, 0.2]))
def test_estimator_conforms(name, seed, bad_rate):
    check_estimator(ADAPTERS[name], make_frames(seed, 500, K, L, bad_rate))


@pytest.mark.parametrize("name", sorted(set(ADAPTERS) - {"bank"}))
def test_estimators_share_the_protocol(name):
    """The bank resets through its state (BankAdapter.reset): bank.py keeps to state/load_state."""
    assert isinstance(ADAPTERS[name]().est, OnlineEstimator)


def test_the_bank_learns_in_these_runs_so_the_checks_see_it_sure():
    """The suite is not vacuous for the bank and the fusion: they are clear on most clean frames."""
    frames = make_frames(5, 500, K, L, 0.0)
    for make in (BankAdapter, FusionAdapter):
        est = make()
        verdicts = [est.update(f) for f in frames]
        assert np.mean([v.clear.mean() for v in verdicts[250:]]) > 0.1, make.name


# --- the suite catches what it is for ------------------------------------------------------------


class ClearsOnNaN(ProximityAdapter):
    name = "proximity without the NaN rule"

    def update(self, f: Frame) -> Verdict:
        with np.errstate(invalid="ignore"):
            level = np.nan_to_num((f.c_pf - REF_PF) / 0.5, nan=0.0, posinf=1.0, neginf=0.0)
        out = self.est.update(np.clip(level, 0, 1))
        return Verdict(out == 0, {"proximity": out}, {"proximity": (out, 0.0, 1.0)})


class ForgetfulReset(ContactAdapter):
    name = "contact with a reset that forgets the run"

    def reset(self) -> None:
        self.est.state[:] = False  # the run of samples above touch survives


def test_the_suite_catches_a_clear_on_nan():
    frames = make_frames(1, 300, K, L, 0.1)
    with pytest.raises(AssertionError, match="clear on an invalid sample"):
        check_never_clear_while_unsure(ClearsOnNaN(), frames)


def test_the_suite_catches_a_reset_that_is_not_a_new_instance():
    c = np.array([REF_PF + 2.0, REF_PF, REF_PF])
    touch = [Frame(0.01 * i, c, np.zeros(L), np.full(K, np.nan)) for i in range(2)]
    with pytest.raises(AssertionError, match="reset"):
        check_reset(ForgetfulReset, touch, touch)
