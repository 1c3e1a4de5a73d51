"""./tools/demo end to end (shortened with --seconds): `capskin run` on the virtual board, MCAP, PNGs."""

from __future__ import annotations

import os
import subprocess

import matplotlib.image as mpimg
from capskin.paths import REPO_ROOT
from capskin.record.decision_stream import read_stream
from capskin.record.mcap_reader import read_recording


def test_demo_records_and_draws_the_figures(tmp_path):
    out = tmp_path / "demo"
    env = dict(os.environ, CAPSKIN_DEMO_OUT=str(out))
    r = subprocess.run(
        [str(REPO_ROOT / "tools" / "demo"), "--seconds", "9", "--seed", "1"],
        capture_output=True,
        text=True,
        timeout=240,
        env=env,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    rec = out / "demo.mcap"
    assert f"recording: {rec}" in r.stdout
    assert "board0 up" in r.stderr and "link1:" in r.stderr  # the status line, per link
    info, msgs = read_recording(rec)
    assert not info.truncated and info.metadata["board:board0"]["fw_version"] == "0.1.0"
    decisions = [m.json() for m in msgs if m.topic == "/capskin/decisions"]
    assert len(decisions) > 300
    assert any(d["sensors"]["link1"]["contact"] for d in decisions)
    stream = read_stream(rec)  # what the plot room reads: decisions and joints
    assert stream.sensors == ("link1", "link2") and stream.joints == ("joint1",)
    assert stream.contact[:, 0].any()
    pngs = sorted(out.glob("figures/*.png"))
    assert {p.name for p in pngs} >= {"demo_link1_time.png", "demo_link2_time.png"}
    for p in pngs:
        assert str(p) in r.stdout
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200 and img.std() > 0.01
