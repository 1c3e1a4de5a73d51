"""The `capskin` command: a table of thin sub-commands, one module each.

Each module in COMMANDS defines `register(subparsers)` (adds its parser and sets
`func=run` via `set_defaults`) and `run(args) -> int` (the exit code). Argument parsing stays a
pure function; errors go to stderr in one clear line.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from capskin import __version__
from capskin.outputs.streams import silence

COMMANDS = ["run", "replay", "recover", "sim", "score", "plot", "flash", "board", "config", "watch"]


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of `only` (one of COMMANDS): a command's module imports what
    it runs on (the pose model's numba kernels, MCAP, the daemon), about 0.3 s of CPU for all of
    them, so `capskin replay` does not pay for `capskin run`'s imports."""
    parser = argparse.ArgumentParser(prog="capskin", description="capacitive robot skin: board, host, tools")
    parser.add_argument("--version", action="version", version=f"capskin {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS if only is None else [only]:
        try:
            module = importlib.import_module(f"capskin.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"capskin.cli.{name}":
                continue  # not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    if argv is None:  # a process of its own: Ctrl-C stops it even when started with SIGINT ignored
        _honour_ctrl_c()
    args = build_parser(_command_of(sys.argv[1:] if argv is None else argv)).parse_args(argv)
    from capskin.link import transport  # noqa: F401  $CAPSKIN_SERIAL_HANDLERS, for every command's ports

    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # stdout's reader left (`| head`) somewhere not handled itself: end quietly
        silence(sys.stdout)
        return 0


def _command_of(argv: list[str]) -> str | None:
    """The command named by argv's first argument, if it is one (else None: all are registered,
    for `capskin --help`, `--version` or an unknown command's list of choices)."""
    return argv[0] if argv and argv[0] in COMMANDS else None


def _honour_ctrl_c() -> None:
    """A background job of a non-interactive shell (`cmd &` in a script, CI) starts with SIGINT
    ignored, and Python then never raises KeyboardInterrupt: `capskin sim` or `capskin watch`
    would not stop on Ctrl-C/SIGINT at all. Every capskin command promises that they do."""
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


if __name__ == "__main__":
    sys.exit(main())
