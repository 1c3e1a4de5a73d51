"""CSV files that used to pass silently or fail without a line: each is an error naming file and
line, or (a UTF-8 byte-order mark) simply read."""

from __future__ import annotations

import pytest
from capskin.record.csv_reader import CsvError, read_csv


def _write(tmp_path, data: bytes):
    p = tmp_path / "x.csv"
    p.write_bytes(data)
    return p


def test_duplicate_header_column_is_an_error(tmp_path):
    p = _write(tmp_path, b"t,cap_s0,cap_s0\n0.0,20,21\n")
    with pytest.raises(CsvError, match=r"x.csv:1: header names column 'cap_s0' twice"):
        list(read_csv(p))


def test_header_only_file_is_an_error(tmp_path):
    p = _write(tmp_path, b"t,cap_s0\n# nothing measured\n")
    with pytest.raises(CsvError, match="no data rows after the header"):
        list(read_csv(p))


def test_a_jump_of_a_billion_seconds_is_an_error_naming_its_line(tmp_path):
    p = _write(tmp_path, b"t,cap_s0\n0.0,20\n0.01,20\n1000000000.0,20\n")
    with pytest.raises(CsvError, match=r"x.csv:4: t jumps by 1e\+09 s"):
        list(read_csv(p))


def test_utf8_bom_is_read(tmp_path):
    p = _write(tmp_path, b"\xef\xbb\xbft,cap_s0\n0.0,20\n")
    assert [r.cap_pf for r in read_csv(p)] == [{"s0": 20.0}]


def test_latin1_byte_names_its_line(tmp_path):
    p = _write(tmp_path, b"t,cap_s0\n0.0,20\n# caf\xe9\n0.02,20\n")
    with pytest.raises(CsvError, match=r"x.csv:3: byte 0xe9 at column 6 is not UTF-8"):
        list(read_csv(p))
    errors = []
    rows = list(read_csv(p, stop_on_error=False, on_error=errors.append))
    assert [r.line for r in rows] == [2, 4] and errors[0].line == 3
