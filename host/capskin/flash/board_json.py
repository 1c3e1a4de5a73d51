"""The board's `/capskin_board.json` from the host configuration, checked by the firmware's validator.

Sources: the daemon TOML (`capskin.config`, one `[[boards]]` chosen by name) or a JSON file that
already is a board file. Either way the firmware's own `board_config.validate` (run here on
CPython) must accept every field, so a typo fails on the host, not as a fault on the board.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from capskin.config import BoardConfig, ConfigError, load_config
from capskin.flash.board import FlashError
from capskin.paths import import_firmware_module
from capskin.protocol.keys import TANK_DEFAULTS

CHIP_CHANNELS = 4


def from_board_config(board: BoardConfig) -> dict[str, Any]:
    """One FDC2214 at 0x2A: named channels with their tank constants; parameters in force."""
    by_channel = {s.channel: s for s in board.sensors}
    fin_sels = {s.fin_sel for s in board.sensors}
    f_refs = {s.f_ref_hz for s in board.sensors}
    if len(fin_sels) > 1 or len(f_refs) > 1:
        raise FlashError(
            f"board {board.name}: sensors on one chip share fin_sel and f_ref_hz, got "
            f"fin_sel {sorted(fin_sels)} and f_ref_hz {sorted(f_refs)}"
        )
    channels = []
    for ch in range(CHIP_CHANNELS):
        s = by_channel.get(ch)
        if s is None:
            tank = TANK_DEFAULTS
            channels.append({"name": f"ch{ch}", "l_nh": tank["l_nh"], "c_tank_ff": tank["c_tank_ff"]})
        else:
            channels.append({"name": s.name, "l_nh": s.l_nh, "c_tank_ff": s.c_tank_ff})
    params = dict(board.params)
    out: dict[str, Any] = {
        "board": board.name,
        "chips": [
            {
                "address": 0x2A,
                "channels": CHIP_CHANNELS,
                "fin_sel": fin_sels.pop(),
                "fref_divider": 1,
                "f_clk_hz": f_refs.pop(),
            }
        ],
        "channels": channels,
    }
    if "period_us" in params:
        out["period_us"] = params.pop("period_us")
    out["params"] = params
    return out


def validate(board_json: dict[str, Any], source: str) -> dict[str, Any]:
    """The firmware's validator on the host: every error it would report on the board is fatal here."""
    board_config = import_firmware_module("board_config")
    _config, errors = board_config.validate(board_json)
    if errors:
        raise FlashError(f"{source}: board configuration rejected: " + "; ".join(errors))
    return board_json


def load(path: str | Path, board_name: str | None = None) -> dict[str, Any]:
    """Board JSON from a daemon TOML (`--board` picks one of its boards) or a board JSON file."""
    path = Path(path)
    if not path.is_file():
        raise FlashError(f"{path}: configuration file not found")
    if path.suffix == ".json":
        try:
            obj = json.loads(path.read_text())
        except ValueError as exc:
            raise FlashError(f"{path}: not valid JSON: {exc}") from exc
        return validate(obj, str(path))
    board = _pick_board(path, board_name)
    return validate(from_board_config(board), f"{path} [boards.{board.name}]")


def configured_port(path: str | Path, board_name: str | None = None) -> str | None:
    """The `port` of the TOML's board (chosen as `load` chooses it); None for a board JSON file or a
    simulated board (port "" or "sim"), whose port the user must give or the search finds."""
    path = Path(path)
    if path.suffix == ".json" or not path.is_file():
        return None
    port = _pick_board(path, board_name).port
    return port if port not in ("", "sim") else None


def _pick_board(path: Path, board_name: str | None) -> BoardConfig:
    try:
        config = load_config(path)
    except ConfigError as exc:
        raise FlashError(str(exc)) from exc
    if not config.boards:
        raise FlashError(f"{path}: no [[boards]] to configure")
    if board_name is None:
        if len(config.boards) > 1:
            names = ", ".join(b.name for b in config.boards)
            raise FlashError(f"{path}: several boards ({names}); choose one with --board")
        return config.boards[0]
    matches = [b for b in config.boards if b.name == board_name]
    if not matches:
        names = ", ".join(b.name for b in config.boards)
        raise FlashError(f"{path}: no board named {board_name!r} (have {names})")
    return matches[0]
