"""The firmware's modules imported into CPython, checked to be this repository's `firmware/`."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType, SimpleNamespace

from capskin.paths import FIRMWARE_DIR, import_firmware_module

MODULES = ("main", "board_config", "fdc2214_sim", "i2c_bus", "keys")


def firmware() -> SimpleNamespace:
    """`main`, `board_config`, `fdc2214_sim`, `i2c_bus`, `keys` as a namespace (imported once).

    The firmware imports its modules by bare name (`import keys`); another module of the same
    name imported first would be used instead, so that is refused with the path of the impostor."""
    mods: dict[str, ModuleType] = {}
    for name in MODULES:
        mod = import_firmware_module(name)
        where = Path(getattr(mod, "__file__", "") or "").resolve()
        if where.parent != FIRMWARE_DIR.resolve():
            raise ImportError(f"module {name!r} comes from {where}, not from {FIRMWARE_DIR}")
        mods[name] = mod
    return SimpleNamespace(**mods)
