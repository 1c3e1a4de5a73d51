"""Every firmware file compiles with mpy-cross for MicroPython 1.27 bytecode (mpy v6.3)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from support.micropython import FIRMWARE

MPY_CROSS = Path(sys.executable).with_name("mpy-cross")
SOURCES = sorted(FIRMWARE.rglob("*.py"))


def test_mpy_cross_is_the_1_27_compiler():
    out = subprocess.run([MPY_CROSS, "--version"], capture_output=True, text=True, check=True).stdout
    assert "MicroPython v1.27" in out and "mpy v6.3" in out


def test_there_is_firmware_to_compile():
    assert SOURCES


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.relative_to(FIRMWARE).as_posix())
def test_compiles(source, tmp_path):
    out = tmp_path / (source.stem + ".mpy")
    proc = subprocess.run([MPY_CROSS, "-o", str(out), str(source)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:2] == b"M\x06"  # mpy magic and version 6


def test_syntax_cpython_accepts_but_micropython_rejects_fails(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f(x):\n    match x:\n        case 1:\n            return 2\n")
    compile(bad.read_text(), str(bad), "exec")  # fine on CPython 3.11
    proc = subprocess.run([MPY_CROSS, "-o", str(tmp_path / "bad.mpy"), str(bad)], capture_output=True)
    assert proc.returncode != 0
