"""`[model] state_file` / `save_interval_s`: parsed apart from the model's numbers, written back."""

from __future__ import annotations

from dataclasses import replace

import pytest
from capskin.config import EXAMPLE_TOML, ConfigError, dumps_config, loads_config
from capskin.config.schema import ModelStateConfig
from capskin.model import configs_from_mapping
from hypothesis import given, settings
from hypothesis import strategies as st

BOARD = """
[[boards]]
name = "b0"
port = "loop://"
[[boards.sensors]]
name = "s0"
channel = 0
"""


def test_state_file_is_not_a_model_parameter():
    cfg = loads_config(BOARD + '[model]\nbeta_pf = 0.4\nstate_file = "/tmp/m.npz"\nsave_interval_s = 5\n')
    assert cfg.model_state.state_file == "/tmp/m.npz" and cfg.model_state.save_interval_s == 5.0
    assert cfg.model == {"beta_pf": 0.4}
    configs_from_mapping(cfg.model)  # the model's own table stays valid


def test_default_keeps_nothing():
    cfg = loads_config(BOARD)
    assert cfg.model_state.state_file == "" and cfg.model_state.save_interval_s == 60.0
    assert "state_file" not in dumps_config(cfg)


@pytest.mark.parametrize(
    ("line", "field"),
    [
        ("state_file = 3", "model.state_file"),
        ("save_interval_s = -1", "model.save_interval_s"),
        ('save_interval_s = "often"', "model.save_interval_s"),
    ],
)
def test_bad_values_name_the_field(line, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        loads_config(BOARD + "[model]\n" + line + "\n")


@settings(max_examples=25, deadline=None)
@given(
    path=st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), min_size=1, max_size=30),
    interval=st.floats(0.0, 86400.0),
)
def test_round_trips(path, interval):
    cfg = loads_config(BOARD + "[model]\nbeta_pf = 0.4\n")
    cfg = replace(cfg, model_state=ModelStateConfig(path, interval))
    back = loads_config(dumps_config(cfg))
    assert back.model_state == cfg.model_state and back.model == cfg.model


def test_example_documents_the_keys():
    assert "# state_file = " in EXAMPLE_TOML and "# save_interval_s = " in EXAMPLE_TOML
