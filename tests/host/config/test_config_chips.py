"""A board with several chips: sensor channels 0 .. 4 * chips - 1, named errors beyond, round trip."""

from __future__ import annotations

import copy
import tomllib

import pytest
from capskin.config import EXAMPLE_TOML, ConfigError, dumps_config, loads_config, parse_config
from hypothesis import given, settings
from hypothesis import strategies as st

BASE = tomllib.loads(EXAMPLE_TOML)


def _with(chips: int | None, channels: list[int]) -> dict:
    data = copy.deepcopy(BASE)
    board = data["boards"][0]
    if chips is None:
        board.pop("chips", None)
    else:
        board["chips"] = chips
    board["sensors"] = [{"name": f"s{i}", "channel": ch} for i, ch in enumerate(channels)]
    return data


def test_example_says_one_chip():
    assert loads_config(EXAMPLE_TOML).boards[0].chips == 1


@settings(max_examples=60, deadline=None)
@given(chips=st.integers(1, 16), data=st.data())
def test_channels_of_every_chip_are_accepted_and_the_next_is_refused(chips, data):
    top = 4 * chips - 1
    channels = data.draw(st.lists(st.integers(0, top), min_size=1, max_size=12, unique=True))
    cfg = parse_config(_with(chips, channels), "f.toml")
    assert [s.channel for s in cfg.boards[0].sensors] == channels and cfg.boards[0].chips == chips
    assert loads_config(dumps_config(cfg)).boards[0] == cfg.boards[0]  # chips survives the run metadata
    bad = data.draw(st.one_of(st.integers(top + 1, 1000), st.integers(-1000, -1)))
    with pytest.raises(ConfigError) as e:
        parse_config(_with(chips, [*channels[:-1], bad]), "f.toml")
    where = f"boards[0].sensors[{len(channels) - 1}].channel"
    assert str(e.value) == (
        f"f.toml: {where}: {bad} is out of range [0, {top}] (boards[0].chips = {chips}, 4 channels each)"
    )


def test_chips_default_and_range():
    assert parse_config(_with(None, [3])).boards[0].chips == 1
    with pytest.raises(ConfigError, match=r"boards\[0\].sensors\[0\].channel: 4 is out of range \[0, 3\]"):
        parse_config(_with(None, [4]))
    for bad in (0, 17):
        with pytest.raises(ConfigError, match=rf"boards\[0\].chips: {bad} is out of range \[1, 16\]"):
            parse_config(_with(bad, [0]))
    with pytest.raises(ConfigError, match=r"boards\[0\].chips: expected an integer"):
        parse_config(_with("2", [0]))  # type: ignore[arg-type]


def test_param_ranges_are_the_firmwares():
    """A [boards.params] value passes --check exactly when the board would accept it (no nack)."""
    from capskin.config.schema import PARAM_RANGES
    from capskin.paths import import_firmware_module

    firmware = import_firmware_module("standstill").PARAMS
    assert {k: (lo, hi) for k, (_, lo, hi) in firmware.items()} == {
        k: r for k, r in PARAM_RANGES.items() if k != "period_us"
    }
    # the board's cross-field rule (standstill.set_params): hysteresis_ff below touch_offset_ff
    other = {"touch_offset_ff": ("hysteresis_ff", 0), "hysteresis_ff": ("touch_offset_ff", 1_000_000)}
    for name, (lo, hi) in PARAM_RANGES.items():
        for value, ok in ((lo, True), (hi, True), (lo - 1, False), (hi + 1, False)):
            data = copy.deepcopy(BASE)
            params = {name: value}
            if name in other:
                params[other[name][0]] = other[name][1]
            data["boards"][0]["params"] = params
            if ok and name == "hysteresis_ff" and value >= 1_000_000:  # never below any touch offset
                with pytest.raises(ConfigError, match="must be below touch_offset_ff"):
                    parse_config(data)
            elif ok:
                assert parse_config(data).boards[0].params == params
            else:
                with pytest.raises(ConfigError, match=rf"boards\[0\].params.{name}: {value} is out of range"):
                    parse_config(data)


@pytest.mark.parametrize(
    "params, field",
    [({"hysteresis_ff": 1000}, "hysteresis_ff"), ({"touch_offset_ff": 150}, "touch_offset_ff")],
)
def test_hysteresis_not_below_touch_offset_fails_check(params, field):
    data = copy.deepcopy(BASE)
    data["boards"][0]["params"] = params
    expect = rf"params.{field}: hysteresis_ff \d+ must be below touch_offset_ff"
    with pytest.raises(ConfigError, match=expect):
        parse_config(data)
