"""Config that would break detection later is refused when read, naming the field: bounds on every
field that sizes a buffer or can silence detection, an empty file, TOML nested beyond reason."""

from __future__ import annotations

import subprocess
import sys

import pytest
from capskin.config import ConfigError, loads_config
from capskin.config.schema import MAX_BASIS_TERMS, require_boards
from hypothesis import given, settings
from hypothesis import strategies as st

CLI = [sys.executable, "-m", "capskin"]
BOARD = '[[boards]]\nport = "/dev/null"\n[[boards.sensors]]\nname = "s0"\nchannel = 0\n'


@pytest.mark.parametrize(
    "field, value",
    [
        ("prox_debounce", 100_000),
        ("prox_debounce", 10**9),
        ("debounce", 10**6),
        ("epsilon", 10**7),
        ("gamma", 10**9),
        ("gamma_s", 1e9),
        ("epsilon_s", 1e6),
        ("coverage_bins", 10**7),
        ("combo_bins", 10**6),
        ("combo_cells", 10**9),
        ("refresh_per_frame", 10**9),
        ("degree", 50),
        ("settle_s", 1e12),
    ],
)
def test_fields_that_exhaust_memory_or_silence_detection_are_bounded(field, value):
    with pytest.raises(ConfigError, match=rf"model\.{field}: must be"):
        loads_config(BOARD + f"[model]\n{field} = {value}\n")


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 1000))
def test_prox_debounce_in_range_is_accepted(n):
    assert loads_config(BOARD + f"[model]\nprox_debounce = {n}\n").model["prox_debounce"] == n


def test_degree_and_joints_together_are_bounded():
    joints = '[joints]\nsource = "udp"\nnames = ["a", "b", "c", "d", "e", "f", "g"]\n'
    loads_config(BOARD + joints + "[model]\ndegree = 4\n")  # 330 terms
    expect = rf"model\.degree: 10 with 7 joints .* \(at most {MAX_BASIS_TERMS}\)"
    with pytest.raises(ConfigError, match=expect):
        loads_config(BOARD + joints + "[model]\ndegree = 10\n")


def test_deep_toml_is_a_config_error_not_a_recursion_error():
    with pytest.raises(ConfigError, match="nested too deeply"):
        loads_config("x = " + "[" * 100_000 + "]" * 100_000)


def test_empty_file_is_an_error_for_run_and_check(tmp_path):
    with pytest.raises(ConfigError, match="no \\[\\[boards\\]\\]"):
        require_boards(loads_config(""))
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    for cmd in (["config", "--check", str(empty)], ["run", "--config", str(empty), "--no-status"]):
        r = subprocess.run(CLI + cmd, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and "nothing to run" in r.stderr, (cmd, r.stderr)
