"""What goes onto the board: firmware/ compiled to .mpy for the board's MicroPython, with hashes.

main.py (and boot.py) stay source, because MicroPython only runs those names as .py; every other
module is bytecode from mpy-cross, which loads faster and needs less RAM than compiling on the
board. The board's mpy version must be the one mpy-cross emits, or imports fail on the board.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from capskin.flash.board import BoardInfo, FlashError
from capskin.paths import FIRMWARE_DIR

MIN_VERSION = (1, 23, 0)  # first release with mpy v6.3, what the pinned mpy-cross 1.27 emits
MPY_VERSION = (6, 3)
SOURCE_ONLY = ("main.py", "boot.py")
MANIFEST = "capskin_manifest.json"
CONFIG_PATH = "/capskin_board.json"


@dataclass(frozen=True)
class Item:
    """One file to install: its path on the board, bytes, and SHA-256 (hex)."""

    dest: str
    data: bytes
    source: str

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.data).hexdigest()


def check_board(info: BoardInfo) -> None:
    """Refuse a MicroPython the firmware's .mpy files would not load on."""
    if info.version < MIN_VERSION or info.mpy_version != MPY_VERSION:
        have = ".".join(map(str, info.mpy_version))
        raise FlashError(
            f"unsupported MicroPython {info.version_text} (mpy v{have}) on the board: capskin needs "
            f"MicroPython {'.'.join(map(str, MIN_VERSION))} or newer with mpy v6.3; "
            "update the board's MicroPython (https://micropython.org/download/)"
        )


def check_space(items: list[Item], info: BoardInfo, margin_bytes: int = 16384) -> None:
    """Staging keeps the old firmware until the switch, so the new files must fit beside it."""
    need = sum(len(i.data) for i in items) + margin_bytes
    if 0 <= info.free_bytes < need:
        raise FlashError(
            f"not enough flash: the new firmware needs {need} bytes free (with a {margin_bytes} byte "
            f"margin), the board has {info.free_bytes}; delete files on it (mpremote fs rm) and retry"
        )


def mpy_cross(source: Path, arch: str | None) -> bytes:
    """Compile one module with the pinned mpy-cross; FlashError with its message if it fails."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / (source.stem + ".mpy")
        cmd = [sys.executable, "-m", "mpy_cross", "-O1", "-s", source.name, "-o", str(out), str(source)]
        if arch:
            cmd[3:3] = [f"-march={arch}"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        if proc.returncode != 0:
            raise FlashError(f"mpy-cross failed on {source}: {proc.stderr.strip() or proc.stdout.strip()}")
        return out.read_bytes()


def build(info: BoardInfo | None, firmware_dir: Path = FIRMWARE_DIR) -> list[Item]:
    """Every firmware file as it will be on the board, main.py last (it is switched in last)."""
    sources = sorted(p for p in firmware_dir.glob("*.py"))
    if not any(p.name == "main.py" for p in sources):
        raise FlashError(f"{firmware_dir}/main.py not found: nothing would boot")
    arch = info.arch if info is not None else None
    items = []
    for path in sources:
        if path.name in SOURCE_ONLY:
            items.append(Item("/" + path.name, path.read_bytes(), str(path)))
        else:
            items.append(Item("/" + path.stem + ".mpy", mpy_cross(path, arch), str(path)))
    items.sort(key=lambda i: i.dest == "/main.py")
    return items


def firmware_version(firmware_dir: Path = FIRMWARE_DIR) -> str:
    """FIRMWARE_VERSION from capskin_version.py, read as text (no import of firmware code)."""
    for line in (firmware_dir / "capskin_version.py").read_text().splitlines():
        if line.startswith("FIRMWARE_VERSION"):
            return line.split("=", 1)[1].strip().strip("\"'")
    raise FlashError(f"FIRMWARE_VERSION not found in {firmware_dir}/capskin_version.py")
