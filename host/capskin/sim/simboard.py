"""The simulated board behind `capskin run` with no port: the real firmware on a VirtualBoard.

A board whose port is "" or "sim" gets a `capskin.sim.virtual_board.VirtualBoard` driven by a
skin scenario (`capskin.sim.scenarios.get(name, seed)`); its pty becomes the board's port, so the
session, handshake and frames are exactly those of a USB board. The simulated arm's angles are
the joint source, looked up per frame by device time (`VirtualBoard.joint_angles_rad(t_us)`).

Without `--config`, a scenario also decides the sensors (its electrodes on channels 0.., e.g.
`link1`, `link2`), the sample period and the joints (`source = "sim"`, the arm's joint names).

A virtual board that dies (its Node process killed, a broken pipe) is restarted behind the same
pty, as an unplugged real board is replugged: the session sees silence, then a new hello. The run
ends only after RESTART_LIMIT restarts in a row fail.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from dataclasses import dataclass
from typing import Any

from capskin.config import Config, ConfigError, JointsConfig

SIM_PORTS = ("", "sim")
N_CHANNELS = 4  # the virtual board's FDC2214s: 4 channels (firmware board_config defaults)
BEHIND_NOTE_S = 0.1  # a paced simulated board this far behind real time says so on the status line
END_MARGIN_S = 0.3  # run this long past the scenario's end so the last frames arrive
RESTART_LIMIT = 5  # failed restarts in a row before the run gives the simulated board up
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimPlan:
    """Which board is simulated and what drives it; `duration_s` None = runs until stopped."""

    index: int
    scenario: str | None
    seed: int
    source: Any
    duration_s: float | None


def plan_sim(cfg: Config, scenario: str | None, seed: int, own_config: bool) -> tuple[Config, SimPlan | None]:
    """The configuration adapted to the simulated board, and the plan (None without one). Pure.

    Raises ConfigError (more than one simulated board, too many electrodes, joints that do not fit
    the scenario) or KeyError (unknown scenario, the message lists the known ones).
    """
    sim = [i for i, b in enumerate(cfg.boards) if b.port in SIM_PORTS]
    if not sim:
        if scenario is not None:
            raise ConfigError(cfg.source, "boards", "--scenario needs a simulated board (no --port)")
        return cfg, None
    if len(sim) > 1:
        raise ConfigError(
            cfg.source,
            f"boards[{sim[1]}].port",
            "only one simulated board is supported; give the others a port",
        )
    i = sim[0]
    if scenario is None:
        if cfg.joints.source == "sim":
            raise ConfigError(cfg.source, "joints.source", '"sim" needs --scenario (the simulated arm)')
        from capskin.sim.virtual_board import ConstantSource

        return cfg, SimPlan(i, None, seed, ConstantSource(), None)
    from capskin.sim import scenarios

    source = scenarios.get(scenario, seed)
    plan = SimPlan(i, scenario, seed, source, float(source.duration_s))
    electrodes, joint_names = list(source.electrode_names), list(source.joint_names)
    if own_config:
        j = cfg.joints
        if j.source == "sim" and len(j.names) != len(joint_names):
            raise ConfigError(
                cfg.source,
                "joints.names",
                f"{len(j.names)} joint(s); scenario {scenario} has {', '.join(joint_names)}",
            )
        return cfg, plan
    if len(electrodes) > N_CHANNELS:
        raise ConfigError(
            cfg.source,
            "boards",
            f"scenario {scenario} has {len(electrodes)} electrodes, a board {N_CHANNELS}",
        )
    board = cfg.boards[i]
    template = board.sensors[0]
    sensors = tuple(dataclasses.replace(template, name=n, channel=c) for c, n in enumerate(electrodes))
    params = dict(board.params, period_us=int(round(source.period_s * 1e6)))
    boards = list(cfg.boards)
    boards[i] = dataclasses.replace(board, sensors=sensors, params=params)
    joints = JointsConfig(
        source="sim" if joint_names else "none",
        names=tuple(joint_names),
        max_age_s=cfg.joints.max_age_s,
    )
    return dataclasses.replace(cfg, boards=tuple(boards), joints=joints), plan


def behind_note(board: Any) -> str:
    """Status remark: a paced virtual board that cannot keep up with real time says so (fast: never)."""
    if board.fast or (board.lost_s <= 0 and board.behind_s < BEHIND_NOTE_S):
        return ""
    return f"SIM BEHIND real time ({board.behind_s:.2f} s now, {board.lost_s:.1f} s skipped)"


def with_port(cfg: Config, index: int, port: str) -> Config:
    boards = list(cfg.boards)
    boards[index] = dataclasses.replace(boards[index], port=port, clock="device")  # simulated time
    return dataclasses.replace(cfg, boards=tuple(boards))


class SimBoard:
    """A started VirtualBoard for a plan: its port, its arm (by device time) and when it is done."""

    def __init__(self, plan: SimPlan, fast: bool, speed: float = 1.0) -> None:
        from capskin.sim.virtual_board import VirtualBoard

        self.plan = plan
        self.board = VirtualBoard(plan.source, fast=fast, speed=speed)
        self.failed_restarts = 0
        self._restarting: threading.Thread | None = None

    def __enter__(self) -> SimBoard:
        self.board.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._restarting is not None:
            self._restarting.join(timeout=60)
        self.board.stop()

    @property
    def port(self) -> str:
        return self.board.port

    def joint_angles_rad(self, t_us: int) -> tuple[float, ...]:
        return self.board.joint_angles_rad(t_us=t_us)

    @property
    def sim_time_s(self) -> float:
        return self.board.t_us * 1e-6

    def done(self) -> bool:
        """The scenario is over (plus a margin for the last frames), or the board died and could
        not be restarted RESTART_LIMIT times in a row."""
        if self.board.error is not None:
            return not self._restart_in_background()
        d = self.plan.duration_s
        return d is not None and self.sim_time_s >= d + END_MARGIN_S

    def _restart_in_background(self) -> bool:
        """Start a restart (the daemon loop goes on serving other boards); False once given up."""
        if self._restarting is not None and self._restarting.is_alive():
            return True
        if self.failed_restarts >= RESTART_LIMIT:
            return False
        log.warning("simulated board: %s; restarting it (as a replugged board)", self.board.error)
        self._restarting = threading.Thread(target=self._restart, name="vboard-restart", daemon=True)
        self._restarting.start()
        return True

    def _restart(self) -> None:
        try:
            self.board.restart()
        except Exception as exc:  # noqa: BLE001 - node missing, boot timeout...: counted, retried
            self.failed_restarts += 1
            self.board.error = f"virtual board restart failed ({self.failed_restarts}): {exc}"
        else:
            self.failed_restarts = 0

    def note(self) -> str:
        return behind_note(self.board)

    def describe(self) -> str:
        """`scenario demo (seed 0, 45 s) on /dev/pts/3`, or `nobody near (until stopped) on ...`."""
        if self.plan.scenario is None or self.plan.duration_s is None:
            return f"nobody near (until stopped) on {self.port}"
        what = f"scenario {self.plan.scenario} (seed {self.plan.seed}, {self.plan.duration_s:g} s)"
        return f"{what} on {self.port}"
