"""Typed messages of protocol v1 (protocol/SPEC.md, layer 3); the wire layout is in FIELDS, generated
from protocol/keys.toml [layout] (keys.LAYOUTS), as the firmware's.

Every value is an integer in the link's units (counts, fF, nH, Hz, us, urad); floats appear only in
derived properties. Optional fields are None when the key is absent, so decode/encode is byte-exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

from capskin.protocol.keys import LAYOUTS, Field, MsgType, Param

__all__ = ["Field"]  # FIELDS rows: (attribute, key, kind, required, largest value or None)


def enum_name(enum: type[IntEnum], value: int) -> str:
    """A wire number's name in lower case ("absorb"), or the number itself when this host does not
    know it (a newer firmware's addition)."""
    try:
        return enum(value).name.lower()
    except ValueError:
        return str(value)


@dataclass(frozen=True)
class ChannelConfig:
    """One channel's conversion constants, so the host computes pF exactly (units.counts_to_pf)."""

    name: str
    l_nh: int
    c_tank_ff: int
    f_ref_hz: int
    fin_sel: int

    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["channel"]


@dataclass(frozen=True)
class Hello:
    """Device handshake: versions, identity, channel constants, parameters in force, buffer size."""

    fw_version: str
    board: str
    chip_mfr: int
    chip_dev: int
    channels: tuple[ChannelConfig, ...]
    period_us: int
    params: dict[int, int]
    max_frame: int
    minor: int = 0
    n_joints: int | None = None
    chip_mfrs: tuple[int, ...] | None = None  # every chip, config order; chip_mfr/dev is the first
    chip_devs: tuple[int, ...] | None = None

    TYPE: ClassVar[MsgType] = MsgType.HELLO
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["hello"]

    def param(self, name: str) -> int | None:
        """A parameter in force by its table name (e.g. "alpha_ff"), None if the device lacks it."""
        return self.params.get(Param[name.upper()])


@dataclass(frozen=True)
class Sample:
    """One sample frame: per channel raw count, reference count, prox 0..PROX_SCALE and flag bits."""

    seq: int
    t_us: int
    raw: tuple[int, ...]
    base: tuple[int, ...]
    prox: tuple[int, ...]
    flags: tuple[int, ...]
    joints_urad: tuple[int, ...] | None = None

    TYPE: ClassVar[MsgType] = MsgType.SAMPLE
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["sample"]

    @property
    def joints_rad(self) -> tuple[float, ...] | None:
        return None if self.joints_urad is None else tuple(a * 1e-6 for a in self.joints_urad)


@dataclass(frozen=True)
class ReferenceUpdate:
    """The device moved a channel's standstill reference from old to new (counts) after a window."""

    ch: int
    old: int
    new: int
    window: int
    t_us: int
    reason: int | None = None  # RefReason; None from a minor-0 device that does not send it

    TYPE: ClassVar[MsgType] = MsgType.REFERENCE_UPDATE
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["reference_update"]


@dataclass(frozen=True)
class Fault:
    """A device fault: source (FaultSource), code (FaultCode), optional text and channel."""

    source: int
    code: int
    detail: str | None = None
    ch: int | None = None

    TYPE: ClassVar[MsgType] = MsgType.FAULT
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["fault"]


@dataclass(frozen=True)
class Joints:
    """Joint angles (urad on the wire) at device time t_us, from a JointSource."""

    t_us: int
    angles_urad: tuple[int, ...]
    source: int

    TYPE: ClassVar[MsgType] = MsgType.JOINTS
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["joints"]

    @property
    def angles_rad(self) -> tuple[float, ...]:
        return tuple(a * 1e-6 for a in self.angles_urad)


@dataclass(frozen=True)
class Ack:
    """The command with this seq and type was done; t_us is the device time when it answered."""

    seq: int
    cmd: int
    t_us: int | None = None

    TYPE: ClassVar[MsgType] = MsgType.ACK
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["ack"]


@dataclass(frozen=True)
class Nack:
    """The command with this seq and type was refused with an ErrorCode (and optional text)."""

    seq: int
    cmd: int
    code: int
    detail: str | None = None

    TYPE: ClassVar[MsgType] = MsgType.NACK
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["nack"]


@dataclass(frozen=True)
class SetParams:
    """Host command: set run-time parameters {Param: int}; the device acks or nacks all of them."""

    seq: int
    params: dict[int, int]

    TYPE: ClassVar[MsgType] = MsgType.SET_PARAMS
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["set_params"]


@dataclass(frozen=True)
class SetMotionMode:
    """Host command: the robot's motion state (MotionMode) as the host knows it."""

    seq: int
    mode: int

    TYPE: ClassVar[MsgType] = MsgType.SET_MOTION_MODE
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["set_motion_mode"]


@dataclass(frozen=True)
class Recalibrate:
    """Host command: drop the reference of one channel, or of all when ch is None."""

    seq: int
    ch: int | None = None

    TYPE: ClassVar[MsgType] = MsgType.RECALIBRATE
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["recalibrate"]


@dataclass(frozen=True)
class Ping:
    """Host command: answer with an ack carrying the device time (for clock alignment)."""

    seq: int

    TYPE: ClassVar[MsgType] = MsgType.PING
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["ping"]


@dataclass(frozen=True)
class RequestHello:
    """Host command: send hello again (e.g. after the host reconnects)."""

    seq: int

    TYPE: ClassVar[MsgType] = MsgType.REQUEST_HELLO
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["request_hello"]


@dataclass(frozen=True)
class Stop:
    """Host command: ack, stop sampling and return to the REPL (for mpremote / capskin flash)."""

    seq: int

    TYPE: ClassVar[MsgType] = MsgType.STOP
    FIELDS: ClassVar[tuple[Field, ...]] = LAYOUTS["stop"]


Message = (
    Hello
    | Sample
    | ReferenceUpdate
    | Fault
    | Joints
    | Ack
    | Nack
    | SetParams
    | SetMotionMode
    | Recalibrate
    | Ping
    | RequestHello
    | Stop
)
MESSAGE_CLASSES: dict[int, type] = {
    cls.TYPE: cls
    for cls in (
        Hello,
        Sample,
        ReferenceUpdate,
        Fault,
        Joints,
        Ack,
        Nack,
        SetParams,
        SetMotionMode,
        Recalibrate,
        Ping,
        RequestHello,
        Stop,
    )
}
COMMANDS = (SetParams, SetMotionMode, Recalibrate, Ping, RequestHello, Stop)
