"""`capskin board serve`'s pure parts: the TCP spec, the board file, the command table."""

from __future__ import annotations

import argparse

import pytest
from capskin.cli import build_parser
from capskin.cli.board_serve import board_file, parse_tcp


def test_tcp_specs_default_to_loopback():
    assert parse_tcp("7200") == ("127.0.0.1", 7200)
    assert parse_tcp("0") == ("127.0.0.1", 0)
    assert parse_tcp("0.0.0.0:7200") == ("0.0.0.0", 7200)
    for bad in ("x", "host:", "1:70000", ":-1"):
        with pytest.raises(ValueError, match="expected \\[HOST:\\]PORT"):
            parse_tcp(bad)


def test_board_file_from_bus_or_file(tmp_path):
    cfg = board_file(argparse.Namespace(board_file=None, bus=3))
    assert cfg["buses"] == [{"kind": "smbus2", "id": 3}]
    with pytest.raises(ValueError, match="--bus 300"):
        board_file(argparse.Namespace(board_file=None, bus=300))
    f = tmp_path / "board.json"
    f.write_text("[1]")
    with pytest.raises(ValueError, match="expected a JSON object"):
        board_file(argparse.Namespace(board_file=str(f), bus=1))
    f.write_text("{nope")
    with pytest.raises(ValueError, match="not valid JSON"):
        board_file(argparse.Namespace(board_file=str(f), bus=1))
    f.write_text('{"period_us": 20000}')
    assert board_file(argparse.Namespace(board_file=str(f), bus=1)) == {"period_us": 20000}


def test_board_serve_is_registered_under_board():
    args = build_parser().parse_args(["board", "serve", "--tcp", "0", "--simulate", "demo", "--fast"])
    assert args.action == "serve" and args.tcp == "0" and args.simulate == "demo" and args.fast
    args = build_parser().parse_args(["board", "serve", "--simulate"])
    assert args.simulate == "" and args.tcp is None and args.bus == 1
