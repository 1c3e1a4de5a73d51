"""A new transport is a pyserial URL handler module, found through $CAPSKIN_SERIAL_HANDLERS."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

HANDLER = '''
"""echo://: what is written is read back (pyserial's loop:// under another scheme)."""
from serial.urlhandler.protocol_loop import Serial as _Loop


class Serial(_Loop):
    def from_url(self, url):
        return super().from_url(url.replace("echo://", "loop://", 1))
'''

PROBE = textwrap.dedent(
    """
    from capskin.link.transport import SerialTransport, LinkLost
    t = SerialTransport("echo://")
    t.write(b"capskin")
    print(t.read_available().decode())
    try:
        SerialTransport("nosuch://")
    except LinkLost as exc:
        print("refused:", exc)
    """
)


def _run(tmp_path: Path, env_value: str | None) -> subprocess.CompletedProcess:
    pkg = tmp_path / "my_handlers"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "protocol_echo.py").write_text(HANDLER)
    env = dict(os.environ, PYTHONPATH=str(tmp_path) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("CAPSKIN_SERIAL_HANDLERS", None)
    if env_value is not None:
        env["CAPSKIN_SERIAL_HANDLERS"] = env_value
    return subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, timeout=60)


def test_a_handler_package_named_in_the_environment_opens_its_scheme(tmp_path):
    r = _run(tmp_path, "my_handlers")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "capskin"
    assert lines[1].startswith("refused: cannot open nosuch://")


def test_without_it_the_scheme_is_refused_by_name(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "from capskin.link.transport import SerialTransport\nSerialTransport('echo://')",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env={k: v for k, v in os.environ.items() if k != "CAPSKIN_SERIAL_HANDLERS"},
    )
    assert r.returncode != 0 and "cannot open echo://" in r.stderr
