"""Where the repository's non-package parts live (firmware, protocol), for the host to use."""

from __future__ import annotations

import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
FIRMWARE_DIR = REPO_ROOT / "firmware"
PROTOCOL_DIR = REPO_ROOT / "protocol"


def import_firmware_module(name: str):
    """Import a firmware module (e.g. `standstill`) under CPython, from FIRMWARE_DIR."""
    import importlib

    if str(FIRMWARE_DIR) not in sys.path:
        sys.path.append(str(FIRMWARE_DIR))
    return importlib.import_module(name)
