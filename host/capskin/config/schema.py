"""The daemon's TOML configuration: the document (Config), its reader, and the checks across its
sections. Each section's dataclasses (config/boards.py, joints.py, outputs.py) declare every field
once (`setting`: key, range, check, example line); a bad field is named with file and problem.

Every key is checked (type, range, unknown keys are typos and rejected), so a bad file fails at
start-up with one clear line instead of half-way through a run. `dumps_config` and
`capskin config --example` walk the same declarations (config/dump.py, config/example.py).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from capskin.config.boards import (
    CHANNELS_PER_CHIP,
    MAX_CHIPS,
    PARAM_RANGES,
    BoardConfig,
    BoardsField,
    SensorConfig,
)
from capskin.config.fields import NAME_RE, ConfigError, Custom, Table, read, setting
from capskin.config.joints import JOINT_SOURCES, JOINT_STATE_RIHS01, JointMap, JointsConfig, JointsZenohConfig
from capskin.config.outputs import BagConfig, OutputsConfig, OutputsZenohConfig, RecordConfig, ZenohConfig
from capskin.config.render import Tables, doc_lines, example_line

__all__ = [  # the configuration's types, from the modules of its sections
    "CHANNELS_PER_CHIP",
    "JOINT_SOURCES",
    "JOINT_STATE_RIHS01",
    "MAX_CHIPS",
    "NAME_RE",
    "PARAM_RANGES",
    "BagConfig",
    "BoardConfig",
    "ConfigError",
    "JointMap",
    "JointsConfig",
    "JointsZenohConfig",
    "OutputsConfig",
    "OutputsZenohConfig",
    "RecordConfig",
    "SensorConfig",
    "ZenohConfig",
]

LOG_LEVELS = ("debug", "info", "warning", "error")


class _Model(Custom):
    """[model]: host thresholds for the pose model / fusion, checked by capskin.model's validation."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        from capskin.model.config import configs_from_mapping

        mt = t.table(key)
        out: dict[str, float] = {k: mt.get(k, (int, float, bool), 0.0) for k in mt.data}
        try:
            configs_from_mapping(out)
        except ValueError as exc:
            text = str(exc)
            field_name, _, problem = text.partition(": ")
            raise mt.fail(field_name.removeprefix("model."), problem or text) from None
        return out

    def dump(self, value: Any, path: str) -> Tables:
        return [("[model]", dict(value))]

    def example(self, default: Any, path: str) -> Tables:
        doc = (
            "Host thresholds for the pose model and fusion (numbers, passed by name to capskin.model).\n"
            "Contact debounce/hysteresis follow the board's parameters in force unless set here."
        )
        spike = (
            "reported proximity = min of the last N samples (1 = off): a one-\nconversion spike is no "
            "alarm; also without joints (device path)"
        )
        lines = [
            "# "
            + example_line("gamma_s", 7.5, "arbitration score in seconds (paper: 50 samples at 0.15 s); the"),
            "# " + example_line("epsilon_s", 1.5, "board's period_us converts them to samples"),
            "# " + example_line("prox_debounce", 2, spike),
        ]
        return [("[model]", doc_lines(doc) + ["[model]"] + lines)]


@dataclass(frozen=True)
class Config:
    source: str  # where it was read from (not a key of the file)
    log_level: str = setting("info", "debug | info | warning | error", choices=LOG_LEVELS)
    boards: tuple[BoardConfig, ...] = setting((), custom=BoardsField())
    joints: JointsConfig = setting(JointsConfig())
    outputs: OutputsConfig = setting(OutputsConfig())
    model: dict[str, float] = setting({}, custom=_Model())
    zenoh: ZenohConfig = setting(ZenohConfig())
    bag: BagConfig = setting(BagConfig())

    def sensor_names(self) -> list[str]:
        return [s.name for b in self.boards for s in b.sensors]


def _check_zenoh(t: Table) -> None:
    """config_file is Zenoh's own file, used whole: no session keys beside it."""
    zt = t.data.get("zenoh")
    if isinstance(zt, dict) and zt.get("config_file"):
        session_keys = {"mode", "listen", "connect", "multicast_scouting"} & set(zt)
        if session_keys:
            key = sorted(session_keys)[0]
            raise t.fail(f"zenoh.{key}", "not allowed with config_file (the Zenoh file is used whole)")


def _joint_names(data: dict[str, Any]) -> tuple[str, ...]:
    """joints.names as written, for [bag.tf_frames] (joints checks them itself)."""
    joints = data.get("joints", {})
    names = joints.get("names", []) if isinstance(joints, dict) else []
    return tuple(n for n in names if isinstance(n, str)) if isinstance(names, list) else ()


def parse_config(data: dict[str, Any], source: str = "<config>") -> Config:
    """Validate a parsed TOML document; raises ConfigError naming source, field and problem."""
    top = Table(data, "", source)
    _check_zenoh(top)
    cfg = read(top, Config, {"joint_names": _joint_names(data)}, source=source)
    _check_basis_size(top, cfg)
    return cfg


MAX_BASIS_TERMS = 2000  # pose-model terms per sensor: its Gram matrix is terms^2 doubles (32 MB here)


def _check_basis_size(top: Table, cfg: Config) -> None:
    """degree and the number of joints together size every sensor's fit: refuse what cannot fit."""

    n_joints = len(cfg.joints.names)
    degree = int(cfg.model.get("degree", 4))
    if n_joints and math.comb(n_joints + degree, degree) > MAX_BASIS_TERMS:
        from capskin.model.basis import exponents

        inter = cfg.model.get("max_interaction")
        n = len(exponents(n_joints, degree, None if inter is None else int(inter)))
        if n > MAX_BASIS_TERMS:
            raise ConfigError(
                top.source,
                "model.degree",
                f"{degree} with {n_joints} joints gives {n} terms per sensor (at most {MAX_BASIS_TERMS})",
            )


def require_boards(cfg: Config) -> Config:
    """cfg if it has a board to run; an empty file is a mistake, never "ok, nothing to do"."""
    if not cfg.boards:
        problem = "no [[boards]]: nothing to run (see `capskin config --example`)"
        raise ConfigError(cfg.source, "boards", problem)
    return cfg


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(p), "", f"cannot read: {exc.strerror or exc}") from exc
    return loads_config(text, str(p))


def loads_config(text: str, source: str = "<config>") -> Config:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", f"not valid TOML: {exc}") from exc
    except RecursionError:  # tomllib recurses per nesting level (a 100,000-deep array)
        raise ConfigError(source, "", "not valid TOML: nested too deeply") from None
    return parse_config(data, source)


def default_config(source: str = "<default>") -> Config:
    """The built-in configuration: one simulated board (4 channels), no joints, status only."""
    from capskin.config.example import EXAMPLE_TOML

    return loads_config(EXAMPLE_TOML, source)
