"""The virtual board's REPL through its pty: the real mpremote CLI and plain pyserial, as on a board."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial
from capskin.sim.virtual_board import VirtualBoard

MPREMOTE = [sys.executable, "-m", "mpremote"]


def mpremote(port: str, *args: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*MPREMOTE, "connect", port, *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture
def blank_board():
    """A board with no main.py: it boots to the REPL."""
    board = VirtualBoard(files={"/boot_note.txt": b"blank\n"})
    board.start()
    yield board
    board.stop()


def test_friendly_repl_evaluates_over_the_pty(blank_board):
    blank_board.wait_for_mode("repl")
    with serial.serial_for_url(blank_board.port, timeout=2) as ser:
        ser.write(b"\r\n6*7\r\n")
        deadline, got = time.monotonic() + 5, b""
        while b"42" not in got and time.monotonic() < deadline:
            got += ser.read(ser.in_waiting or 1)
    assert b"42" in got, got


def test_mpremote_exec_eval_and_platform(blank_board):
    r = mpremote(blank_board.port, "exec", "import sys; print(sys.platform, sys.implementation.name)")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "webassembly micropython"
    r = mpremote(blank_board.port, "eval", "sum(range(10))")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "45"


def test_mpremote_copies_a_file_and_runs_it(blank_board, tmp_path: Path):
    src = tmp_path / "greet.py"
    src.write_text("def greet(n):\n    return 'hello ' * n\nprint('loaded', 3 * 14)\n")
    port = blank_board.port
    # A copy into a missing directory fails with the errno mpremote knows (ENOENT), not a crash.
    r = mpremote(port, "fs", "cp", str(src), ":/lib/greet.py")
    assert r.returncode != 0 and "No such file or directory" in r.stderr
    r = mpremote(port, "fs", "mkdir", ":/lib", "+", "fs", "cp", str(src), ":/lib/greet.py")
    assert r.returncode == 0, r.stderr
    r = mpremote(port, "fs", "sha256sum", ":/lib/greet.py")
    assert r.returncode == 0, r.stderr
    assert hashlib.sha256(src.read_bytes()).hexdigest() in r.stdout
    r = mpremote(port, "exec", "import greet; print(greet.greet(2))")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["loaded 42", "hello hello "]
    back = tmp_path / "back.py"
    r = mpremote(port, "fs", "cp", ":/lib/greet.py", str(back))
    assert r.returncode == 0, r.stderr
    assert back.read_bytes() == src.read_bytes()


def test_mpremote_fs_ls_shows_file_sizes(blank_board, tmp_path: Path):
    """As on a board's littlefs/FAT: `fs ls` prints each file's size (directories 0)."""
    src = tmp_path / "data.bin"
    src.write_bytes(b"x" * 1234)
    r = mpremote(blank_board.port, "fs", "mkdir", ":/lib", "+", "fs", "cp", str(src), ":/lib/data.bin")
    assert r.returncode == 0, r.stderr
    r = mpremote(blank_board.port, "fs", "ls", ":/")
    assert r.returncode == 0, r.stderr
    sizes = {line.split()[1]: int(line.split()[0]) for line in r.stdout.splitlines()[1:] if line.strip()}
    assert sizes["boot_note.txt"] == len(b"blank\n") and sizes["lib/"] == 0, r.stdout
    r = mpremote(blank_board.port, "fs", "ls", ":/lib")
    assert "1234 data.bin" in " ".join(r.stdout.split()), r.stdout
    r = mpremote(blank_board.port, "exec", "import os; print(sorted(e[3] for e in os.ilistdir('lib')))")
    assert r.stdout.split() == ["[1234]"], r.stdout + r.stderr  # a relative path, from the root


def test_mpremote_run_and_soft_reset_keep_files(blank_board, tmp_path: Path):
    script = tmp_path / "script.py"
    script.write_text("import os\nprint('files', sorted(os.listdir('/')))\n")
    r = mpremote(blank_board.port, "run", str(script))
    assert r.returncode == 0, r.stderr
    assert "boot_note.txt" in r.stdout
    # A soft reset gives a fresh interpreter (globals gone) with the filesystem kept.
    r = mpremote(blank_board.port, "exec", "marker = 1")
    assert r.returncode == 0, r.stderr
    r = mpremote(
        blank_board.port,
        "soft-reset",
        "exec",
        "print('marker' in globals(), open('/boot_note.txt').read().strip())",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False blank"


def test_plain_script_main_runs_at_boot_then_repl():
    main = b"import os\nwith open('/ran.txt', 'w') as f:\n    f.write('yes')\n"
    with VirtualBoard(files={"/main.py": main}) as board:
        board.wait_for_mode("repl")
        r = mpremote(board.port, "exec", "print(open('/ran.txt').read())")
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip() == "yes"


def test_bad_arguments_are_rejected():
    with pytest.raises(ValueError, match="tick_us"):
        VirtualBoard(tick_us=0)


@pytest.mark.parametrize("started_ignoring_sigint", [False, True])
def test_capskin_sim_prints_the_port_and_stops_on_ctrl_c(started_ignoring_sigint):
    """Also when started as a background job of a script (`capskin sim &`: SIGINT inherited as
    ignored, which made this test hang when the suite itself ran as such a job)."""
    import signal

    def ignore_sigint() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    proc = subprocess.Popen(
        [sys.executable, "-m", "capskin", "sim", "--scenario", "fig12a", "--fast"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=ignore_sigint if started_ignoring_sigint else None,
    )
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/pts/"), proc.stderr.read() if proc.poll() is not None else port
        with serial.serial_for_url(port, timeout=0.1) as ser:
            got = b""
            deadline = time.monotonic() + 5
            while got.count(b"\x00") < 5 and time.monotonic() < deadline:
                got += ser.read(256)
        assert got.count(b"\x00") >= 5, got  # frames end with 0x00 delimiters
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def test_capskin_sim_unknown_scenario_names_the_known_ones():
    r = subprocess.run(
        [sys.executable, "-m", "capskin", "sim", "--scenario", "nope"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and "unknown scenario 'nope'" in r.stderr and "known:" in r.stderr
