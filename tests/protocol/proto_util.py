"""Shared helpers for the protocol tests: the vectors, the CDDL, the firmware wire module on CPython."""

from __future__ import annotations

import json
from functools import cache
from typing import Any

import pycddl
from capskin.paths import PROTOCOL_DIR, import_firmware_module

VECTORS_DIR = PROTOCOL_DIR / "vectors"
CDDL_PATH = PROTOCOL_DIR / "capskin-v1.cddl"


def load_vectors(name: str) -> list[dict[str, Any]]:
    return json.loads((VECTORS_DIR / f"{name}.json").read_text())


@cache
def cddl_for(rule: str) -> pycddl.Schema:
    """The CDDL with one message's rule as its root (test_proto_cddl.py checks the file's own root)."""
    return pycddl.Schema(f"root = {rule}\n" + CDDL_PATH.read_text())


def cddl_rule(type_name: str) -> str:
    return type_name.replace("_", "-")


def fw_wire():
    """firmware/wire.py imported on CPython."""
    return import_firmware_module("wire")
