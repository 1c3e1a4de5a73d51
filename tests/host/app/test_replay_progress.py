"""Replay's progress counts what it reads in the unit of its total, so a whole file ends at 100 %."""

from __future__ import annotations

import os

from capskin.cli import main
from support.recordings import write_recording


def test_mcap_progress_is_bytes_of_bytes_and_ends_at_100(tmp_path, capsys):
    rec = write_recording(tmp_path / "run.mcap", n_frames=3000)
    size = os.path.getsize(rec)
    assert main(["replay", str(rec)]) == 0
    err = capsys.readouterr().err
    assert "100%" in err and f"{size}/{size} bytes" in err, err


def test_csv_progress_is_lines_of_lines(tmp_path, capsys):
    f = tmp_path / "run.csv"
    rows = ["t,cap_s0,joint_j1"] + [f"{k * 0.01:.2f},20.0,0.1" for k in range(1000)]
    f.write_text("\n".join(rows) + "\n")
    assert main(["replay", str(f)]) == 0
    err = capsys.readouterr().err
    assert "100%" in err and "1001/1001 lines" in err, err
