"""Joint sources: board frames, UDP (JSON or CBOR `joints` messages), a CSV file.

The simulated arm's angles are looked up by device time per frame (`Pipeline(device_joints=...)`).

Every source ends in `JointInput.push(t_host_s, values)`: values named by the source's fields are
mapped (config `[joints.map]`: model joint = scale * field + offset_rad) onto the model's joint
order and stored in a `JointBuffer`. A bad message is counted and skipped, never fatal.

UDP datagram (one message each), JSON text or CBOR with the same map (docs/daemon.md):
    {"type": "joints", "timestamp": 1765730000.125, "angles_rad": {"j1": 0.1, "j2": -0.5}}
`timestamp` (float s, host clock `time.time()`) is optional: without it the receive time is used.
`angles_rad` may also be a list in the order of `joints.names`. A timestamp more than MAX_AHEAD_S
ahead of the receive time (or MAX_BEHIND_S behind it) is refused: one datagram dated a day ahead
would otherwise make every later sample "out of order" and the joints stale for a day.
"""

from __future__ import annotations

import json
import logging
import math
import socket
import time
from collections.abc import Callable, Mapping, Sequence

import cbor2

from capskin.config import JointMap
from capskin.isolation import Faults, safe_text
from capskin.joints.buffer import JointBuffer

log = logging.getLogger(__name__)
MAX_DATAGRAM = 65535
MAX_AHEAD_S = 1.0  # a joints timestamp this far past the host clock is refused (clock skew allowance)
MAX_BEHIND_S = 60.0  # and one this old (stale anyway, far beyond any max_age_s)


def _number(value: object) -> float | None:
    """value as a finite float, None if it is not a number (bool, text, inf, an int beyond float)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _show(value: object) -> str:
    """A short description of a received value (repr of a 400-digit int is long, of 5000 raises)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        return f"an integer of {value.bit_length()} bits"
    text = repr(value) if isinstance(value, (int, float, str, bool, type(None))) else type(value).__name__
    return text if len(text) <= 40 else text[:37] + "..."


class JointMessageError(ValueError):
    """A joints message that cannot be used; the text says what is wrong."""


class JointInput:
    """Maps named source fields onto the model's joints and feeds the buffer."""

    def __init__(self, names: Sequence[str], max_age_s: float, mapping: Sequence[JointMap] = ()) -> None:
        self.names = list(names)
        by_name = {m.name: m for m in mapping}
        self.maps = [by_name.get(n, JointMap(name=n, source=n)) for n in self.names]
        self.buffer = JointBuffer(len(self.names), max_age_s)
        self.n_bad = 0
        self.on_push: Callable[[float, list[float]], None] | None = None  # e.g. the recorder

    def push(self, t_host_s: float, values: Mapping[str, float] | Sequence[float]) -> None:
        """Raises JointMessageError when a joint is missing or not a finite number."""
        if type(values) is not list and isinstance(values, Mapping):  # (a list: board frames, the sim arm)
            raw = []
            for m in self.maps:
                if m.source not in values:
                    raise JointMessageError(f"joint {m.source!r} missing")
                raw.append(values[m.source])
        else:
            if len(values) != len(self.maps):
                raise JointMessageError(f"{len(values)} angles, expected {len(self.maps)}")
            raw = values
        out = []
        for m, v in zip(self.maps, raw, strict=True):
            x = v if type(v) is float else _number(v)  # a float: the mapped value's check below covers it
            y = None if x is None else m.scale * x + m.offset_rad
            if y is None or not math.isfinite(y):
                raise JointMessageError(f"joint {m.source!r} is not a finite number: {_show(v)}")
            out.append(y)
        before = self.buffer.n_pushed
        self.buffer.push(t_host_s, out)
        if self.on_push is not None and self.buffer.n_pushed > before:
            self.on_push(t_host_s, out)

    def push_urad(self, t_host_s: float, angles_urad: Sequence[int]) -> None:
        """Joints carried in a board's sample frame (µrad ints, in `joints.names` order)."""
        self.push(t_host_s, [a * 1e-6 for a in angles_urad])


def parse_joint_message(data: bytes) -> tuple[float | None, Mapping[str, float] | Sequence[float]]:
    """Decode one UDP datagram (JSON if it starts with `{`, else CBOR) into (timestamp, angles)."""
    try:
        if data[:1] == b"{":
            msg = json.loads(data.decode("utf-8"))
        else:
            msg = cbor2.loads(data)
    except Exception as exc:  # cbor2 6 errors are not ValueErrors; any decode failure is "bad message"
        raise JointMessageError(f"not JSON or CBOR: {exc}") from exc
    if not isinstance(msg, dict):
        raise JointMessageError("message is not a map")
    kind = msg.get("type", "joints")
    if not isinstance(kind, str) or kind != "joints":
        raise JointMessageError(f"type is {_show(kind)}, expected 'joints'")
    raw_ts = msg.get("timestamp")
    ts = None if raw_ts is None else _number(raw_ts)
    if raw_ts is not None and ts is None:
        raise JointMessageError(f"timestamp is not a number: {_show(raw_ts)}")
    angles = msg.get("angles_rad")
    if not isinstance(angles, (dict, list)):
        raise JointMessageError("angles_rad is missing or not a map/list")
    return ts, angles


def check_timestamp(ts: float, now_s: float) -> float:
    """ts if it is plausible on the host clock `now_s`; JointMessageError otherwise."""
    if ts > now_s + MAX_AHEAD_S:
        raise JointMessageError(f"timestamp {ts - now_s:.3g} s ahead of this host's clock")
    if ts < now_s - MAX_BEHIND_S:
        raise JointMessageError(f"timestamp {now_s - ts:.3g} s behind this host's clock")
    return ts


class UdpJointSource:
    """Non-blocking UDP listener (127.0.0.1 by default); `poll()` drains pending datagrams."""

    def __init__(
        self, joints: JointInput, host: str = "127.0.0.1", port: int = 9871, clock=time.time
    ) -> None:
        self.joints = joints
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self.n_received = 0
        self.faults = Faults(f"joints UDP {host}:{port}")

    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self) -> int:
        n = 0
        while True:
            try:
                data = self.sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return n
            n += 1
            self.n_received += 1
            try:
                ts, angles = parse_joint_message(data)
                now = self.clock()
                self.joints.push(now if ts is None else check_timestamp(ts, now), angles)
            except JointMessageError as exc:
                self.joints.n_bad += 1
                self.faults.add("bad joints datagram", safe_text(exc))
            except Exception as exc:  # noqa: BLE001 - the isolation boundary of this joint source
                self.joints.n_bad += 1
                self.faults.add("joints datagram not usable", safe_text(exc))

    def close(self) -> None:
        self.sock.close()


class FileJointSource:
    """Joint angles from a CSV file (`t` s, `joint_<name>` rad), played against the host clock.

    The file's t = 0 is placed at `t0_host_s` (the daemon's start); all rows load at once.
    """

    def __init__(self, joints: JointInput, path: str, t0_host_s: float, stop_on_error: bool = True) -> None:
        from capskin.record.csv_reader import read_csv

        self.joints = joints
        for row in read_csv(path, stop_on_error=stop_on_error):
            joints.push(t0_host_s + row.t_s, row.joints_rad)

    def poll(self) -> int:
        return 0
