"""Zenoh key expressions for ROS 2 topics (pure).

rmw_zenoh (docs/design.md, "Topic and Service name mapping to Zenoh key expressions"):
`<domain_id>/<fully qualified topic, leading / dropped>/<DDS type name>/<type hash>`, the DDS type
name being `pkg::msg::dds_::Type_` and the hash `RIHS01_<sha256 hex>`. zenoh-bridge-ros2dds keys a
topic by its name alone (leading / dropped). Payloads are CDR with the 4-byte encapsulation header
either way.
"""

from __future__ import annotations

LAYOUTS = ("rmw_zenoh", "bridge")


def dds_type_name(ros_type: str) -> str:
    """'sensor_msgs/msg/JointState' -> 'sensor_msgs::msg::dds_::JointState_'."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def _check(layout: str, topic: str) -> str:
    if layout not in LAYOUTS:
        raise ValueError(f"layout {layout!r} is not one of {', '.join(LAYOUTS)}")
    if not topic.startswith("/") or topic.endswith("/") or "//" in topic:
        raise ValueError(f"{topic!r} is not a fully qualified topic name")
    return topic[1:]


def topic_key(layout: str, domain: int, topic: str, ros_type: str, type_hash: str) -> str:
    """The key one publisher puts on."""
    name = _check(layout, topic)
    if layout == "bridge":
        return name
    return f"{domain}/{name}/{dds_type_name(ros_type)}/{type_hash}"


def topic_pattern(layout: str, domain: int, topic: str, ros_type: str) -> str:
    """What a subscriber declares: any type hash (a wrong one is then counted, not silently unseen)."""
    name = _check(layout, topic)
    if layout == "bridge":
        return name
    return f"{domain}/{name}/{dds_type_name(ros_type)}/*"


def type_hash_of(key: str) -> str:
    """The last chunk of an rmw_zenoh key (the type hash)."""
    return key.rsplit("/", 1)[-1]
