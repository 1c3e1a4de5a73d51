"""ROS 1 and ROS 2 bags (rosbags' AnyReader) as capskin rows: capacitances per sensor plus joints.

`[bag]` names the topics (capskin.config.schema.BagConfig). Joint samples are read first and
interpolated at each capacitance message's time by the live `JointBuffer` (passed in; the same `max_age_s`
staleness: a stale joint is NaN, so the model pauses and the outputs are degraded). A message that
cannot be used is counted and skipped with its reason, never fatal; a bag without the configured
topics is an error naming the topics it has.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol

from capskin.config import Config
from capskin.config.schema import BagConfig, SensorConfig
from capskin.record.csv_reader import CsvRow

log = logging.getLogger(__name__)


class BagError(ValueError):
    """A bag that cannot be replayed with this configuration; the text says why."""


def is_bag(path: str | Path) -> bool:
    """ROS 1 .bag, ROS 2 .db3 or directory, or an MCAP recorded as ROS 2 (profile ros2) by
    another program (capskin's own `--profile ros2` files replay as capskin recordings)."""
    p = Path(path)
    if p.is_dir() or p.suffix in (".bag", ".db3"):
        return True
    if p.suffix != ".mcap":
        return False
    from mcap.reader import make_reader

    try:
        with open(p, "rb") as f:
            header = make_reader(f).get_header()
        return header.profile == "ros2" and not header.library.startswith("capskin/")
    except Exception:  # not readable as MCAP: the capskin reader says what is wrong
        return False


def twist_angle_rad(q: Any, axis: Sequence[float]) -> float:
    """The rotation of unit quaternion q about `axis` (swing-twist decomposition), in (-pi, pi]."""
    proj = q.x * axis[0] + q.y * axis[1] + q.z * axis[2]
    a = 2.0 * math.atan2(proj, q.w)
    return a - 2.0 * math.pi if a > math.pi else (a + 2.0 * math.pi if a <= -math.pi else a)


def _topics_text(reader: Any) -> str:
    items = sorted((c.topic, c.msgtype) for c in reader.connections)
    return ", ".join(f"{t} [{m}]" for t, m in dict(items).items()) or "none"


class JointLookup(Protocol):
    """What the rows need of the joints: samples in, angles (with staleness) at a time out."""

    def push(self, t_s: float, angles_rad: Any) -> None: ...

    def at(self, t_s: float) -> Any: ...


# (joints, max_age_s, capacity) -> a lookup: the live `capskin.joints.buffer.JointBuffer`, passed
# in by the replay application so the record room does not import the joints room above it
JointLookupFactory = Callable[..., JointLookup]


class BagRows:
    """Iterate `rows()`; `bad` counts skipped messages by reason afterwards."""

    def __init__(self, path: str | Path, cfg: Config, joint_lookup: JointLookupFactory) -> None:
        self.path, self.cfg, self.bag = Path(path), cfg, cfg.bag
        self.joint_lookup = joint_lookup
        self.sensors: list[SensorConfig] = [s for b in cfg.boards for s in b.sensors]
        self.bad: Counter[str] = Counter()

    def _check(self, reader: Any) -> None:
        b, have = self.bag, {c.topic for c in reader.connections}
        problems = []
        for what, key in (("capacitance", "capacitance_topic"), ("joint", "joint_topic")):
            topic = getattr(b, key)
            if not topic:
                problems.append(f"no {what} topic ([bag] {key} is not set)")
            elif topic not in have:
                problems.append(f"no {what} topic {topic!r}")
        if problems:
            raise BagError(f"{self.path}: {'; '.join(problems)}; the bag has: {_topics_text(reader)}")

    def _open(self) -> Any:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_JAZZY if self._is2() else Stores.ROS1_NOETIC)
        try:
            reader = AnyReader([self.path], default_typestore=ts)
            reader.open()
        except Exception as exc:
            raise BagError(f"{self.path}: not a readable ROS bag: {exc}") from exc
        try:
            self._check(reader)
            check_bag_config(self.cfg)
        except BagError:
            reader.close()
            raise
        return reader

    def period_s(self, n_steps: int = 1000) -> float:
        """The capacitance topic's sample period: the median step of its first record times (whole µs)."""
        reader = self._open()
        try:
            conns = [c for c in reader.connections if c.topic == self.bag.capacitance_topic]
            times: list[int] = []
            for _, t_ns, _ in reader.messages(connections=conns):
                times.append(t_ns)
                if len(times) > n_steps:
                    break
        finally:
            reader.close()
        steps = sorted(b - a for a, b in zip(times, times[1:], strict=False))
        if not steps or steps[len(steps) // 2] <= 0:
            raise BagError(
                f"{self.path}: fewer than two {self.bag.capacitance_topic} messages: no sample period"
            )
        return round(steps[len(steps) // 2] / 1e3) / 1e6

    def rows(self) -> Iterator[CsvRow]:
        reader = self._open()
        try:
            joints = self._joints(reader)
            conns = [c for c in reader.connections if c.topic == self.bag.capacitance_topic]
            for i, (conn, t_ns, raw) in enumerate(reader.messages(connections=conns)):
                c_pf = self._capacitances(reader, conn, raw)
                if c_pf is None:
                    continue
                t_s = t_ns * 1e-9
                js = joints.at(t_s)
                names = self.cfg.joints.names
                angles = (
                    [math.nan] * len(names)
                    if js.stale or js.angles_rad is None
                    else [float(a) for a in js.angles_rad]
                )
                yield CsvRow(
                    i + 1,
                    t_s,
                    {s.name: c for s, c in zip(self.sensors, c_pf, strict=True)},
                    dict(zip(names, angles, strict=True)),
                )
        finally:
            reader.close()

    def _is2(self) -> bool:
        return self.path.suffix != ".bag"

    def _capacitances(self, reader: Any, conn: Any, raw: bytes) -> list[float] | None:
        try:
            msg = reader.deserialize(raw, conn.msgtype)
            values = [float(v) for v in msg.data]
        except Exception as exc:
            return self._skip("capacitance_malformed", f"{conn.topic}: {exc}")
        if len(values) != len(self.sensors):
            return self._skip(
                "capacitance_count", f"{conn.topic}: {len(values)} values for {len(self.sensors)} sensors"
            )
        scaled = [self.bag.capacitance_scale * v for v in values]
        if self.bag.capacitance_unit == "counts":
            from capskin.protocol import ChannelConfig
            from capskin.protocol.units import counts_to_pf

            scaled = [
                counts_to_pf(v, ChannelConfig(s.name, s.l_nh, s.c_tank_ff, s.f_ref_hz, s.fin_sel))
                for s, v in zip(self.sensors, scaled, strict=True)
            ]
        return [c if math.isfinite(c) else math.nan for c in scaled]  # NaN: not measured

    def _joints(self, reader: Any) -> JointLookup:
        names = self.cfg.joints.names
        buf = self.joint_lookup(len(names), self.cfg.joints.max_age_s, capacity=10_000_000)
        conns = [c for c in reader.connections if c.topic == self.bag.joint_topic]
        for conn, t_ns, raw in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:
                self._skip("joint_malformed", f"{conn.topic}: {exc}")
                continue
            got = self._tf(msg) if self.bag.joint_kind == "tf" else self._joint_state(msg)
            if got is None:
                continue
            if not all(math.isfinite(a) for a in got):
                self._skip("joint_nan", f"{conn.topic}: a joint is not finite")
                continue
            buf.push(t_ns * 1e-9, got)
        return buf

    def _joint_state(self, msg: Any) -> list[float] | None:
        try:
            by_name = dict(zip(list(msg.name), [float(p) for p in msg.position], strict=True))
        except (AttributeError, ValueError, TypeError) as exc:
            return self._skip("joint_malformed", f"not a JointState with one position per name: {exc}")
        maps = {m.name: m for m in self.cfg.joints.mapping}
        out = []
        for n in self.cfg.joints.names:
            m = maps.get(n)
            src = m.source if m else n
            if src not in by_name:
                return self._skip("joint_names", f"joint {src!r} not in {list(by_name)}")
            out.append((m.scale if m else 1.0) * by_name[src] + (m.offset_rad if m else 0.0))
        return out

    def _tf(self, msg: Any) -> list[float] | None:
        frames = dict(self.bag.tf_frames)
        try:
            by_child = {t.child_frame_id: t.transform.rotation for t in msg.transforms}
        except AttributeError as exc:
            return self._skip("joint_malformed", f"not a TFMessage: {exc}")
        if not all(frames.get(n, "") in by_child for n in self.cfg.joints.names):
            return None  # a TF message for other frames: normal on /tf, not counted
        return [twist_angle_rad(by_child[frames[n]], self.bag.tf_axis) for n in self.cfg.joints.names]

    def _skip(self, reason: str, detail: str) -> None:
        """Count and log (first of each reason); returns None for the caller to return."""
        self.bad[reason] += 1
        if self.bad[reason] == 1:
            log.warning("%s: %s message skipped: %s", self.path, reason, detail)
        return None


def check_bag_config(cfg: Config) -> BagConfig:
    if cfg.bag.joint_kind == "tf" and len(cfg.bag.tf_frames) != len(cfg.joints.names):
        raise BagError(f"{cfg.source}: bag.tf_frames needs a frame for each of joints.names")
    return cfg.bag
