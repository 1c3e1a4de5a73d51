"""`capskin plot` on a real recording: `capskin run --record` against the daemon room's fake board,
fed by the skin simulator (a hand touching Link2 while the joint sweeps), then the PNGs."""

from __future__ import annotations

import numpy as np
from capskin.cli import main
from capskin.plot.figures import plot_stream, pose_figure, timeline_figure
from capskin.record.decision_stream import read_stream
from capskin.sim.physics import SkinSource
from capskin.sim.physics_paths import approach_touch, joint_path, sweep
from capskin.sim.physics_world import two_link_one_joint
from capskin.sim.scenarios_base import paper_world
from support.fake_board import FakeBoard

RUN_S = 3.0
CONFIG = """
[[boards]]
name = "board0"
port = "{url}"
[[boards.sensors]]
name = "link1"
channel = 0
[[boards.sensors]]
name = "link2"
channel = 1
[joints]
source = "board"
names = ["joint1"]
[outputs]
status = false
"""


def _source() -> SkinSource:
    return SkinSource(
        "mcap_test",
        two_link_one_joint(),
        paper_world(),
        [joint_path(sweep(0.3, 60.0, -0.6, 0.6, 2.0, 0.0))],
        [approach_touch("link2", 0.8, 0.4, 1.0, retreat_s=0.3, from_mm=60.0)],
        period_s=0.01,
        duration_s=60.0,
    )


def test_plot_a_daemon_recording(tmp_path, capsys) -> None:
    src = _source()
    rec, cfg = tmp_path / "run.mcap", tmp_path / "capskin.toml"
    with FakeBoard(lambda t: src.sample(t).c_pf, n_channels=2, joints=src.angles_rad) as fb:
        cfg.write_text(CONFIG.format(url=fb.url))
        assert main(["run", "--config", str(cfg), "--record", str(rec), "--seconds", str(RUN_S)]) == 0
    stream = read_stream(rec)
    assert stream.sensors == ("link1", "link2") and stream.joints == ("joint1",)
    span_s = stream.t_s[-1] - stream.t_s[0]
    assert RUN_S - 1.0 < span_s < RUN_S + 0.5  # host clock, ~100 decisions/s
    assert len(stream.t_s) > 100 * (RUN_S - 1.0)
    assert np.ptp(stream.angles_at_decisions()[:, 0]) > 0.5  # the sweep made it into the recording
    assert stream.contact[:, 1].any() and not stream.contact[:, 0].any()  # the touch was on Link2

    capsys.readouterr()
    assert main(["plot", str(rec), "--out", str(tmp_path / "fig")]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(p.rsplit("/", 1)[1] for p in printed) == [
        f"run_link{k}_{kind}.png" for k in (1, 2) for kind in ("pose", "time")
    ]
    assert all(open(p, "rb").read(4) == b"\x89PNG" for p in printed)
    fig = timeline_figure(stream, 1)  # what the PNG shows, asserted on the figure itself
    top, bottom = fig.axes[:2]
    lo, hi = bottom.get_xlim()
    assert lo == 0.0 and abs(hi - span_s) < 1e-6  # time from the first sample, not since 1970
    labels = top.get_legend_handles_labels()[1]
    assert {"capacitance", "reference", "contact (detected)"} <= set(labels)
    assert len(plot_stream(stream, tmp_path / "again")) == 4
    colour = pose_figure(stream, 1).axes[0].collections[0].get_array()  # time of each point
    assert np.allclose(colour, stream.t_s - stream.t_s[0]) and colour.max() < 3600  # not since 1970
