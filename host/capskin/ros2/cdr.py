"""ROS 2 message types and CDR through rosbags: the standard types, plus capskin_msgs from ros2/."""

from __future__ import annotations

from functools import cache
from typing import Any

from capskin.paths import ROS2_MSG_DIR as MSG_DIR  # ros2/capskin_msgs/msg, or the wheel's copy

CAPSKIN_TYPES = ("capskin_msgs/msg/SensorState", "capskin_msgs/msg/SkinFrame", "capskin_msgs/msg/DeviceFrame")


@cache
def typestore() -> Any:
    """Jazzy's standard types (their RIHS01 hashes match rmw_zenoh on Jazzy) and capskin_msgs."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    add: dict[str, Any] = {}
    for name in CAPSKIN_TYPES:
        text = (MSG_DIR / f"{name.rsplit('/', 1)[-1]}.msg").read_text(encoding="utf-8")
        add.update(get_types_from_msg(text, name))
    store.register(add)
    return store


def serialize(msg: Any, ros_type: str) -> bytes:
    return bytes(typestore().serialize_cdr(msg, ros_type))


def deserialize(data: bytes, ros_type: str) -> Any:
    return typestore().deserialize_cdr(data, ros_type)


@cache
def type_hash(ros_type: str) -> str:
    return typestore().hash_rihs01(ros_type)


@cache
def msgdef(ros_type: str) -> str:
    """The ros2msg schema text (the type and every type it uses), as rosbag2 writes in MCAP."""
    text, _ = typestore().generate_msgdef(ros_type, ros_version=2)
    return text


def types() -> Any:
    """Message classes by name: `types()['std_msgs/msg/Bool'](data=True)`."""
    return typestore().types


def stamp(t_s: float) -> Any:
    """builtin_interfaces/msg/Time for float seconds (floor, so the nanoseconds stay in range)."""
    ns = int(round(t_s * 1e9))
    return types()["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
