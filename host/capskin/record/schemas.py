"""Channel names and schemas shared by the MCAP recorder and the Foxglove server.

Device frames are recorded byte-exact as their CBOR payloads (message encoding `cbor`, with a real
Schema record so PlotJuggler does not skip the channel). Host-side channels are JSON with a JSON
Schema so Foxglove, Lichtblick and PlotJuggler plot them without plugins.
"""

from __future__ import annotations

import json

DEVICE_TOPIC = "/capskin/{board}/device"  # every device message, CBOR payload as received
LINK_TOPIC = "/capskin/{board}/link"  # connect / disconnect / gap events, JSON
JOINTS_TOPIC = "/capskin/joints"  # joint samples as fed to the model, JSON
DECISIONS_TOPIC = "/capskin/decisions"  # host decisions per frame, JSON

CBOR_SCHEMA_NAME = "capskin.wire.v1"
CBOR_SCHEMA_TEXT = (
    b"capskin device message, protocol v1: CBOR map with integer keys, see protocol/SPEC.md in the "
    b"capskin repository (envelope key 0 = major version, 1 = message type)."
)

_SENSOR = {
    "type": "object",
    "properties": {
        "c": {"type": ["number", "null"], "description": "electrode capacitance, pF (null: none)"},
        "base": {"type": ["number", "null"], "description": "reference in use, pF (null: none)"},
        "proximity": {"type": ["number", "null"], "minimum": 0, "maximum": 1, "description": "null: unknown"},
        "contact": {"type": ["boolean", "null"], "description": "null: unknown"},
        "mode": {"type": "string", "description": "device, paused, moving, ..., unknown (no usable frame)"},
        "degraded": {"type": "boolean"},
        "flags": {"type": "integer", "minimum": 0, "description": "device flag bits (absent in CSV replay)"},
        "device_moving": {"type": "boolean", "description": "MOVING flag: device standstill updates held"},
        "disagree": {"type": "boolean", "description": "device and pose model differ (with joints)"},
    },
    "required": ["c", "base", "proximity", "contact", "mode", "degraded"],
    "additionalProperties": False,
}

_UNKNOWN_SENSOR = {  # a board without a usable frame: nothing known, degraded
    "properties": {
        "c": {"type": "null"},
        "base": {"type": "null"},
        "proximity": {"type": "null"},
        "contact": {"type": "null"},
        "mode": {"const": "unknown"},
        "degraded": {"const": True},
    },
}

# What capskin.pipeline.decisions.decision_record writes (daemon, MCAP and CSV replay alike);
# tests check every output's records against it.
DECISIONS_SCHEMA = {
    "title": "capskin.Decisions",
    "type": "object",
    "properties": {
        "timestamp": {"type": "number", "description": "host time of the frame, s since the epoch"},
        "t": {"type": "number", "description": "same as timestamp (replay output key)"},
        "board": {"type": "string", "description": "absent in CSV and bag replay"},
        "seq": {"type": "integer", "minimum": 0, "description": "the frame's sequence number"},
        "joints_stale": {"type": "boolean", "description": "only with joints configured"},
        "link": {
            "type": "string",
            "description": "only in unknown records: the board's link state (closed, handshake, failed, "
            "late, bad frame)",
        },
        "sensors": {"type": "object", "additionalProperties": _SENSOR},
    },
    "required": ["timestamp", "t", "sensors"],
    "additionalProperties": False,
    "allOf": [
        {  # an unknown record: a board and its link state, no frame, every sensor unknown
            "if": {"required": ["link"]},
            "then": {
                "required": ["board"],
                "not": {"required": ["seq"]},
                "properties": {"sensors": {"additionalProperties": _UNKNOWN_SENSOR}},
            },
        }
    ],
}

JOINTS_SCHEMA = {
    "title": "capskin.Joints",
    "type": "object",
    "properties": {
        "timestamp": {"type": "number", "description": "host time of the sample, s since the epoch"},
        "source": {"type": "string"},
        "angles_rad": {"type": "object", "additionalProperties": {"type": "number"}},
    },
    "required": ["timestamp", "angles_rad"],
}

LINK_SCHEMA = {
    "title": "capskin.LinkEvent",
    "type": "object",
    "properties": {
        "timestamp": {"type": "number"},
        "event": {
            "type": "string",
            "enum": ["connected", "disconnected", "gap", "error", "reference_update"],
        },
        "detail": {"type": "string"},
        "lost": {"type": "integer", "description": "frames missing (gap), from sequence numbers"},
        "ch": {"type": "integer", "description": "reference_update: the board's channel"},
        "sensor": {"type": "string", "description": "reference_update: the configured sensor ('' if none)"},
        "old_pf": {"type": ["number", "null"], "description": "reference_update: before (null: none), pF"},
        "new_pf": {"type": ["number", "null"], "description": "reference_update: the new reference, pF"},
        "window": {"type": "integer", "description": "reference_update: samples of the still window"},
        "t_us": {"type": "integer", "description": "reference_update: device time at the window's end"},
        "reason": {
            "type": ["string", "null"],
            "description": "reference_update: first, absorb, recalibrate, moved (null: not sent)",
        },
    },
    "required": ["timestamp", "event"],
}

JSON_SCHEMAS = {"decisions": DECISIONS_SCHEMA, "joints": JOINTS_SCHEMA, "link": LINK_SCHEMA}


def kind_of(topic: str) -> str:
    """Which schema a topic uses: 'device' (CBOR) or one of JSON_SCHEMAS."""
    if topic.endswith("/device"):
        return "device"
    if topic.endswith("/link"):
        return "link"
    if topic == JOINTS_TOPIC:
        return "joints"
    if topic == DECISIONS_TOPIC:
        return "decisions"
    raise ValueError(f"unknown topic {topic!r}")


def schema_bytes(kind: str) -> bytes:
    return json.dumps(JSON_SCHEMAS[kind], separators=(",", ":"), sort_keys=True).encode()
