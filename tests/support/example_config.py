"""`capskin config --example` with edits, each of which must apply (a silent no-op replace once
left a rotation test recording without rotation after the example's text changed)."""

from __future__ import annotations

from capskin.config import EXAMPLE_TOML


def example_with(*edits: tuple[str, str], text: str = EXAMPLE_TOML) -> str:
    """The example text with each (old, new) replaced; old must occur in it."""
    for old, new in edits:
        if old not in text:
            raise AssertionError(f"the example config no longer contains {old!r}")
        text = text.replace(old, new)
    return text
