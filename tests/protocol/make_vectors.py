"""Write protocol/vectors/{valid,invalid}.json: `python tests/protocol/make_vectors.py`.

Valid vectors are the host encoder's output for the messages below (their meaning is stored next to
the hex); the firmware encoder and pycddl check them independently. Invalid vectors are built by
hand from valid ones, each with the layer that must reject it and why.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import cbor2
from capskin.protocol import (
    Ack,
    ChannelConfig,
    ErrorCode,
    Fault,
    FaultCode,
    FaultSource,
    Flag,
    Hello,
    Joints,
    JointSource,
    MotionMode,
    MsgType,
    Nack,
    Param,
    Ping,
    Recalibrate,
    ReferenceUpdate,
    RequestHello,
    Sample,
    SetMotionMode,
    SetParams,
    Stop,
    encode,
    frame,
)
from capskin.protocol.framing import cobs_encode, crc16_xmodem
from capskin.protocol.keys import MAX_FRAME
from capskin.protocol.messages import MESSAGE_CLASSES

VECTORS = Path(__file__).resolve().parents[2] / "protocol" / "vectors"

OK = int(Flag.BASE_VALID)
CHANNELS = tuple(ChannelConfig(f"e{i}", 18000, 33000, 40_000_000, 1) for i in range(4))
PARAMS = {Param.N: 100, Param.ALPHA_FF: 500, Param.MAX_OFFSET_FF: 500, Param.TOUCH_OFFSET_FF: 1000}
PARAMS |= {Param.PERIOD_US: 10000, Param.FREEZE: 1, Param.DEBOUNCE: 3, Param.HYSTERESIS_FF: 200}
PARAMS |= {Param.STUCK_TIMEOUT: 3000}


def messages() -> list[tuple[str, str, Any]]:
    """(name, meaning, message) of every valid vector."""
    big = (1 << 28) - 1
    return [
        ("ping", "host ping, seq 1", Ping(1)),
        ("ping_seq_max", "ping at the last seq before the 2^16 wrap", Ping(0xFFFF)),
        ("request_hello", "host asks for hello again", RequestHello(2)),
        ("stop", "host tells the firmware to return to the REPL", Stop(3)),
        (
            "set_params",
            "n = 100 samples, alpha 500 fF, touch offset 1000 fF",
            SetParams(4, {Param.N: 100, Param.ALPHA_FF: 500, Param.TOUCH_OFFSET_FF: 1000}),
        ),
        ("set_motion_mode", "the robot is moving", SetMotionMode(5, MotionMode.MOVING)),
        ("recalibrate_all", "drop every channel's reference", Recalibrate(6)),
        ("recalibrate_ch2", "drop channel 2's reference", Recalibrate(7, ch=2)),
        ("ack_ping", "ack of ping seq 1 at device time 1 s", Ack(1, MsgType.PING, t_us=1_000_000)),
        ("ack_set_params", "ack of set_params seq 4", Ack(4, MsgType.SET_PARAMS)),
        (
            "nack_unknown_param",
            "set_params seq 4 refused: unknown parameter",
            Nack(4, MsgType.SET_PARAMS, ErrorCode.UNKNOWN_PARAM, detail="key 42"),
        ),
        (
            "hello",
            "4-channel FDC2214 board, 18 uH / 33 pF tanks, 40 MHz reference, 100 Hz",
            Hello("0.1.0", "rp2040-skin", 0x5449, 0x3055, CHANNELS, 10000, dict(PARAMS), 256),
        ),
        (
            "hello_joints",
            "1-channel board that reads 6 joint encoders",
            Hello("0.1.0", "enc", 0x5449, 0x3055, CHANNELS[:1], 5000, {Param.N: 50}, 512, n_joints=6),
        ),
        (
            "sample",
            "4 channels at rest, references valid; ch 1 in proximity",
            Sample(
                10,
                2_000_000,
                (38391010, 38390000, 38391500, 38392000),
                (38391000, 38391200, 38391500, 38392000),
                (0, 250, 0, 0),
                (OK, OK | int(Flag.PROXIMITY) | int(Flag.FROZEN), OK, OK),
            ),
        ),
        (
            "sample_edges",
            "extremes: raw 0 and full scale, t_us and seq just before wrapping, contact + saturated",
            Sample(
                0xFFFF,
                (1 << 30) - 1,
                (0, big),
                (0, big),
                (0, 1000),
                (int(Flag.SATURATED | Flag.STALE), int(Flag.CONTACT | Flag.PROXIMITY | Flag.BASE_VALID)),
            ),
        ),
        (
            "sample_joints",
            "2 channels and 6 joint angles in urad (negative ones too)",
            Sample(
                3, 40, (1000, 2000), (0, 0), (0, 0), (0, 0), joints_urad=(0, -1570796, 3141593, -1, 24, -25)
            ),
        ),
        (
            "sample_64",
            "64 channels, all bytes non-zero: COBS blocks of 254",
            Sample(300, 123, (big,) * 64, (big - 1,) * 64, (999,) * 64, (0x1FF,) * 64),
        ),
        (
            "reference_update",
            "ch 3 reference moved after a 100-sample still window",
            ReferenceUpdate(3, 38391000, 38390500, 100, 5_000_000),
        ),
        (
            "reference_update_absorb",
            "ch 1 took in a held level stiller than a hand (reason 2, absorb)",
            ReferenceUpdate(1, 38391000, 38300000, 100, 7_000_000, reason=2),
        ),
        (
            "fault",
            "chip watchdog on ch 0",
            Fault(FaultSource.CHANNEL, FaultCode.WATCHDOG, detail="ERR_WD", ch=0),
        ),
        ("fault_bare", "I2C failure, no detail", Fault(FaultSource.CHIP, FaultCode.I2C)),
        (
            "joints",
            "6 joint angles from the robot controller",
            Joints(77, (0, 1, -2, 3, -4, 5), JointSource.HOST),
        ),
    ]


def _json_fields(msg: Any) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(msg):
        value = getattr(msg, f.name)
        if isinstance(value, dict):
            value = {str(int(k)): v for k, v in value.items()}
        elif isinstance(value, tuple):
            value = [dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for v in value]
        out[f.name] = value
    return out


def message_from_meaning(type_name: str, fields: dict[str, Any]) -> Any:
    """Rebuild a message from a vector's JSON meaning (the inverse of _json_fields)."""
    cls = MESSAGE_CLASSES[MsgType[type_name.upper()]]
    kwargs: dict[str, Any] = {}
    for name, value in fields.items():
        if isinstance(value, dict):
            value = {int(k): v for k, v in value.items()}
        elif isinstance(value, list):
            value = tuple(ChannelConfig(**v) if isinstance(v, dict) else v for v in value)
        kwargs[name] = value
    return cls(**kwargs)


