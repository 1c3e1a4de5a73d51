"""Typed messages of protocol v1 (protocol/SPEC.md, layer 3); the wire layout is in FIELDS.

Every value is an integer in the link's units (counts, fF, nH, Hz, us, urad); floats appear only in
derived properties. Optional fields are None when the key is absent, so decode/encode is byte-exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar

from capskin.protocol.keys import Key, MsgType, Param

# Field kinds on the wire: u uint, i int, s text, d {uint: int}, U [uint], I [int], C [channel map].
# FIELDS rows: (attribute, key, kind, required, largest value or None).
Field = tuple[str, Key, str, bool, int | None]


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

    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("name", Key.NAME, "s", True, None),
        ("l_nh", Key.L_NH, "u", True, None),
        ("c_tank_ff", Key.C_TANK_FF, "u", True, None),
        ("f_ref_hz", Key.F_REF_HZ, "u", True, None),
        ("fin_sel", Key.FIN_SEL, "u", True, 3),
    )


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
    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("minor", Key.MINOR, "u", True, None),
        ("fw_version", Key.FW_VERSION, "s", True, None),
        ("board", Key.BOARD, "s", True, None),
        ("chip_mfr", Key.CHIP_MFR, "u", True, 0xFFFF),
        ("chip_dev", Key.CHIP_DEV, "u", True, 0xFFFF),
        ("channels", Key.CHANNELS, "C", True, None),
        ("period_us", Key.PERIOD_US, "u", True, None),
        ("params", Key.PARAMS, "d", True, None),
        ("max_frame", Key.MAX_FRAME, "u", True, None),
        ("n_joints", Key.N_JOINTS, "u", False, None),
        ("chip_mfrs", Key.CHIP_MFRS, "U", False, 0xFFFF),
        ("chip_devs", Key.CHIP_DEVS, "U", False, 0xFFFF),
    )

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
    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("seq", Key.SEQ, "u", True, 0xFFFF),
        ("t_us", Key.T_US, "u", True, (1 << 30) - 1),
        ("raw", Key.RAW, "U", True, (1 << 28) - 1),
        ("base", Key.BASE, "U", True, (1 << 28) - 1),
        ("prox", Key.PROX, "U", True, 0xFFFF),
        ("flags", Key.FLAGS, "U", True, 0xFFFF),
        ("joints_urad", Key.JOINTS, "I", False, None),
    )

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
    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("ch", Key.CH, "u", True, None),
        ("old", Key.OLD, "u", True, (1 << 28) - 1),
        ("new", Key.NEW, "u", True, (1 << 28) - 1),
        ("window", Key.WINDOW, "u", True, None),
        ("t_us", Key.T_US, "u", True, (1 << 30) - 1),
        ("reason", Key.REASON, "u", False, None),
    )


@dataclass(frozen=True)
class Fault:
    """A device fault: source (FaultSource), code (FaultCode), optional text and channel."""

    source: int
    code: int
    detail: str | None = None
    ch: int | None = None

    TYPE: ClassVar[MsgType] = MsgType.FAULT
    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("ch", Key.CH, "u", False, None),
        ("source", Key.SOURCE, "u", True, None),
        ("code", Key.CODE, "u", True, None),
        ("detail", Key.DETAIL, "s", False, None),
    )


@dataclass(frozen=True)
class Joints:
    """Joint angles (urad on the wire) at device time t_us, from a JointSource."""

    t_us: int
    angles_urad: tuple[int, ...]
    source: int

    TYPE: ClassVar[MsgType] = MsgType.JOINTS
    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("t_us", Key.T_US, "u", True, (1 << 30) - 1),
        ("angles_urad", Key.JOINTS, "I", True, None),
        ("source", Key.SOURCE, "u", True, None),
    )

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
    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("seq", Key.SEQ, "u", True, 0xFFFF),
        ("t_us", Key.T_US, "u", False, (1 << 30) - 1),
        ("cmd", Key.CMD, "u", True, None),
    )


@dataclass(frozen=True)
class Nack:
    """The command with this seq and type was refused with an ErrorCode (and optional text)."""

    seq: int
    cmd: int
    code: int
    detail: str | None = None

    TYPE: ClassVar[MsgType] = MsgType.NACK
    FIELDS: ClassVar[tuple[Field, ...]] = (
        ("seq", Key.SEQ, "u", True, 0xFFFF),
        ("code", Key.CODE, "u", True, None),
        ("detail", Key.DETAIL, "s", False, None),
        ("cmd", Key.CMD, "u", True, None),
    )


_SEQ: Field = ("seq", Key.SEQ, "u", True, 0xFFFF)


@dataclass(frozen=True)
class SetParams:
    """Host command: set run-time parameters {Param: int}; the device acks or nacks all of them."""

    seq: int
    params: dict[int, int]

    TYPE: ClassVar[MsgType] = MsgType.SET_PARAMS
    FIELDS: ClassVar[tuple[Field, ...]] = (_SEQ, ("params", Key.PARAMS, "d", True, None))


@dataclass(frozen=True)
class SetMotionMode:
    """Host command: the robot's motion state (MotionMode) as the host knows it."""

    seq: int
    mode: int

    TYPE: ClassVar[MsgType] = MsgType.SET_MOTION_MODE
    FIELDS: ClassVar[tuple[Field, ...]] = (_SEQ, ("mode", Key.MODE, "u", True, None))


@dataclass(frozen=True)
class Recalibrate:
    """Host command: drop the reference of one channel, or of all when ch is None."""

    seq: int
    ch: int | None = None

    TYPE: ClassVar[MsgType] = MsgType.RECALIBRATE
    FIELDS: ClassVar[tuple[Field, ...]] = (_SEQ, ("ch", Key.CH, "u", False, None))


@dataclass(frozen=True)
class Ping:
    """Host command: answer with an ack carrying the device time (for clock alignment)."""

    seq: int

    TYPE: ClassVar[MsgType] = MsgType.PING
    FIELDS: ClassVar[tuple[Field, ...]] = (_SEQ,)


@dataclass(frozen=True)
class RequestHello:
    """Host command: send hello again (e.g. after the host reconnects)."""

    seq: int

    TYPE: ClassVar[MsgType] = MsgType.REQUEST_HELLO
    FIELDS: ClassVar[tuple[Field, ...]] = (_SEQ,)


@dataclass(frozen=True)
class Stop:
    """Host command: ack, stop sampling and return to the REPL (for mpremote / capskin flash)."""

    seq: int

    TYPE: ClassVar[MsgType] = MsgType.STOP
    FIELDS: ClassVar[tuple[Field, ...]] = (_SEQ,)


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
