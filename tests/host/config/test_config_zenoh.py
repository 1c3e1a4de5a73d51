"""[zenoh], [joints.zenoh] and [outputs.zenoh]: loopback defaults, clear errors, Zenoh's own file."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from capskin.config import EXAMPLE_TOML, ConfigError, dumps_config, loads_config
from support.example_config import example_with

ROOT = Path(__file__).parents[3]
BASE = EXAMPLE_TOML.split("[outputs.zenoh]")[0]  # the example without its zenoh sections


def test_defaults_stay_on_loopback_without_multicast():
    z = loads_config(EXAMPLE_TOML).zenoh
    assert all("127.0.0.1" in e for e in z.listen + z.connect) and not z.multicast_scouting


@pytest.mark.parametrize(
    ("extra", "where"),
    [
        ('[zenoh]\nlisten = ["127.0.0.1:7447"]\n', "zenoh.listen[0]"),
        ('[zenoh]\nlayout = "dds"\n', "zenoh.layout"),
        ('[zenoh]\nconfig_file = "z.json5"\nmode = "peer"\n', "zenoh.mode"),
        ('[outputs.zenoh]\nrobot = "arm 1"\n', "outputs.zenoh.robot"),
        ("[zenoh]\ndomain = 300\n", "zenoh.domain"),
    ],
)
def test_bad_zenoh_settings_name_the_field(extra, where):
    with pytest.raises(ConfigError) as e:
        loads_config(BASE + extra)
    assert e.value.where == where


def test_joint_topic_and_names_are_checked():
    text = example_with(('source = "none"', 'source = "zenoh"'))
    with pytest.raises(ConfigError, match="joints.zenoh.topic"):
        loads_config(text.replace('topic = "/joint_states"', 'topic = "joint states"'))
    with pytest.raises(ConfigError, match='joints.names: is required when source = "zenoh"'):
        loads_config(text.replace('names = ["j1", "j2"]', "names = []").replace("[joints.map.j1]\n", "[x]\n"))


def test_zenoh_sections_round_trip_through_dumps():
    cfg = loads_config(example_with(('layout = "rmw_zenoh"', 'layout = "bridge"')))
    back = loads_config(dumps_config(cfg))
    assert dataclasses.replace(back, source=cfg.source) == cfg and back.zenoh.layout == "bridge"
    cfg = loads_config(BASE + '[zenoh]\nconfig_file = "z.json5"\n')
    assert loads_config(dumps_config(cfg)).zenoh.config_file == "z.json5"


def test_the_tls_acl_example_is_a_valid_zenoh_configuration():
    import zenoh
    from capskin.config.schema import ZenohConfig
    from capskin.ros2.session import zenoh_config

    c = zenoh_config(ZenohConfig(config_file=str(ROOT / "examples" / "zenoh-tls-acl.json5")))
    assert c.get_json("access_control/default_permission") == '"deny"'
    assert c.get_json("transport/link/tls/enable_mtls") == "true"
    with pytest.raises(zenoh.ZError):
        zenoh.Config.from_file(str(ROOT / "pyproject.toml"))  # Zenoh itself rejects a wrong file