def _raw_frame(body: bytes) -> bytes:
    """Frame arbitrary bytes (no size check) with a correct CRC."""
    return cobs_encode(body + crc16_xmodem(body).to_bytes(2, "big")) + b"\x00"


def _payload(m: dict[int, Any]) -> bytes:
    return cbor2.dumps(m, canonical=True)


def valid() -> list[dict[str, Any]]:
    out = []
    for name, meaning, msg in messages():
        payload = encode(msg)
        out.append(
            {
                "name": name,
                "meaning": meaning,
                "type": type(msg).TYPE.name.lower(),
                "fields": _json_fields(msg),
                "payload_hex": payload.hex(),
                "frame_hex": frame(payload).hex(),
            }
        )
    # Accepted but not canonical: re-encoding gives canonical_hex.
    extension = _payload({0: 1, 1: 19, 2: 1, 1000: "future"})
    long_int = bytes.fromhex("a30001011302" + "190001")  # seq 1 in the 2-byte form
    for name, meaning, payload, msg in (
        ("ping_unknown_key", "ping with a key from a future minor version: ignored", extension, Ping(1)),
        ("ping_long_int", "ping whose seq uses a longer integer form than needed", long_int, Ping(1)),
    ):
        out.append(
            {
                "name": name,
                "meaning": meaning,
                "type": "ping",
                "fields": _json_fields(msg),
                "payload_hex": payload.hex(),
                "frame_hex": frame(payload).hex(),
                "canonical_hex": encode(msg).hex(),
            }
        )
    return out


