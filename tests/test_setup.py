"""The set-up script stops with one clear line when a required tool is missing."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from support.micropython import ROOT

TOOLS = ["bash", "dirname", "cat", "sha256sum", "cut", "python3", "env"]


def _path_without(tmp_path: Path, missing: set[str]) -> str:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in TOOLS + ["node", "npm"]:
        if tool in missing:
            continue
        found = shutil.which(tool)
        assert found, f"{tool} needed for this test"
        (bin_dir / tool).symlink_to(found)
    return str(bin_dir)


@pytest.mark.parametrize("tool, advice", [("node", "Node.js 20"), ("npm", "npm")])
def test_missing_tool_is_named_in_one_line(tmp_path, tool, advice):
    env = dict(os.environ, PATH=_path_without(tmp_path, {tool}))
    proc = subprocess.run(
        ["bash", str(ROOT / "tools" / "setup-env")], env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert f"'{tool}' not found" in lines[0] and advice in lines[0]


def test_second_run_installs_nothing(tmp_path):
    proc = subprocess.run(
        ["bash", str(ROOT / "tools" / "setup-env")], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    assert "installing" not in proc.stderr
