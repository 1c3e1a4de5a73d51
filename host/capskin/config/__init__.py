"""Daemon configuration: one TOML file, validated field by field (see `schema`)."""

from capskin.config.dump import dumps_config
from capskin.config.example import EXAMPLE_TOML
from capskin.config.schema import (
    BoardConfig,
    Config,
    ConfigError,
    JointMap,
    JointsConfig,
    OutputsConfig,
    RecordConfig,
    SensorConfig,
    default_config,
    load_config,
    loads_config,
    parse_config,
)

__all__ = [
    "EXAMPLE_TOML",
    "BoardConfig",
    "Config",
    "ConfigError",
    "JointMap",
    "JointsConfig",
    "OutputsConfig",
    "RecordConfig",
    "SensorConfig",
    "default_config",
    "dumps_config",
    "load_config",
    "loads_config",
    "parse_config",
]
