"""Every board's decisions and raw device frames on Zenoh, for any number of subscribers and robots.

Keys (`capskin watch 'capskin/**'` shows them all):
- `capskin/<robot>/<board>/decisions`: the decision record, JSON (the one schema of the MCAP file);
- `capskin/<robot>/<board>/device`: each device message's CBOR payload as received (hello included);
- `capskin/<robot>/<board>/link`: link events, JSON; `capskin/<robot>/joints`: joint samples, JSON.
With `ros2 = true` each decision also goes out as ROS 2 messages in CDR (`capskin.ros2.messages`)
under the `[zenoh] layout` (rmw_zenoh or zenoh-bridge-ros2dds), so any ROS 2 node reads them; in
the rmw_zenoh layout each carries rmw_zenoh's attachment (sequence number per topic, source
timestamp, a stable publisher gid).
"""

from __future__ import annotations

import json
import logging
import time
from typing import Any

from capskin.config import Config
from capskin.record import schemas
from capskin.ros2 import attachment, cdr, keys, session
from capskin.ros2.messages import ros_messages

log = logging.getLogger(__name__)


def board_of(topic: str) -> str | None:
    """'/capskin/<board>/device' or '/capskin/<board>/link' -> board."""
    parts = topic.split("/")
    return parts[2] if len(parts) == 4 and parts[1] == "capskin" else None


class ZenohSink:
    def __init__(self, cfg: Config) -> None:
        self.zcfg = cfg.zenoh
        self.robot = cfg.outputs.zenoh.robot
        self.ros2 = cfg.outputs.zenoh.ros2
        self.per_sensor = cfg.outputs.zenoh.per_sensor
        self._session = session.acquire(self.zcfg)
        self._publishers: dict[str, Any] = {}
        self._ros_seq: dict[str, int] = {}  # rmw_zenoh key -> last sequence number
        self._zid = str(self._session.zid())
        self.n_sent = 0

    def _put(self, key: str, data: bytes, attach: bytes | None = None) -> None:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self._session.declare_publisher(key)
        pub.put(data, attachment=attach)
        self.n_sent += 1

    def send(self, topic: str, msg: dict[str, Any] | bytes, log_time_ns: int, publish_time_ns: int) -> None:
        base = f"capskin/{self.robot}"
        if topic == schemas.DECISIONS_TOPIC and isinstance(msg, dict):
            self._put(f"{base}/{msg.get('board', '')}/decisions", _json(msg))
            if self.ros2:
                self._ros(msg)
        elif topic == schemas.JOINTS_TOPIC and isinstance(msg, dict):
            self._put(f"{base}/joints", _json(msg))
        elif (board := board_of(topic)) is not None:
            leaf = topic.rsplit("/", 1)[-1]
            self._put(f"{base}/{board}/{leaf}", msg if isinstance(msg, bytes) else _json(msg))

    def _ros(self, decision: dict[str, Any]) -> None:
        z = self.zcfg
        for topic, ros_type, m in ros_messages(decision, self.robot, self.per_sensor):
            key = keys.topic_key(z.layout, z.domain, topic, ros_type, cdr.type_hash(ros_type))
            attach = None
            if z.layout == "rmw_zenoh":  # its subscriptions read sequence number and gid from this
                seq = self._ros_seq[key] = self._ros_seq.get(key, 0) + 1
                attach = attachment.encode(seq, time.time_ns(), attachment.gid_for(self._zid, key))
            self._put(key, cdr.serialize(m, ros_type), attach)

    def close(self) -> None:
        for pub in self._publishers.values():
            pub.undeclare()
        self._publishers.clear()
        session.release(self.zcfg)


def _json(msg: dict[str, Any]) -> bytes:
    return json.dumps(msg, separators=(",", ":")).encode()
