"""Joints from ROS 2: sensor_msgs/msg/JointState over Zenoh (rmw_zenoh or zenoh-bridge-ros2dds).

Each message is checked before a single angle is used: the type hash in the key (rmw_zenoh layout),
the CDR, one position per name, every configured joint present by name (`[joints.map] from`), and
finite positions. A message failing any check is counted under its reason and dropped whole, so
the buffer keeps only good samples and the existing staleness rules mark the joints stale when the
good ones stop. The time is the header stamp (ROS time, the robot PC's clock); a zero stamp (unset)
takes the receive time.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from collections.abc import Callable

import zenoh

from capskin.config import Config
from capskin.joints.sources import JointInput, JointMessageError
from capskin.ros2 import cdr, keys, session

log = logging.getLogger(__name__)
JOINT_STATE = "sensor_msgs/msg/JointState"
REASONS = ("type_hash", "malformed", "names", "nan", "old")
RING = 4096  # joint messages held between two polls (40 s of a 100 Hz /joint_states)


class ZenohJointSource:
    """Drains the subscriber's queue in `poll()` (the daemon's thread decodes and pushes)."""

    def __init__(self, joints: JointInput, cfg: Config, clock: Callable[[], float] = time.time) -> None:
        self.joints, self.clock = joints, clock
        self.zcfg = cfg.zenoh
        self.layout = cfg.zenoh.layout
        self.type_hash = cfg.joints.zenoh.type_hash
        self.key = keys.topic_pattern(self.layout, cfg.zenoh.domain, cfg.joints.zenoh.topic, JOINT_STATE)
        self.n_received = 0
        self.n_used = 0
        self.bad: Counter[str] = Counter()
        self._session = session.acquire(self.zcfg)
        # a ring: when the daemon's loop falls behind, the oldest samples are dropped (a gap the
        # staleness rules see), and Zenoh's network thread is never blocked behind us
        self._sub = self._session.declare_subscriber(self.key, zenoh.handlers.RingChannel(RING))
        log.info("joints: zenoh %s (%s layout)", self.key, self.layout)
        for b in cfg.boards:
            if b.clock == "device":  # its frames are on its own time axis, the stamps on ROS time
                log.warning(
                    '%s: clock = "device" keeps the board\'s own time while the joints carry ROS time '
                    '(with --fast they read stale); clock = "host" puts both on the host clock',
                    b.name,
                )

    def poll(self) -> int:
        n = 0
        while (sample := self._sub.try_recv()) is not None:
            n += 1
            self.handle(str(sample.key_expr), sample.payload.to_bytes())
        return n

    def handle(self, key: str, data: bytes) -> bool:
        """One message; True when its angles went into the buffer."""
        self.n_received += 1
        try:
            t_s, values = self.decode(key, data)
            before = self.joints.buffer.n_pushed
            self.joints.push(t_s, values)
        except _Bad as exc:
            return self._count(exc.reason, exc.detail)
        except (JointMessageError, ValueError) as exc:
            return self._count("malformed", str(exc))
        if self.joints.buffer.n_pushed == before:
            return self._count("old", f"stamp {t_s:.6f} not after the newest sample")
        self.n_used += 1
        return True

    def decode(self, key: str, data: bytes) -> tuple[float, dict[str, float]]:
        """(time s, position by name) or _Bad naming the reason."""
        if self.layout == "rmw_zenoh" and self.type_hash and keys.type_hash_of(key) != self.type_hash:
            raise _Bad("type_hash", f"{key}: type hash is not {self.type_hash}")
        try:
            msg = cdr.deserialize(data, JOINT_STATE)
        except Exception as exc:  # rosbags raises several types on truncated or garbled CDR
            raise _Bad("malformed", f"not a CDR JointState: {exc}") from exc
        names, positions = list(msg.name), list(msg.position)
        if len(names) != len(positions):
            raise _Bad("malformed", f"{len(names)} names, {len(positions)} positions")
        by_name = dict(zip(names, positions, strict=True))
        missing = [m.source for m in self.joints.maps if m.source not in by_name]
        if missing:
            raise _Bad("names", f"joints {', '.join(missing)} not in message names {names}")
        values = {m.source: float(by_name[m.source]) for m in self.joints.maps}
        bad = [k for k, v in values.items() if not math.isfinite(v)]
        if bad:
            raise _Bad("nan", f"joints {', '.join(bad)} not finite")
        st = msg.header.stamp
        t_s = st.sec + st.nanosec * 1e-9
        return (t_s if t_s != 0.0 else self.clock()), values

    def _count(self, reason: str, detail: str) -> bool:
        self.bad[reason] += 1
        self.joints.n_bad += 1
        if self.bad[reason] == 1 or self.bad[reason] % 1000 == 0:
            log.warning("zenoh joints: %s message dropped (%d so far): %s", reason, self.bad[reason], detail)
        return False

    def summary(self) -> str:
        bad = ", ".join(f"{r} {self.bad[r]}" for r in REASONS if self.bad[r]) or "none"
        return f"zenoh joints: {self.n_received} received, {self.n_used} used, bad: {bad}"

    def close(self) -> None:
        (log.warning if self.bad else log.info)(self.summary())
        try:
            self._sub.undeclare()
        finally:
            session.release(self.zcfg)


class _Bad(Exception):
    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason, self.detail = reason, detail
