"""`[model_state]` (file, save_interval_s): read, checked, written back, shown in --example."""

from __future__ import annotations

from dataclasses import replace

import pytest
from capskin.config import EXAMPLE_TOML, ConfigError, dumps_config, loads_config
from capskin.config.schema import ModelStateConfig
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


def test_read_beside_the_model_parameters():
    text = BOARD + '[model]\nbeta_pf = 0.4\n[model_state]\nfile = "/tmp/m.npz"\nsave_interval_s = 5\n'
    cfg = loads_config(text)
    assert cfg.model_state == ModelStateConfig("/tmp/m.npz", 5.0)
    assert cfg.model == {"beta_pf": 0.4}


def test_default_keeps_nothing():
    assert loads_config(BOARD).model_state == ModelStateConfig("", 60.0)


@pytest.mark.parametrize(
    ("line", "field"),
    [
        ("file = 3", "model_state.file"),
        ("save_interval_s = -1", "model_state.save_interval_s"),
        ('save_interval_s = "often"', "model_state.save_interval_s"),
        ("state_file = 'x'", "model_state.state_file"),  # misspelt: unknown key
    ],
)
def test_bad_values_name_the_field(line, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        loads_config(BOARD + "[model_state]\n" + line + "\n")


@settings(max_examples=25, deadline=None)
@given(
    path=st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=30),
    interval=st.floats(0.0, 86400.0),
)
def test_round_trips(path, interval):
    cfg = replace(
        loads_config(BOARD + "[model]\nbeta_pf = 0.4\n"), model_state=ModelStateConfig(path, interval)
    )
    back = loads_config(dumps_config(cfg))
    assert back.model_state == cfg.model_state and back.model == cfg.model


def test_example_documents_the_table():
    assert (
        "[model_state]" in EXAMPLE_TOML
        and "# file = " in EXAMPLE_TOML
        and "save_interval_s = " in EXAMPLE_TOML
    )
