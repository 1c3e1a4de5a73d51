"""Decisions streams round-trip through JSONL and CSV; the plot command writes PNGs."""

from __future__ import annotations

import numpy as np
from capskin.cli import main
from capskin.plot.figures import plot_stream
from capskin.record.decision_stream import read_stream, write_jsonl
from capskin.score.methods import LongTermAverage
from capskin.score.runner import run_method
from capskin.sim import scenarios
from capskin.sim.physics import record


def _stream(name: str = "fig13a"):
    src = scenarios.get(name, 0)
    tr = record(src, np.arange(0.0, 40.0, 0.15))
    return run_method(LongTermAverage(2), src, tr)


def test_jsonl_round_trip_keeps_decisions_joints_and_truth(tmp_path) -> None:
    s = _stream()
    write_jsonl(s, tmp_path / "run.jsonl")
    r = read_stream(tmp_path / "run.jsonl")
    assert r.sensors == s.sensors and r.joints == s.joints
    np.testing.assert_allclose(r.c_pf, s.c_pf)
    np.testing.assert_allclose(r.base_pf, s.base_pf)
    np.testing.assert_array_equal(r.contact, s.contact)
    np.testing.assert_array_equal(r.state, s.state)
    np.testing.assert_allclose(r.angles_at_decisions(), s.angles_rad)


def test_csv_gives_capacitance_and_pose_without_decisions(tmp_path) -> None:
    s = _stream()
    lines = ["t,cap_link1,cap_link2,joint_joint1"]
    lines += [f"{t},{c[0]},{c[1]},{a[0]}" for t, c, a in zip(s.t_s, s.c_pf, s.angles_rad, strict=True)]
    (tmp_path / "raw.csv").write_text("\n".join(lines) + "\n")
    r = read_stream(tmp_path / "raw.csv")
    assert not r.has_decisions and r.sensors == ("link1", "link2")
    files = plot_stream(r, tmp_path / "fig")
    assert len(files) == 4  # time and pose for each link


def test_plot_command_writes_time_and_pose_figures(tmp_path, capsys) -> None:
    write_jsonl(_stream(), tmp_path / "fig13a.jsonl")
    assert main(["plot", str(tmp_path / "fig13a.jsonl"), "--out", str(tmp_path / "out")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "out").glob("*.png"))
    assert pngs == [f"fig13a_link{k}_{kind}.png" for k in (1, 2) for kind in ("pose", "time")]
    assert all((tmp_path / "out" / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)


def test_plot_command_rejects_an_unknown_file_in_one_line(tmp_path, capsys) -> None:
    (tmp_path / "x.txt").write_text("hi")
    assert main(["plot", str(tmp_path / "x.txt"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown file type" in err


def test_plot_command_names_a_missing_file_once(tmp_path, capsys) -> None:
    missing = tmp_path / "missing.mcap"
    assert main(["plot", str(missing), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count(str(missing)) == 1 and "cannot read" in err and err.count("\n") == 1, err


def test_score_command_writes_the_table(tmp_path, capsys) -> None:
    out = tmp_path / "score.md"
    rc = main(["score", "--scenario", "fig12c", "--method", "fixed", "--method", "lta", "--out", str(out)])
    assert rc == 0
    text = out.read_text()
    assert "| fig12c | fixed |" in text and "| fig12c | lta |" in text
    assert capsys.readouterr().out == text
