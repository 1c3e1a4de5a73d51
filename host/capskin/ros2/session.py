"""The daemon's one Zenoh session, built from `[zenoh]` and shared by the joint source and the output."""

from __future__ import annotations

import json
from typing import Any

from capskin.config.schema import ZenohConfig

_shared: dict[ZenohConfig, list[Any]] = {}  # config -> [session, users]


def zenoh_config(z: ZenohConfig) -> Any:
    import zenoh

    if z.config_file:
        return zenoh.Config.from_file(z.config_file)  # TLS, access control: Zenoh's own file, whole
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(z.mode))
    c.insert_json5("listen/endpoints", json.dumps(list(z.listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(z.connect)))
    c.insert_json5("scouting/multicast/enabled", json.dumps(z.multicast_scouting))
    return c


def acquire(z: ZenohConfig) -> Any:
    """Open (or share) the session; every `acquire` needs one `release`."""
    import zenoh

    entry = _shared.get(z)
    if entry is None:
        try:
            entry = _shared[z] = [zenoh.open(zenoh_config(z)), 0]
        except zenoh.ZError as exc:
            raise OSError(f"zenoh: cannot open the session: {exc}") from exc
    entry[1] += 1
    return entry[0]


def release(z: ZenohConfig) -> None:
    entry = _shared.get(z)
    if entry is None:
        return
    entry[1] -= 1
    if entry[1] <= 0:
        del _shared[z]
        entry[0].close()
