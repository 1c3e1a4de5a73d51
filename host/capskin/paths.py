"""Where the firmware and the virtual board's Node side are, and the host's way into firmware code.

In a checkout they are the repository's `firmware/` and `tools/js/`; in an installed wheel the
build copied them into `capskin/_shipped/` (setup.py), so `pip install .` or `pipx install .`
gives a capskin whose replay, score, sim and flash work outside the repository.

`import_firmware_module("standstill")` imports a firmware file under the namespaced name
`capskin._firmware.standstill`, never on `sys.path`: the firmware imports its siblings by bare
name (`import keys`, as on a board), and those imports are resolved to the same namespaced
modules by the `__import__` of the firmware modules' own builtins. No bare `keys` or `main`
becomes a module of the host process, and no other module of that name can stand in for one.
"""

from __future__ import annotations

import builtins
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

_HERE = Path(__file__).resolve().parent
SHIPPED_DIR = _HERE / "_shipped"
INSTALLED = (SHIPPED_DIR / "firmware" / "main.py").is_file()
REPO_ROOT = _HERE.parents[1]  # a checkout's root (meaningless in an installed wheel)
FIRMWARE_DIR = SHIPPED_DIR / "firmware" if INSTALLED else REPO_ROOT / "firmware"
JS_SOURCE_DIR = SHIPPED_DIR / "js" if INSTALLED else REPO_ROOT / "tools" / "js"
PROTOCOL_DIR = REPO_ROOT / "protocol"
ROS2_MSG_DIR = SHIPPED_DIR / "ros2_msgs" if INSTALLED else REPO_ROOT / "ros2" / "capskin_msgs" / "msg"
FIRMWARE_NAMESPACE = "capskin._firmware"


def firmware_names() -> frozenset[str]:
    """The module names a firmware file may import its siblings by."""
    return frozenset(p.stem for p in FIRMWARE_DIR.glob("*.py"))


def import_firmware_module(name: str) -> ModuleType:
    """Import firmware module `name` (e.g. "standstill") under CPython, once, namespaced."""
    full = f"{FIRMWARE_NAMESPACE}.{name}"
    mod = sys.modules.get(full)
    if mod is not None:
        return mod
    path = FIRMWARE_DIR / f"{name}.py"
    if not path.is_file():
        raise ModuleNotFoundError(f"no firmware module {name!r} in {FIRMWARE_DIR}", name=name)
    spec = importlib.util.spec_from_file_location(full, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    mod.__dict__["__builtins__"] = _FIRMWARE_BUILTINS  # exec keeps a given __builtins__
    sys.modules[full] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[full]
        raise
    return mod


def _firmware_import(name, globals=None, locals=None, fromlist=(), level=0):  # noqa: A002 - __import__'s
    """`__import__` inside firmware modules: a sibling's bare name is its namespaced module."""
    if level == 0 and name in _NAMES:
        return import_firmware_module(name)
    return builtins.__import__(name, globals, locals, fromlist, level)


_NAMES = firmware_names()
_FIRMWARE_BUILTINS = dict(builtins.__dict__, __import__=_firmware_import)
