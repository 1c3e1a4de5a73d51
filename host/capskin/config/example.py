"""The commented default configuration printed by `capskin config --example` (it passes --check),
written from the fields' declarations (the section modules, render.example_tables): every field with
its default, range or choices and what it does."""

from __future__ import annotations

from capskin.config.render import example_tables
from capskin.config.schema import Config

HEADER = """\
# capskin daemon configuration (TOML). Check a file with: capskin config --check FILE
# Every key is optional unless marked "required"; unknown keys are rejected (typos).
"""


def example_toml() -> str:
    parts = [HEADER.rstrip("\n")]
    for _header, lines in example_tables(Config, ""):
        if lines:
            parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"


EXAMPLE_TOML = example_toml()
