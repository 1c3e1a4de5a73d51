"""The named scenarios: `get(name, seed)` returns a fresh `SkinSource` for that experiment.

Paper experiments (Figs. 12 and 13, Table I cadence) and harder ones; see `describe()`.
"""

from __future__ import annotations

from capskin.sim.physics import SkinSource
from capskin.sim.scenarios_base import PAPER_PARAMS, PAPER_PERIOD_S, Scenario
from capskin.sim.scenarios_hard import HARD_SCENARIOS
from capskin.sim.scenarios_paper import PAPER_SCENARIOS

__all__ = [
    "PAPER_PARAMS",
    "PAPER_PERIOD_S",
    "SCENARIOS",
    "Scenario",
    "describe",
    "get",
    "names",
    "paper_names",
]

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (*PAPER_SCENARIOS, *HARD_SCENARIOS)}


def names() -> list[str]:
    return list(SCENARIOS)


def paper_names() -> list[str]:
    return [s.name for s in PAPER_SCENARIOS]


def get(name: str, seed: int = 0) -> SkinSource:
    """A fresh source for the named scenario (KeyError names the known ones)."""
    try:
        scenario = SCENARIOS[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
    return scenario.build(seed)


def describe() -> str:
    """One line per scenario, for `--help` texts and the README."""
    return "\n".join(f"{s.name:12s} {s.paper or '-':12s} {s.description}" for s in SCENARIOS.values())
