"""The virtual board's Node side: bridge.mjs and the pinned MicroPython WebAssembly runtime.

In a checkout it is `tools/js/` (./tools/setup-env runs `npm ci` there). An installed capskin
carries the same files (capskin/_shipped/js/) without node_modules: on first use they are copied
to a cache folder named by the lock file's hash and `npm ci` installs the pinned runtime there,
once (it needs npm and the npm registry that one time).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

from capskin.paths import INSTALLED, JS_SOURCE_DIR

RUNTIME = Path("node_modules") / "@micropython" / "micropython-webassembly-pyscript"
FILES = ("bridge.mjs", "mp_runner.mjs", "vboard_glue.py", "package.json", "package-lock.json")


class JsRuntimeError(RuntimeError):
    """The Node side cannot be found or installed; the message says what to do."""


def cache_root() -> Path:
    base = os.environ.get("CAPSKIN_CACHE") or os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "capskin"


def js_runtime_dir(source: Path = JS_SOURCE_DIR, installed: bool = INSTALLED) -> Path:
    """A folder with bridge.mjs and the runtime installed; installs it from `source` if needed."""
    if not installed:
        if not (source / RUNTIME).is_dir():
            raise JsRuntimeError(f"MicroPython runtime missing at {source / RUNTIME}: run ./tools/setup-env")
        return source
    lock = (source / "package-lock.json").read_bytes()
    target = cache_root() / f"js-{hashlib.sha256(lock).hexdigest()[:16]}"
    if (target / RUNTIME).is_dir():
        return target
    npm = shutil.which("npm")
    if npm is None:
        raise JsRuntimeError("the virtual board needs the MicroPython runtime: install Node.js 20 and npm")
    target.mkdir(parents=True, exist_ok=True)
    for name in FILES:
        shutil.copy2(source / name, target / name)
    print(f"capskin: installing the pinned MicroPython runtime (npm ci) into {target}", file=sys.stderr)
    proc = subprocess.run(
        [npm, "ci", "--no-audit", "--no-fund", "--silent"], cwd=target, capture_output=True, text=True
    )
    if proc.returncode != 0 or not (target / RUNTIME).is_dir():
        raise JsRuntimeError(f"npm ci in {target} failed: {(proc.stderr or proc.stdout).strip()[-500:]}")
    return target
