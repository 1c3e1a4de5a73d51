"""The board file a Linux board runs: a JSON file, or the firmware's defaults on one smbus2 bus.

    linux_board_file(1)                 # defaults, the chip on /dev/i2c-1
    board_file_for("/dev/i2c-1")        # the same, from a `linux:` port or --bus
    board_file_for("/etc/capskin/capskin_board.json")

The dict is what the App validates itself (bad fields become `fault config` frames, as on a
microcontroller); only a file that cannot be read or is not a JSON object is refused here.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from capskin.linuxboard.firmware import firmware

_DEV_RE = re.compile(r"^/dev/i2c-(\d{1,3})$")


def linux_board_file(bus_id: int = 1) -> dict[str, Any]:
    """The firmware's default board file with its bus on /dev/i2c-<bus_id> through smbus2."""
    cfg = firmware().board_config.defaults()
    cfg["buses"] = [{"kind": "smbus2", "id": bus_id}]
    return cfg


def board_file_for(spec: str) -> dict[str, Any]:
    """The board file a `linux:` port names (ValueError naming the problem)."""
    m = _DEV_RE.match(spec)
    if m:
        return linux_board_file(int(m.group(1)))
    path = Path(spec)
    try:
        obj = json.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"{spec}: {exc.strerror or exc}") from exc
    except ValueError as exc:
        raise ValueError(f"{spec}: not valid JSON ({exc})") from exc
    if not isinstance(obj, dict):
        raise ValueError(f"{spec}: expected a JSON object")
    return obj
