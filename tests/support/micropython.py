"""Run code on real MicroPython 1.27 (the npm WebAssembly port under Node) from pytest.

One Node process serves many requests; each request gets a fresh interpreter with the
requested files in its filesystem. A request that does not answer in time kills the
process (the next request starts a new one), so a hung runtime fails one test, not the suite.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
PROTOCOL = ROOT / "protocol"
JS_DIR = ROOT / "tools" / "js"
RUNNER = JS_DIR / "mp_runner.mjs"
RUNTIME_PKG = JS_DIR / "node_modules" / "@micropython" / "micropython-webassembly-pyscript"


class MicroPythonError(AssertionError):
    """Code raised on MicroPython; the message is MicroPython's own traceback."""


class MicroPythonUnavailable(RuntimeError):
    """The runtime is missing: tests fail with this, they never skip."""


@dataclass
class Result:
    stdout: bytes

    @property
    def text(self) -> str:
        return self.stdout.decode("utf-8", "replace")


def firmware_files() -> dict[str, bytes]:
    """Every firmware file at the filesystem root, as on a flashed board."""
    files = {}
    for path in sorted(FIRMWARE.rglob("*.py")):
        files["/" + path.relative_to(FIRMWARE).as_posix()] = path.read_bytes()
    return files


class MicroPython:
    """A pool of one Node process that runs MicroPython snippets."""

    def __init__(self) -> None:
        if shutil.which("node") is None:
            raise MicroPythonUnavailable("node not found: install Node.js 20")
        if not RUNTIME_PKG.is_dir():
            raise MicroPythonUnavailable(
                f"MicroPython runtime missing at {RUNTIME_PKG}: run ./tools/test (npm ci in tools/js)"
            )
        self._proc: subprocess.Popen | None = None
        self._next_id = 0
        self._lock = threading.Lock()

    def _start(self) -> subprocess.Popen:
        if self._proc is None or self._proc.poll() is not None:
            self._proc = subprocess.Popen(
                ["node", str(RUNNER)],
                cwd=JS_DIR,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
        return self._proc

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        self._proc = None

    def run(
        self,
        code: str,
        files: dict[str, bytes] | None = None,
        *,
        firmware: bool = True,
        timeout: float = 30.0,
        heapsize: int = 2 * 1024 * 1024,
    ) -> Result:
        """Run `code` with the firmware (and `files`) loaded; raise MicroPythonError on error."""
        all_files = firmware_files() if firmware else {}
        all_files.update(files or {})
        with self._lock:
            proc = self._start()
            self._next_id += 1
            req = {
                "id": self._next_id,
                "code": code,
                "heapsize": heapsize,
                "files": {p: base64.b64encode(b).decode() for p, b in all_files.items()},
            }
            assert proc.stdin is not None and proc.stdout is not None
            proc.stdin.write((json.dumps(req) + "\n").encode())
            proc.stdin.flush()
            reply_line: list[bytes] = []
            reader = threading.Thread(target=lambda: reply_line.append(proc.stdout.readline()))
            reader.daemon = True
            reader.start()
            reader.join(timeout)
            timed_out = reader.is_alive()
            if timed_out or not reply_line or not reply_line[0]:
                stderr = b""
                self.close()
                if proc.stderr is not None:
                    stderr = proc.stderr.read() or b""
                if timed_out:
                    raise TimeoutError(f"MicroPython did not finish within {timeout} s")
                raise MicroPythonUnavailable("MicroPython runner died: " + stderr.decode(errors="replace"))
            reply = json.loads(reply_line[0])
        out = base64.b64decode(reply["stdout"])
        if not reply["ok"]:
            raise MicroPythonError(reply["error"] + "\n--- stdout ---\n" + out.decode(errors="replace"))
        return Result(out)


class CPython:
    """The same interface on CPython: a subprocess with firmware/ on sys.path."""

    def run(
        self,
        code: str,
        files: dict[str, bytes] | None = None,
        *,
        firmware: bool = True,
        timeout: float = 60.0,
        heapsize: int = 0,
    ) -> Result:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            for path, data in (files or {}).items():
                dest = Path(tmp) / path.lstrip("/")
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(data)
            env = dict(os.environ)
            paths = [tmp] + ([str(FIRMWARE)] if firmware else [])
            env["PYTHONPATH"] = os.pathsep.join(paths)
            proc = subprocess.run(
                [sys.executable, "-c", code],
                cwd=tmp,
                env=env,
                capture_output=True,
                timeout=timeout,
            )
        if proc.returncode != 0:
            raise AssertionError(proc.stderr.decode(errors="replace"))
        return Result(proc.stdout)