def invalid() -> list[dict[str, Any]]:
    ping = encode(Ping(1))
    ping_frame = frame(ping)
    sample = Sample(10, 20, (1, 2), (3, 4), (0, 0), (4, 4))
    s = cbor2.loads(encode(sample))
    frames = [
        ("bad_crc", "ping with one payload byte changed", "bad_crc", _flip_payload(ping)),
        ("crc_swapped", "ping with its two CRC bytes swapped", "bad_crc", _swap_crc(ping)),
        (
            "truncated_frame",
            "ping frame cut short before its delimiter",
            "bad_cobs",
            ping_frame[:4] + b"\x00",
        ),
        (
            "truncated_crc",
            "ping missing its last CRC byte",
            "bad_crc",
            _raw_frame_nocrc(ping + crc16_xmodem(ping).to_bytes(2, "big")[:1]),
        ),
        ("cobs_overrun", "COBS block claims 4 bytes, 2 follow", "bad_cobs", bytes.fromhex("05112200")),
        ("runt", "a frame too short to hold a CRC", "bad_crc", bytes.fromhex("020100")),
        ("empty_payload", "CRC of an empty payload only", "bad_crc", _raw_frame(b"")),
        (
            "oversize",
            f"{MAX_FRAME} encoded bytes before the delimiter",
            "oversize",
            b"\x01" * MAX_FRAME + b"\x00",
        ),
    ]
    bad = [
        ("unknown_version", "protocol major 2", "version", {0: 2, 1: 19, 2: 1}),
        ("missing_version", "no envelope version", "version", {1: 19, 2: 1}),
        ("unknown_type", "message type 99", "unknown message type", {0: 1, 1: 99, 2: 1}),
        ("seq_text", "ping seq as text", "expected an unsigned integer", {0: 1, 1: 19, 2: "1"}),
        ("seq_negative", "ping seq -1", "expected an unsigned integer", {0: 1, 1: 19, 2: -1}),
        ("seq_float", "ping seq 1.5", "expected an unsigned integer", {0: 1, 1: 19, 2: 1.5}),
        ("seq_bool", "ping seq true", "expected an unsigned integer", {0: 1, 1: 19, 2: True}),
        ("seq_too_big", "seq 65536 (wraps at 2^16)", "exceeds", {0: 1, 1: 19, 2: 65536}),
        ("missing_seq", "ping without seq", "missing", {0: 1, 1: 19}),
        ("sample_no_t_us", "sample without t_us", "missing", {k: v for k, v in s.items() if k != 3}),
        ("sample_raw_29bit", "raw count above 28 bits", "exceeds", s | {4: [1 << 28, 2]}),
        ("sample_raw_float", "raw count as a float", "expected an unsigned integer", s | {4: [1.0, 2]}),
        ("sample_t_wrap", "t_us of 2^30 (wraps before)", "exceeds", s | {3: 1 << 30}),
        ("sample_lengths", "3 raw counts but 2 of the rest", "differ in length", s | {4: [1, 2, 3]}),
        ("sample_raw_map", "raw as a map", "expected an array", s | {4: {0: 1}}),
        ("params_text", "set_params value as text", "expected a map", {0: 1, 1: 16, 2: 1, 23: {0: "100"}}),
        ("hello_no_channels", "hello with channels not an array", "expected an array", _hello_with({21: 4})),
        ("not_a_map", "an array instead of a map", "not a CBOR map", [1, 19, 1]),
    ]
    out = [{"name": n, "why": w, "layer": "frame", "expect": e, "hex": b.hex()} for n, w, e, b in frames]
    for name, why, expect, value in bad:
        out.append(
            {"name": name, "why": why, "layer": "message", "expect": expect, "hex": _payload(value).hex()}
        )
    raw_bytes = [
        ("truncated_cbor", "ping payload cut inside the map", "CBOR", ping[:-1]),
        ("trailing_bytes", "a byte after the map", "after the CBOR message", ping + b"\x01"),
        (
            "tagged",
            "seq wrapped in a CBOR tag",
            "expected an unsigned integer",
            bytes.fromhex("a30001011302c101"),
        ),
    ]
    for name, why, expect, payload in raw_bytes:
        out.append({"name": name, "why": why, "layer": "message", "expect": expect, "hex": payload.hex()})
    return out


def _hello_with(change: dict[int, Any]) -> dict[int, Any]:
    h = cbor2.loads(encode(Hello("0.1.0", "b", 0x5449, 0x3055, CHANNELS[:1], 10000, {0: 100}, 256)))
    return h | change


def _flip_payload(payload: bytes) -> bytes:
    body = bytearray(payload + crc16_xmodem(payload).to_bytes(2, "big"))
    body[-3] ^= 0x01
    return cobs_encode(bytes(body)) + b"\x00"


def _swap_crc(payload: bytes) -> bytes:
    crc = crc16_xmodem(payload).to_bytes(2, "big")
    return cobs_encode(payload + crc[::-1]) + b"\x00"


def _raw_frame_nocrc(body: bytes) -> bytes:
    return cobs_encode(body) + b"\x00"


def main() -> int:
    VECTORS.mkdir(parents=True, exist_ok=True)
    for name, data in (("valid", valid()), ("invalid", invalid())):
        path = VECTORS / f"{name}.json"
        path.write_text(json.dumps(data, indent=1) + "\n")
        print(f"wrote {path} ({len(data)} vectors)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
