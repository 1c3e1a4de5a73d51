"""The `capskin` command's parser: one command's module when argv names it, all for help."""

import subprocess
import sys

import pytest
from capskin.cli import COMMANDS, main

HEAVY = ("capskin.cli.run", "capskin.sim", "capskin.flash", "capskin.score")
PROBE = """
import sys
from capskin.cli import build_parser
build_parser({only!r}).parse_args({argv!r})
print(" ".join(m for m in {heavy!r} if m in sys.modules))
"""


def _imported(only, argv) -> set[str]:
    probe = PROBE.format(only=only, argv=argv, heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True).stdout
    return set(out.split())


def test_a_named_command_imports_only_its_own_module():
    """`capskin replay` does not import the daemon, the simulator, flashing or the scorer."""
    assert _imported("replay", ["replay", "x.csv"]) == set()
    assert _imported(None, ["replay", "x.csv"]) == set(HEAVY)


def test_help_and_unknown_commands_still_list_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    listed = capsys.readouterr().out
    assert all(name in listed for name in COMMANDS)
    with pytest.raises(SystemExit) as exc:
        main(["replya"])
    assert exc.value.code == 2
    assert "'replay'" in capsys.readouterr().err
