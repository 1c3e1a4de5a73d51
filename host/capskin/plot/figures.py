"""PNG figures like the paper's: Fig. 12 / 13 (a, b, d, e) capacitance, reference, thresholds
and detected states over time; Fig. 13 (c, f) capacitance against pose with the reference the
model gave at each pose (Agg backend: no screen needed)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from capskin.record.decision_stream import DecisionStream  # noqa: E402
from capskin.score.methods import MAX_OFFSET_PF, TOUCH_OFFSET_PF  # noqa: E402
from capskin.score.metrics import DETECT_LEVEL  # noqa: E402

MIN_SWEEP_RAD = 0.05  # a joint that moved less than this gives no pose figure


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "stream"


def _spans(ax, t_s: np.ndarray, mask: np.ndarray, color: str, label: str, alpha: float = 0.25) -> None:
    m = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])
    for n, (a, b) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        t_end = t_s[min(b, len(t_s) - 1)]
        ax.axvspan(t_s[a], t_end, color=color, alpha=alpha, lw=0, label=label if n == 0 else None)


def timeline_figure(stream: DecisionStream, k: int):
    """Fig. 12-style: c, reference, c_max and c_touch over time, detected states shaded; the lower
    panel has the levels and the time the method was unsure (grey). Time runs from the first
    sample (a recording's clock is host time since 1970)."""
    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=(9, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]}, constrained_layout=True
    )
    t = stream.t_s - stream.t_s[0] if stream.t_s.size else stream.t_s
    ax.plot(t, stream.c_pf[:, k], color="tab:blue", lw=1.0, label="capacitance")
    if stream.has_decisions:
        base = stream.base_pf[:, k]
        ax.plot(t, base, "--", color="tab:orange", lw=1.5, label="reference")
        ax.plot(t, base + MAX_OFFSET_PF, ":", color="tab:green", lw=1.0, label="c_max = base + 0.5 pF")
        ax.plot(t, base + TOUCH_OFFSET_PF, "-.", color="tab:red", lw=1.0, label="c_touch = base + 1.0 pF")
        _spans(ax, t, stream.contact[:, k], "tab:red", "contact (detected)")
        _spans(ax, t, (stream.proximity[:, k] >= DETECT_LEVEL) & ~stream.contact[:, k], "gold", "proximity")
        _spans(ax2, t, stream.unsure()[:, k], "0.6", "unsure", alpha=0.35)
        ax2.plot(t, stream.proximity[:, k], color="tab:green", lw=1.0, label="proximity level")
        ax2.step(
            t, stream.contact[:, k].astype(float), where="post", color="tab:red", lw=1.0, label="contact"
        )
    if stream.ref_pf is not None:
        ax.plot(t, stream.ref_pf[:, k], color="0.4", lw=0.8, label="true reference (sim)")
    if stream.state is not None:
        ax2.step(t, stream.state[:, k] / 2.0, where="post", color="0.4", lw=0.8, label="true state / 2")
    lo = np.nanpercentile(stream.c_pf[:, k], 0.5)
    hi = np.nanpercentile(stream.c_pf[:, k], 99.5)
    ax.set_ylim(lo - 0.3, max(hi, lo + 1.2) + 0.3)
    ax.set_ylabel("capacitance (pF)")
    ax.set_title(f"{stream.title}: {stream.sensors[k]}")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    if t.size:
        ax2.set_xlim(t[0], t[-1])
    ax2.set_ylim(-0.1, 1.1)
    ax2.set_xlabel("time since the first sample (s)")
    ax2.set_ylabel("level")
    if ax2.get_legend_handles_labels()[0]:
        ax2.legend(loc="upper left", fontsize=7, ncol=4)
    return fig


def timeline(stream: DecisionStream, k: int, path: Path) -> Path:
    """`timeline_figure` saved as a PNG."""
    fig = timeline_figure(stream, k)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def pose_figure(stream: DecisionStream, k: int):
    """Fig. 13 (c, f)-style: capacitance against the joint that moved most, and the reference;
    colour is time since the first sample (None if no joint moved)."""
    angles = stream.angles_at_decisions()
    if angles is None or not angles.size:
        return None
    spread = np.nanmax(angles, axis=0) - np.nanmin(angles, axis=0)
    j = int(np.nanargmax(spread))
    if spread[j] < MIN_SWEEP_RAD:
        return None
    a = np.degrees(angles[:, j])
    t = stream.t_s - stream.t_s[0]
    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    sc = ax.scatter(a, stream.c_pf[:, k], c=t, s=4, cmap="viridis", label="capacitance")
    fig.colorbar(sc, ax=ax, label="time since the first sample (s)")
    if stream.has_decisions:
        ax.scatter(a, stream.base_pf[:, k], s=2, color="k", label="reference in use (model)")
        c = stream.contact[:, k]
        ax.scatter(a[c], stream.c_pf[c, k], s=10, marker="x", color="tab:red", label="contact (detected)")
    if stream.ref_pf is not None:
        ax.scatter(a, stream.ref_pf[:, k], s=1, color="0.55", zorder=3, label="true reference (sim)")
    lo = np.nanpercentile(stream.c_pf[:, k], 0.5)
    hi = np.nanpercentile(stream.c_pf[:, k], 99.5)
    ax.set_ylim(lo - 0.3, hi + 0.3)
    ax.set_xlabel(f"{stream.joints[j]} (deg)")
    ax.set_ylabel("capacitance (pF)")
    ax.set_title(f"{stream.title}: {stream.sensors[k]} against pose")
    ax.legend(loc="upper left", fontsize=7, markerscale=2)
    return fig


def pose(stream: DecisionStream, k: int, path: Path) -> Path | None:
    """`pose_figure` saved as a PNG (None and no file if no joint moved)."""
    fig = pose_figure(stream, k)
    if fig is None:
        return None
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_stream(stream: DecisionStream, out_dir: str | Path) -> list[Path]:
    """All figures for a stream into out_dir (created); returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = _slug(stream.title)
    written: list[Path] = []
    for k, name in enumerate(stream.sensors):
        written.append(timeline(stream, k, out / f"{stem}_{_slug(name)}_time.png"))
        p = pose(stream, k, out / f"{stem}_{_slug(name)}_pose.png")
        if p is not None:
            written.append(p)
    return written
