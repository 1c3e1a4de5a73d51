"""Every vector: byte-exact on the host and in firmware/wire.py (CPython and real MicroPython), CDDL-valid;
every invalid vector rejected by the deframer, the decoder or the validator."""

from __future__ import annotations

import json

import cbor2
import pytest
from capskin.protocol import Deframer, ProtocolError, decode, encode, frame
from capskin.protocol.keys import MAX_FRAME, MsgType
from make_vectors import message_from_meaning
from proto_util import VECTORS_DIR, cddl_for, cddl_rule, load_vectors

VALID = load_vectors("valid")
INVALID = load_vectors("invalid")
FRAME_BAD = [v for v in INVALID if v["layer"] == "frame"]
MESSAGE_BAD = [v for v in INVALID if v["layer"] == "message"]


def test_corpus_covers_the_issue():
    names = {v["name"] for v in INVALID}
    assert {"bad_crc", "truncated_frame", "unknown_version", "oversize", "seq_text"} <= names
    assert {v["type"] for v in VALID} == {t.name.lower() for t in MsgType}


@pytest.mark.parametrize("vec", VALID, ids=lambda v: v["name"])
def test_host_valid_vector(vec):
    payload = bytes.fromhex(vec["payload_hex"])
    framed = bytes.fromhex(vec["frame_hex"])
    msg = decode(payload)
    assert msg == message_from_meaning(vec["type"], vec["fields"])
    assert encode(msg).hex() == vec.get("canonical_hex", vec["payload_hex"])
    assert frame(payload) == framed
    deframer = Deframer()
    assert deframer.feed(framed) == [payload]
    cddl_for(cddl_rule(vec["type"])).validate_cbor(payload)


@pytest.mark.parametrize("vec", FRAME_BAD, ids=lambda v: v["name"])
def test_host_rejects_damaged_frame(vec):
    deframer = Deframer()
    good = frame(encode(message_from_meaning("ping", {"seq": 9})))
    assert deframer.feed(bytes.fromhex(vec["hex"]) + good) == [good[:-1] and decode_payload(good)]
    assert getattr(deframer.stats, vec["expect"]) == 1
    assert deframer.stats.damaged == 1


def decode_payload(framed: bytes) -> bytes:
    from capskin.protocol import unframe

    return unframe(framed[:-1])


@pytest.mark.parametrize("vec", MESSAGE_BAD, ids=lambda v: v["name"])
def test_host_rejects_bad_message(vec):
    payload = bytes.fromhex(vec["hex"])
    with pytest.raises(ProtocolError, match=vec["expect"]):
        decode(payload)


def test_version_error_names_both_versions():
    vec = next(v for v in MESSAGE_BAD if v["name"] == "unknown_version")
    with pytest.raises(ProtocolError, match=r"version 2 not supported \(this host speaks 1\)"):
        decode(bytes.fromhex(vec["hex"]))


def test_cddl_rejects_what_it_can_see():
    """The validator alone catches wrong types, ranges, missing keys and the wrong version."""
    for name in (
        "unknown_version",
        "seq_text",
        "seq_float",
        "seq_too_big",
        "missing_seq",
        "sample_raw_29bit",
    ):
        vec = next(v for v in MESSAGE_BAD if v["name"] == name)
        m = cbor2.loads(bytes.fromhex(vec["hex"]))
        rule = cddl_rule(MsgType(m[1]).name.lower())
        with pytest.raises(Exception, match="validat"):
            cddl_for(rule).validate_cbor(bytes.fromhex(vec["hex"]))


# One body for both interpreters: it reads the vectors from /vectors/*.json and prints one line per check.
FIRMWARE_CHECK = r"""
import json
import wire
valid = json.loads(open("vectors/valid.json").read())
invalid = json.loads(open("vectors/invalid.json").read())

def unhex(s):
    return bytes(int(s[i:i + 2], 16) for i in range(0, len(s), 2))

for v in valid:
    payload = unhex(v["payload_hex"])
    framed = unhex(v["frame_hex"])
    d = wire.Deframer(%(max_frame)d)
    got = [bytes(p) for p in d.feed(framed, len(framed))]
    assert got == [payload], v["name"]
    t, body = wire.decode_message(payload)
    want = unhex(v.get("canonical_hex", v["payload_hex"]))
    again = wire.encode_frame(t, body)
    d2 = wire.Deframer(%(max_frame)d)
    assert [bytes(p) for p in d2.feed(again, len(again))] == [want], v["name"]
    if "canonical_hex" not in v:
        assert again == framed, v["name"]
    if v["type"] == "sample":
        f = v["fields"]
        nj = len(f["joints_urad"]) if f["joints_urad"] else 0
        packer = wire.SamplePacker(len(f["raw"]), nj)
        mv = packer.pack(f["seq"], f["t_us"], f["raw"], f["base"], f["prox"], f["flags"], f["joints_urad"])
        assert bytes(mv) == framed, v["name"]
    print("ok", v["name"])

for v in invalid:
    data = unhex(v["hex"])
    if v["layer"] == "frame":
        d = wire.Deframer(%(max_frame)d)
        assert [bytes(p) for p in d.feed(data, len(data))] == [], v["name"]
        counts = {"bad_crc": d.bad_crc, "bad_cobs": d.bad_cobs, "oversize": d.oversize}
        assert counts[v["expect"]] == 1 and sum(counts.values()) == 1, (v["name"], counts)
    else:
        try:
            wire.decode_message(data)
        except ValueError as e:
            pass
        else:
            raise AssertionError("accepted " + v["name"])
    print("rejected", v["name"])
"""


def test_firmware_vectors(runtime):
    files = {f"/vectors/{p.name}": p.read_bytes() for p in VECTORS_DIR.glob("*.json")}
    out = runtime.run(FIRMWARE_CHECK % {"max_frame": MAX_FRAME}, files=files, timeout=120).text
    lines = out.split("\n")
    assert sum(line.startswith("ok ") for line in lines) == len(VALID)
    assert sum(line.startswith("rejected ") for line in lines) == len(INVALID)


def test_vectors_are_json_with_hex():
    for path in VECTORS_DIR.glob("*.json"):
        for vec in json.loads(path.read_text()):
            for key in ("payload_hex", "frame_hex", "hex"):
                if key in vec:
                    bytes.fromhex(vec[key])
