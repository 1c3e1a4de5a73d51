"""CSV replay through OfflinePipeline (the firmware's standstill code in process): a contact is
detected, a malformed row is reported with its line number, --on-error stop vs continue."""

from __future__ import annotations

import json

import pytest
from capskin.cli import main

PERIOD_S = 0.01


def _csv(path, bad_line: int | None = None, bad_text: str = "abc") -> None:
    """4 s at 10 ms; s0 touched (+2 pF) from 2.5 s to 3.0 s; joints still. `bad_line` is 1-based."""
    lines = ["# capskin replay test", "t,cap_s0,cap_s1,cap_s2,cap_s3,joint_j1,joint_j2"]
    for k in range(400):
        t = k * PERIOD_S
        c0 = 22.0 if 2.5 <= t < 3.0 else 20.0
        lines.append(f"{t:.2f},{c0},20.5,21.0,19.5,0.1,-0.2")
    if bad_line is not None:
        lines[bad_line - 1] = lines[bad_line - 1].replace(",20.5,", f",{bad_text},")
    path.write_text("\n".join(lines) + "\n")


def _replay(capsys, path, *extra):
    rc = main(["replay", str(path), "--jsonl", "--no-progress", *extra])
    cap = capsys.readouterr()
    return rc, [json.loads(x) for x in cap.out.splitlines()], cap.err


def test_csv_replay_detects_the_contact(tmp_path, capsys):
    f = tmp_path / "touch.csv"
    _csv(f)
    rc, out, err = _replay(capsys, f)
    assert rc == 0, err
    assert len(out) == 400 and out[0]["t"] == 0.0 and set(out[0]["sensors"]) == {"s0", "s1", "s2", "s3"}
    touched = [m["t"] for m in out if m["sensors"]["s0"]["contact"]]
    assert touched and 2.5 <= touched[0] < 2.6 and touched[-1] < 3.1  # debounce: a few samples late
    assert not any(m["sensors"]["s1"]["contact"] for m in out)
    before = [m for m in out if 1.5 < m["t"] < 2.4]
    assert all(m["sensors"]["s0"]["base"] == pytest.approx(20.0, abs=0.01) for m in before)
    assert all(m["sensors"]["s1"]["c"] == pytest.approx(20.5) for m in out)
    assert all(m["sensors"]["s0"]["degraded"] is False for m in before)


@pytest.mark.parametrize("bad_text", ["abc", "", "nan(", "1e999x"])
def test_malformed_row_stops_with_its_line_number(tmp_path, capsys, bad_text):
    f = tmp_path / "bad.csv"
    _csv(f, bad_line=53, bad_text=bad_text)
    rc, out, err = _replay(capsys, f)
    assert rc == 1
    assert f"{f}:53: column cap_s1:" in err and "is not a number" in err
    assert len(out) == 50  # lines 3..52: everything before the bad row, nothing after


def test_malformed_row_is_reported_and_skipped_with_continue(tmp_path, capsys):
    f = tmp_path / "bad.csv"
    _csv(f, bad_line=53)
    rc, out, err = _replay(capsys, f, "--on-error", "continue")
    assert rc == 0
    assert f"{f}:53: column cap_s1: 'abc' is not a number" in err
    assert len(out) == 399  # all rows but the bad one
    assert any(m["sensors"]["s0"]["contact"] for m in out)


def test_csv_replay_uses_the_configured_joint_ranges_and_model_settings(tmp_path, capsys, monkeypatch):
    """[joints] range_rad and every [model] field reach the offline pipeline (prox_debounce here),
    while settle_s still follows the device window unless set."""
    from capskin.config import default_config, dumps_config
    from capskin.pipeline import offline

    seen = {}
    real = offline.OfflinePipeline

    class Spy(real):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            seen["lo"] = self.fusion.bank.basis.lo_rad.tolist()
            seen["prox_debounce"] = self.fusion.config.prox_debounce
            seen["settle_s"] = self.fusion.config.settle_s

    monkeypatch.setattr(offline, "OfflinePipeline", Spy)
    text = dumps_config(default_config()).replace("names = []", 'names = ["j1", "j2"]')
    text = text.replace("[model]", "[model]\nprox_debounce = 3")
    text = text.replace('file = ""', 'file = ""\nrange_rad = [[-1.0, 1.0], [-2.0, 2.0]]')
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    f = tmp_path / "touch.csv"
    _csv(f)
    rc, out, err = _replay(capsys, f, "--config", str(cfg))
    assert rc == 0, err
    assert seen == {"lo": [-1.0, -2.0], "prox_debounce": 3, "settle_s": pytest.approx(15.5)}


