"""Every command ends at once and quietly when its stdout's reader goes away (`| head`).

A real pipe: the test reads a few lines, closes its end, and the command must exit 0 with no
traceback and no "Broken pipe" on stderr, long before it would have finished its input.
"""

from __future__ import annotations

import subprocess
import sys

from support.recordings import write_recording

CLI = [sys.executable, "-m", "capskin"]


def _read_then_close(args: list[str], n_lines: int = 3) -> tuple[int, str, list[str]]:
    p = subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lines = [p.stdout.readline() for _ in range(n_lines)]
        p.stdout.close()  # the reader goes away, as `head` does
        rc = p.wait(timeout=120)
        err = p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
        p.stderr.close()
    return rc, err, lines


def _assert_quiet_exit(rc: int, err: str, lines: list[str]) -> None:
    assert all(line.startswith("{") for line in lines), (lines, err[-2000:])
    assert rc == 0, err[-2000:]
    assert "Traceback" not in err and "Broken pipe" not in err and "BrokenPipeError" not in err, err[-2000:]


def test_replay_mcap_into_a_closed_pipe(tmp_path):
    rec = write_recording(tmp_path / "run.mcap", n_frames=30000)  # 5 min at 100 Hz
    rc, err, lines = _read_then_close(["replay", str(rec), "--jsonl", "--no-progress"])
    _assert_quiet_exit(rc, err, lines)
    assert "failed" not in err  # no "output _Collect failed (4000 times)"


def test_replay_csv_into_a_closed_pipe(tmp_path):
    csv = tmp_path / "run.csv"
    rows = ["t,cap_s0,cap_s1,cap_s2,cap_s3,joint_j1,joint_j2"]
    rows += [f"{i * 0.01:.2f},20,20,20,20,0.1,0.2" for i in range(30000)]
    csv.write_text("\n".join(rows) + "\n")
    rc, err, lines = _read_then_close(["replay", str(csv), "--jsonl", "--no-progress"])
    _assert_quiet_exit(rc, err, lines)


def test_run_into_a_closed_pipe():
    # until Ctrl-C otherwise: it must stop because its reader left
    rc, err, lines = _read_then_close(["run", "--jsonl", "--no-status"])
    _assert_quiet_exit(rc, err, lines)


def test_replay_play_into_a_closed_pipe(tmp_path):
    rec = write_recording(tmp_path / "run.mcap", n_frames=3000)  # 30 s at rate 1: it must not wait for it
    rc, err, lines = _read_then_close(["replay", str(rec), "--play", "--jsonl", "--loop"])
    _assert_quiet_exit(rc, err, lines)


def test_sim_ends_when_the_reader_of_its_port_line_leaves():
    # `capskin sim | head -1`: the port is read, the reader leaves, the board must not run on
    p = subprocess.Popen(CLI + ["sim", "--fast"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = p.stdout.readline().strip()
        p.stdout.close()
        rc = p.wait(timeout=60)
        err = p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
        p.stderr.close()
    assert port.startswith("/dev/"), err[-2000:]
    assert rc == 0 and "Traceback" not in err, err[-2000:]
