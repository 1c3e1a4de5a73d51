"""The MicroPython harness itself: real runtime, files, bytes, errors, timeouts, no skips."""

from __future__ import annotations

import pytest
from support import micropython as mpmod
from support.micropython import MicroPython, MicroPythonError, MicroPythonUnavailable


def test_runtime_is_real_micropython(micropython):
    out = micropython.run("import sys\nprint(sys.implementation.name, sys.implementation.version[:2])")
    assert out.text.split() == ["micropython", "(1,", "27)"]


def test_firmware_files_are_importable(micropython):
    out = micropython.run("import capskin_version\nprint(capskin_version.FIRMWARE_VERSION)")
    assert out.text.strip() == __import__("capskin").__version__


def test_binary_stdout_is_byte_exact(micropython):
    out = micropython.run("import sys\nsys.stdout.buffer.write(bytes(range(256)))")
    assert out.stdout == bytes(range(256))


def test_extra_files_land_where_asked(micropython):
    out = micropython.run("print(open('/data/x.bin','rb').read())", {"/data/x.bin": b"\x00\xffab"})
    assert out.text.strip() == r"b'\x00\xffab'"


def test_error_carries_micropython_traceback(micropython):
    with pytest.raises(MicroPythonError, match=r"ZeroDivisionError"):
        micropython.run("def f():\n    return 1 // 0\nf()")


def test_interpreters_are_fresh_per_call(micropython):
    micropython.run("import builtins\nbuiltins.leak = 1")
    out = micropython.run("import builtins\nprint(hasattr(builtins, 'leak'))")
    assert out.text.strip() == "False"


def test_hang_times_out_and_runner_recovers(micropython):
    with pytest.raises(TimeoutError):
        micropython.run("while True:\n    pass", timeout=2)
    assert micropython.run("print(6*7)").text.strip() == "42"


def test_missing_runtime_fails_instead_of_skipping(monkeypatch, tmp_path):
    monkeypatch.setattr(mpmod, "RUNTIME_PKG", tmp_path / "absent")
    with pytest.raises(MicroPythonUnavailable, match="MicroPython runtime missing"):
        MicroPython()


def test_same_body_on_both_runtimes(runtime):
    out = runtime.run("import sys\nprint(sys.implementation.name, 7 * 6)")
    name, value = out.text.split()
    assert name in ("cpython", "micropython")
    assert value == "42"
