"""Build hook only (the project is declared in pyproject.toml): ship the firmware, the virtual
board's Node side and the capskin_msgs definitions inside the wheel, under capskin/_shipped/, so
an installed capskin can replay, score, simulate, flash and publish ROS 2 types outside the
repository (capskin/paths.py finds them there)."""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
SHIPPED = {
    "firmware": sorted((ROOT / "firmware").glob("*.py")),
    "js": [ROOT / "tools" / "js" / n for n in ("bridge.mjs", "mp_runner.mjs", "vboard_glue.py")]
    + [ROOT / "tools" / "js" / n for n in ("package.json", "package-lock.json")],
    "ros2_msgs": sorted((ROOT / "ros2" / "capskin_msgs" / "msg").glob("*.msg")),  # capskin.ros2.cdr
}


class BuildWithFirmware(build_py):
    def run(self) -> None:
        super().run()
        if self.editable_mode:  # an editable install reads the checkout itself
            return
        for folder, files in SHIPPED.items():
            dest = Path(self.build_lib) / "capskin" / "_shipped" / folder
            dest.mkdir(parents=True, exist_ok=True)
            for f in files:
                shutil.copy2(f, dest / f.name)


setup(cmdclass={"build_py": BuildWithFirmware})
