"""The firmware's modules the Linux board uses, imported into CPython (namespaced, see paths.py)."""

from __future__ import annotations

from types import SimpleNamespace

from capskin.paths import import_firmware_module

MODULES = ("main", "board_config", "fdc2214_sim", "i2c_bus", "keys")


def firmware() -> SimpleNamespace:
    """`main`, `board_config`, `fdc2214_sim`, `i2c_bus`, `keys` as a namespace (imported once)."""
    return SimpleNamespace(**{name: import_firmware_module(name) for name in MODULES})
