"""[joints], [joints.map.<joint>] and [joints.zenoh]: each field declared once (see fields)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from capskin.config.fields import Custom, Table, finite_pair, read, setting
from capskin.config.render import Tables, doc_lines, example_items, example_line, plain_items

JOINT_SOURCES = ("none", "board", "udp", "file", "sim", "zenoh")
# sensor_msgs/msg/JointState as rmw_zenoh names it on Jazzy and later (rosbags hash_rihs01, tested)
JOINT_STATE_RIHS01 = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"


@dataclass(frozen=True)
class JointMap:
    """Model joint `name` = scale * source field `source` + offset_rad."""

    name: str
    source: str = setting(key="from", doc="the source's field name (default: the joint's name)")
    scale: float = setting(1.0, lo=-1e6, hi=1e6)
    offset_rad: float = setting(0.0, lo=-100.0, hi=100.0)


class _Mapping(Custom):
    """[joints.map.<joint>]: one table per mapped joint, named by one of joints.names."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        mt = t.table(key)
        mapping = []
        for jn in mt.data:
            if jn not in values["names"]:
                raise mt.fail(jn, "is not one of joints.names")
            jt = mt.table(jn)
            mapping.append(read(jt, JointMap, ctx, name=jn, source=jt.get("from", str, jn)))
        mt.done()
        return tuple(mapping)

    def dump(self, value: Any, path: str) -> Tables:
        return [(f"[{path}.map.{m.name}]", plain_items(m)) for m in value]

    def example(self, default: Any, path: str) -> Tables:
        doc = doc_lines(
            "Optional mapping from the source's field names: model joint = scale * field + offset_rad."
        )
        header = f"[{path}.map.j1]"
        return [(header, doc + [header] + example_items(JointMap, {"source": "j1"}))]


class _Ranges(Custom):
    """range_rad: [lo, hi] per joint in names order (empty: -pi..pi for every joint)."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        raw = t.get(key, list, [])
        names = values["names"]
        if raw and len(raw) != len(names):
            raise t.fail(key, f"{len(raw)} ranges for {len(names)} joints (one [lo, hi] per joints.names)")
        for i, r in enumerate(raw):
            if not finite_pair(r):
                raise t.fail(f"{key}[{i}]", f"{r!r} is not [lo, hi] with finite lo < hi (radians)")
        return tuple((float(r[0]), float(r[1])) for r in raw)

    def dump(self, value: Any, path: str) -> Tables:
        return [(None, {"range_rad": [list(r) for r in value]})] if value else []

    def example(self, default: Any, path: str) -> Tables:
        doc = (
            "[lo, hi] per joint: the grid the pose model's coverage counts on\n"
            "(default -pi..pi; a pose off it is never seen). The fit itself follows\n"
            "the poses seen and needs no range (docs/daemon.md)."
        )
        return [(None, [example_line("range_rad", [[-2.9, 2.9], [-2.6, 2.6]], doc, commented=True)])]


@dataclass(frozen=True)
class JointsZenohConfig:
    """`[joints] source = "zenoh"`: a sensor_msgs/msg/JointState topic (layout and domain: [zenoh])."""

    topic: str = setting("/joint_states", check="topic")
    # rmw_zenoh layout: another hash is a different type, refused
    type_hash: str = setting(JOINT_STATE_RIHS01, "JointState (Jazzy+)")

    TOML_DOC: ClassVar[str] = 'For source = "zenoh": joints matched by name (JointState.name, [joints.map])'


@dataclass(frozen=True)
class JointsConfig:
    source: str = setting(
        "none",
        "none | board (angles in the board's frames) | udp (robot\n"
        "controller sends JSON or CBOR datagrams, see\n"
        "examples/udp_joint_sender.py) | file (CSV: t, joint_<name>) |\n"
        "sim (simulated arm) | zenoh (ROS 2 sensor_msgs/msg/JointState\n"
        "through rmw_zenoh or zenoh-bridge-ros2dds, see [zenoh])",
        choices=JOINT_SOURCES,
    )
    names: tuple[str, ...] = setting((), "the model's joints, in order", check="names", example=["j1", "j2"])
    max_age_s: float = setting(
        0.1, "joints older than this (or missing) pause the model, outputs degraded", lo=0.001, hi=60.0
    )
    udp_host: str = setting("127.0.0.1", "where the UDP joint listener binds", check="host")
    udp_port: int = setting(9871, lo=1, hi=65535)
    file: str = setting("", 'CSV file when source = "file"')
    mapping: tuple[JointMap, ...] = setting((), custom=_Mapping(), key="map")
    # (lo, hi) per joint in names order: the coverage grid of the pose model (empty = -pi..pi for every
    # joint; the fit's own range follows the poses seen, capskin.model.basis)
    range_rad: tuple[tuple[float, float], ...] = setting((), custom=_Ranges())
    zenoh: JointsZenohConfig = setting(JointsZenohConfig())

    TOML_DOC: ClassVar[str] = "Joint angles for the pose model."

    def toml_check(self, t: Table) -> None:
        """Rules across [joints] keys (fields.read calls it before refusing unknown keys)."""
        if self.source == "file" and not self.file:
            raise t.fail("file", 'is required when source = "file"')
        if self.source in ("zenoh", "board") and not self.names:
            how = " (matched by name, see [joints.map])" if self.source == "zenoh" else ""
            raise t.fail("names", f'is required when source = "{self.source}"{how}')