def _csv_columns(path, header: str, period_s: float, n: int = 400) -> None:
    """`header` columns after t; every cap at 20 pF, the first touched (+2 pF) for the middle fifth."""
    cols = header.split(",")
    lines = ["t," + header]
    for k in range(n):
        row = []
        for i, c in enumerate(cols):
            touched = i == 0 and 2 * n // 5 <= k < 3 * n // 5
            row.append("0.1" if c.startswith("joint_") else ("22.0" if touched else "20.0"))
        lines.append(f"{k * period_s:.4f}," + ",".join(row))
    path.write_text("\n".join(lines) + "\n")


def test_without_config_the_header_names_sensors_and_joints(tmp_path, capsys):
    f = tmp_path / "links.csv"
    _csv_columns(f, "cap_link1,cap_link2,joint_j1", PERIOD_S)
    rc, out, err = _replay(capsys, f)
    assert rc == 0, err
    assert set(out[0]["sensors"]) == {"link1", "link2"}
    assert all(m["sensors"]["link2"]["c"] == pytest.approx(20.0) for m in out)  # not null
    assert not any(m["sensors"]["link2"]["degraded"] for m in out[200:])
    assert any(m["sensors"]["link1"]["contact"] for m in out)
    assert "sensors link1, link2 and joints j1 from the header" in err
    assert "sample period 10 ms from the timestamps" in err


def test_a_config_that_does_not_match_the_file_names_the_missing_columns(tmp_path, capsys):
    from capskin.config import default_config, dumps_config

    cfg = tmp_path / "c.toml"
    cfg.write_text(dumps_config(default_config()))
    f = tmp_path / "links.csv"
    _csv_columns(f, "cap_link1,cap_s1,joint_j1", PERIOD_S)
    rc, out, err = _replay(capsys, f, "--config", str(cfg))
    assert rc == 1 and out == []
    assert "no column cap_s0, cap_s2, cap_s3, joint_j2" in err
    assert "the file has cap_link1, cap_s1, joint_j1" in err


@pytest.mark.parametrize("with_config", [False, True])
def test_time_based_parameters_follow_the_files_period(tmp_path, capsys, monkeypatch, with_config):
    """A file sampled at the paper's 0.15 s: the window step, gamma_s/epsilon_s and settle_s are in
    samples of 0.15 s, also when the config's period_us says 10 ms (said on stderr)."""
    from capskin.config import default_config, dumps_config
    from capskin.pipeline import offline

    seen = {}
    real = offline.OfflinePipeline

    class Spy(real):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            seen["period_us"] = self.trackers[0].period_us
            seen["settle_s"] = self.fusion.config.settle_s

    monkeypatch.setattr(offline, "OfflinePipeline", Spy)
    f = tmp_path / "paper.csv"
    _csv_columns(f, "cap_s0,cap_s1,cap_s2,cap_s3,joint_j1,joint_j2", 0.15, n=200)
    extra = []
    if with_config:
        cfg = tmp_path / "c.toml"
        cfg.write_text(dumps_config(default_config()))
        extra = ["--config", str(cfg)]
    rc, out, err = _replay(capsys, f, *extra)
    assert rc == 0, err
    assert seen["period_us"] == 150000
    assert seen["settle_s"] == pytest.approx(100 * 0.15 + 0.5)  # n = 100 entries, one per sample
    assert ("period_us = 10000: time-based parameters follow the file" in err) == with_config
    assert ("sample period 150 ms from the timestamps" in err) == (not with_config)


def test_without_config_a_header_without_joints_is_refused_in_one_line(tmp_path, capsys):
    f = tmp_path / "nojoints.csv"
    _csv_columns(f, "cap_a,cap_b", PERIOD_S, n=10)
    rc, out, err = _replay(capsys, f)
    assert rc == 1 and out == []
    assert err.count("\n") == 1 and f"{f}:1: header has no joint_<name> column" in err
