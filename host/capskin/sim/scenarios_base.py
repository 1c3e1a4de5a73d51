"""What every scenario shares: the Scenario record, the paper's world and Table I parameters."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from capskin.protocol.keys import PARAMS
from capskin.sim.physics import SkinSource
from capskin.sim.physics_world import Block, Plane

PAPER_PERIOD_S = 0.15  # paper Sec. IV-A: "about 0.15 s"

# Paper Table I and eqs. (23)-(24); n, gamma, epsilon in samples. The board's defaults are Table I's
# (protocol/keys.toml [param]), taken from there; beta, gamma, epsilon are the host's.
PAPER_PARAMS: dict[str, float] = {
    "n": PARAMS["n"].default,
    "alpha_pf": PARAMS["alpha_ff"].default * 1e-3,
    "beta_pf": 0.5,
    "gamma": 50,
    "epsilon": 10,
    "max_offset_pf": PARAMS["max_offset_ff"].default * 1e-3,
    "touch_offset_pf": PARAMS["touch_offset_ff"].default * 1e-3,
    "period_s": PAPER_PERIOD_S,
}


@dataclass(frozen=True)
class Scenario:
    """A named, scripted experiment; `build(seed)` gives a fresh source (sources keep state)."""

    name: str
    description: str
    build: Callable[[int], SkinSource]
    paper: str = ""  # the figure it reproduces, if any
    paper_update_delay_s: float = math.nan  # reference update after the change settled, as reported


def paper_world() -> list[Plane | Block]:
    """A bench like the paper's Fig. 10: the arm 120 mm over a table, a wall 420 mm away."""
    return [
        Plane("table", (0.0, 1.0), 0.0, gain_pf=3.0, d0_mm=60.0),
        Plane("wall", (1.0, 0.0), 420.0, gain_pf=2.0, d0_mm=80.0),
    ]


def aluminium_block(
    x_mm: float, t_on_s: float, ramp_s: float, y_mm: float = 0.0, gain_pf: float = 4.5
) -> Block:
    """The paper's aluminium block on the table under x_mm, carried in over ramp_s."""
    return Block(
        "aluminium",
        centre_mm=(x_mm, 40.0),
        half_mm=(40.0, 25.0),
        gain_pf=gain_pf,
        d0_mm=40.0,
        y_mm=y_mm,
        t_on_s=t_on_s,
        ramp_s=ramp_s,
    )
