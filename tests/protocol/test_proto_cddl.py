"""The CDDL as it is (its first rule, `capskin-message`, as the root, as any validator takes it)
accepts every valid vector and every encoded message, extension keys included, and rejects every
invalid message vector it can see; what CDDL cannot say is listed, and checked to stay so."""

from __future__ import annotations

import re

import cbor2
import pycddl
import pytest
from capskin.protocol import Deframer, decode, encode
from capskin.protocol.keys import LAYOUTS, Key
from hypothesis import given, settings
from hypothesis import strategies as st
from proto_util import CDDL_PATH, VECTORS_DIR, fw_wire, load_vectors
from test_proto_codec import messages

SCHEMA = pycddl.Schema(CDDL_PATH.read_text())
VALID = load_vectors("valid")
MESSAGE_BAD = [v for v in load_vectors("invalid") if v["layer"] == "message"]
FRAME_BAD = [v for v in load_vectors("invalid") if v["layer"] == "frame"]
# Invalid message vectors no CDDL validator can refuse, and why (the decoders do refuse them)
BEYOND_CDDL = {
    "sample_lengths": "the per-channel arrays of one sample have one length: CDDL has no such rule",
    "trailing_bytes": "bytes after the one CBOR item: the validator reads one item, the framing ends it",
}
LAST_KEY = max(Key)  # keys above it are a later minor version's: the extension point


def _valid(payload: bytes) -> bool:
    try:
        SCHEMA.validate_cbor(payload)
    except pycddl.ValidationError:
        return False
    return True


@pytest.mark.parametrize("vec", VALID, ids=lambda v: v["name"])
def test_every_valid_vector_is_valid_cddl(vec):
    assert _valid(bytes.fromhex(vec["payload_hex"])), vec["name"]


def test_unknown_key_vector_is_valid_cddl():
    """SPEC: unknown keys are ignored; the CDDL's extension point says the same."""
    vec = next(v for v in VALID if v["name"] == "ping_unknown_key")
    assert max(cbor2.loads(bytes.fromhex(vec["payload_hex"]))) > LAST_KEY
    assert _valid(bytes.fromhex(vec["payload_hex"]))


@pytest.mark.parametrize("vec", MESSAGE_BAD, ids=lambda v: v["name"])
def test_every_invalid_message_vector_is_rejected(vec):
    payload = bytes.fromhex(vec["hex"])
    if vec["name"] in BEYOND_CDDL:
        assert _valid(payload), f"the CDDL now rejects {vec['name']}: drop it from BEYOND_CDDL"
    else:
        assert not _valid(payload), vec["name"]


@pytest.mark.parametrize("vec", FRAME_BAD, ids=lambda v: v["name"])
def test_damaged_frames_give_the_validator_nothing_and_are_no_message(vec):
    """A damaged frame yields no payload to validate; its raw bytes are no valid message either."""
    data = bytes.fromhex(vec["hex"])
    assert Deframer().feed(data) == []
    assert not _valid(data)


def test_beyond_cddl_names_real_vectors():
    assert set(BEYOND_CDDL) <= {v["name"] for v in MESSAGE_BAD}


@settings(max_examples=200, deadline=None)
@given(messages)
def test_every_encoded_message_is_valid_cddl(msg):
    assert _valid(encode(msg))


scalars = st.integers(-(2**63), 2**64 - 1) | st.text(max_size=8) | st.binary(max_size=8) | st.booleans()
extension_values = (
    scalars | st.lists(scalars, max_size=3) | st.dictionaries(st.integers(0, 99), scalars, max_size=3)
)


@settings(max_examples=200, deadline=None)
@given(
    vec=st.sampled_from(VALID),
    extra=st.dictionaries(st.integers(LAST_KEY + 1, 2**32), extension_values, min_size=1, max_size=3),
)
def test_extension_keys_are_valid_and_ignored_by_both_decoders(vec, extra):
    """Any later key with any value: the CDDL accepts it, host and firmware decode what they did."""
    payload = bytes.fromhex(vec["payload_hex"])
    extended = cbor2.dumps({**cbor2.loads(payload), **extra}, canonical=True)
    assert _valid(extended)
    assert decode(extended) == decode(payload)
    w = fw_wire()
    assert w.decode_message(extended) == w.decode_message(payload)


def test_vector_files_are_the_ones_checked():
    assert sorted(p.name for p in VECTORS_DIR.glob("*.json")) == ["invalid.json", "valid.json"]


def _cddl_bodies() -> dict[str, dict[str, bool]]:
    """{message: {key name: required}} from the CDDL's `<message>-body = ( ... )` groups and the
    channel map."""
    text = re.sub(r"[ \t]*;[^\n]*", "", CDDL_PATH.read_text())  # without comments
    groups = dict(re.findall(r"^([a-z-]+)-body = \((.*?)\)$", text, re.M | re.S))
    groups["channel"] = re.search(r"^channel = \{(.*?)\}$", text, re.M | re.S).group(1)
    out = {}
    for name, body in groups.items():
        entries = re.findall(r"(\?\s*)?k-([a-z-]+) =>", body)
        out[name.replace("-", "_")] = {k.replace("-", "_"): not opt for opt, k in entries if k != "type"}
    return out


def test_cddl_says_what_the_layout_table_says():
    """Every message's keys, and which are optional, are the same in the CDDL and in keys.toml."""
    layouts = {
        name: {Key(int(key)).name.lower(): required for _, key, _, required, _ in rows}
        for name, rows in LAYOUTS.items()
    }
    assert _cddl_bodies() == layouts
