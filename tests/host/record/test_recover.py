"""`capskin recover`: any cut of a recording becomes a complete file with exactly the messages the
tolerant reader finds in the cut, readable by the official `mcap` reader's default API; a foreign
MCAP given to replay says so and exits non-zero."""

from __future__ import annotations

import subprocess
import sys

import pytest
from capskin.record.mcap_reader import RecordingError, read_recording
from capskin.record.mcap_writer import Recorder
from capskin.record.recover import recover
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import Writer

CLI = [sys.executable, "-m", "capskin"]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "full.mcap"
    t = [0.0]
    rec = Recorder(path, flush_s=0.05, chunk_kb=4, clock=lambda: t[0])
    rec.metadata("run", {"config_toml": ""})
    for i in range(2000):
        t[0] = i * 0.01
        rec.write_bytes("/capskin/b0/device", bytes([0xA2, 0, 1, 1, 2]) + i.to_bytes(2, "big"), i * 10**7)
        rec.write_json("/capskin/decisions", {"timestamp": i * 0.01, "t": i * 0.01, "sensors": {}}, i * 10**7)
    rec.close()
    return path.read_bytes()


def _official(path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.0))
def test_any_cut_recovers_to_what_the_tolerant_reader_reads(tmp_path_factory, recording, frac):
    d = tmp_path_factory.mktemp("cut")
    cut = d / "cut.mcap"
    cut.write_bytes(recording[: max(8, int(len(recording) * frac))])
    _, tolerant = read_recording(cut)
    r = recover(cut)
    assert r.path == d / "cut.recovered.mcap" and r.n_messages == len(tolerant)
    assert _official(r.path) == [(m.topic, m.log_time_ns, m.data) for m in tolerant]
    info, again = read_recording(r.path)
    assert not info.truncated and info.metadata.get("run") == {"config_toml": ""} or not tolerant


def test_recover_refuses_what_is_not_mcap_and_never_overwrites_the_source(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        recover(bad)
    assert not (tmp_path / "x.recovered.mcap").exists()
    r = subprocess.run(CLI + ["recover", str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "not an MCAP file" in r.stderr
    good = tmp_path / "g.mcap"
    Recorder(good).close()
    with pytest.raises(RecordingError, match="must not be the recording itself"):
        recover(good, good)


def test_foreign_mcap_with_config_says_so_and_exits_non_zero(tmp_path):
    foreign = tmp_path / "other.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/tf", "json", sid)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    cfg = tmp_path / "c.toml"
    cfg.write_text(subprocess.run(CLI + ["config", "--example"], capture_output=True, text=True).stdout)
    r = subprocess.run(
        CLI + ["replay", str(foreign), "--config", str(cfg), "--no-progress"], capture_output=True, text=True
    )
    assert r.returncode == 1 and "no capskin device frames" in r.stderr and "/tf" in r.stderr
