"""Config -> TOML text, so a recording carries the configuration the run actually used.

`capskin run` changes the loaded file (ports from `--port`, sensors and joints of a simulated
board's scenario); replay must see those, not the file on disk. `loads_config(dumps_config(c))`
gives `c` back (tested), except `source`. The tables are the declarations' (render.tables_of).
"""

from __future__ import annotations

from capskin.config.render import tables_of, toml_value
from capskin.config.schema import Config


def dumps_config(cfg: Config) -> str:
    """The configuration as a TOML document that `loads_config` reads back to the same values."""
    lines = [f"# capskin configuration as run (from {cfg.source})"]
    for header, items in tables_of(cfg, ""):
        if header is not None:
            lines += ["", header]
        lines.extend(f"{k} = {toml_value(v)}" for k, v in items.items())
    return "\n".join(lines) + "\n"
