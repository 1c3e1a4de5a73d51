"""Key expressions, CDR round trips of the decision messages, and the JointState checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.config import EXAMPLE_TOML, loads_config
from capskin.config.schema import JOINT_STATE_RIHS01
from capskin.joints.sources import JointInput
from capskin.joints.zenoh_source import JOINT_STATE, ZenohJointSource
from capskin.ros2 import cdr, keys
from capskin.ros2.messages import ERROR, OK, WARN, ros_messages
from hypothesis import given, settings
from hypothesis import strategies as st


def test_rmw_zenoh_and_bridge_keys():
    h = cdr.type_hash(JOINT_STATE)
    assert h == JOINT_STATE_RIHS01  # the config default is the type's real RIHS01 hash
    assert keys.topic_key("rmw_zenoh", 0, "/joint_states", JOINT_STATE, h) == (
        f"0/joint_states/sensor_msgs::msg::dds_::JointState_/{h}"
    )
    assert keys.topic_key("rmw_zenoh", 7, "/arm/joint_states", JOINT_STATE, h).startswith(
        "7/arm/joint_states/"
    )
    assert keys.topic_key("bridge", 0, "/arm/joint_states", JOINT_STATE, h) == "arm/joint_states"
    assert (
        keys.topic_pattern("rmw_zenoh", 0, "/j", JOINT_STATE) == "0/j/sensor_msgs::msg::dds_::JointState_/*"
    )
    for bad in ("joint_states", "/a/", "/a//b"):
        with pytest.raises(ValueError):
            keys.topic_key("bridge", 0, bad, JOINT_STATE, h)
    with pytest.raises(ValueError):
        keys.topic_key("dds", 0, "/a", JOINT_STATE, h)


sensor = st.fixed_dictionaries(
    {
        "c": st.one_of(st.none(), st.floats(0, 1000)),
        "base": st.one_of(st.none(), st.floats(0, 1000)),
        "proximity": st.floats(0, 1),
        "contact": st.booleans(),
        "mode": st.sampled_from(["device", "paused", "still", "moving", "learning"]),
        "degraded": st.booleans(),
        "flags": st.integers(0, 0xFFFF),
    }
)
decision = st.fixed_dictionaries(
    {
        "timestamp": st.floats(0, 2.1e9),  # ROS Time.sec is int32: up to 2038
        "board": st.sampled_from(["board0", "b1"]),
        "seq": st.integers(0, 2**32 - 1),
        "joints_stale": st.booleans(),
        "sensors": st.dictionaries(st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True), sensor, max_size=6),
    }
)


@settings(max_examples=60, deadline=None)
@given(decision)
def test_decision_messages_round_trip_through_cdr(d):
    got = {}
    for topic, ros_type, m in ros_messages(d, "arm"):
        back = cdr.deserialize(cdr.serialize(m, ros_type), ros_type)
        got[topic] = back
    base = f"/capskin/arm/{d['board']}"
    frame, diag = got[f"{base}/frame"], got[f"{base}/diagnostics"]
    assert frame.seq == d["seq"] and frame.joints_stale == d["joints_stale"] and frame.board == d["board"]
    t_ns = frame.header.stamp.sec * 10**9 + frame.header.stamp.nanosec
    assert abs(t_ns - d["timestamp"] * 1e9) <= 1 and 0 <= frame.header.stamp.nanosec < 10**9
    assert [s.name for s in frame.sensors] == list(d["sensors"])
    for s, st_ in zip(frame.sensors, diag.status, strict=True):
        want = d["sensors"][s.name]
        assert s.contact == want["contact"] and s.degraded == want["degraded"] and s.mode == want["mode"]
        assert math.isclose(s.proximity, want["proximity"], rel_tol=1e-6, abs_tol=1e-7)
        assert (
            math.isnan(s.c_pf)
            if want["c"] is None
            else math.isclose(s.c_pf, want["c"], rel_tol=1e-6, abs_tol=1e-6)
        )
        level = (
            ERROR if want["degraded"] else WARN if (want["mode"] == "learning" or d["joints_stale"]) else OK
        )
        assert st_.level == level  # degraded is never reported as OK
        prox = got[f"{base}/{s.name}/proximity"].data
        assert 0.0 <= prox <= 1.0 and got[f"{base}/{s.name}/contact"].data == want["contact"]


def joint_state(t_s: float, names, positions) -> bytes:
    t = cdr.types()
    msg = t[JOINT_STATE](
        header=t["std_msgs/msg/Header"](stamp=cdr.stamp(t_s), frame_id=""),
        name=list(names),
        position=np.asarray(positions, dtype=np.float64),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
    return cdr.serialize(msg, JOINT_STATE)


@pytest.fixture(scope="module")
def source():
    text = EXAMPLE_TOML.replace('source = "none"', 'source = "zenoh"').replace(
        'listen = ["tcp/127.0.0.1:0"]', "listen = []"
    )
    text = text.replace('connect = ["tcp/127.0.0.1:7447"]', "connect = []")  # a session alone
    text = text.replace('[joints.map.j1]\nfrom = "j1"', '[joints.map.j1]\nfrom = "shoulder"')
    cfg = loads_config(text)
    src = ZenohJointSource(JointInput(cfg.joints.names, 0.1, cfg.joints.mapping), cfg, clock=lambda: 99.0)
    yield src
    src.close()


def fresh(src: ZenohJointSource) -> ZenohJointSource:
    src.joints = JointInput(src.joints.names, 0.1, src.joints.maps)
    src.bad.clear()
    return src


KEY = keys.topic_key("rmw_zenoh", 0, "/joint_states", JOINT_STATE, JOINT_STATE_RIHS01)
WRONG_HASH_KEY = keys.topic_key("rmw_zenoh", 0, "/joint_states", JOINT_STATE, "RIHS01_" + "0" * 64)


def test_good_joint_state_is_mapped_by_name_with_the_header_stamp(source):
    src = fresh(source)
    assert src.handle(KEY, joint_state(12.5, ["j2", "wrist", "shoulder"], [0.2, 9.0, -0.1]))
    js = src.joints.buffer.at(12.5)
    assert not js.stale and js.angles_rad.tolist() == [-0.1, 0.2]
    assert src.handle(KEY, joint_state(0.0, ["shoulder", "j2"], [0.0, 0.0]))  # unset stamp: receive time
    assert src.joints.buffer.newest_t_s() == 99.0


@pytest.mark.parametrize(
    ("key", "payload", "reason"),
    [
        (
            KEY.rsplit("/", 1)[0] + "/RIHS01_" + "0" * 64,
            joint_state(1.0, ["shoulder", "j2"], [0, 0]),
            "type_hash",
        ),
        (KEY, b"\x00\x01\x00\x00\x07", "malformed"),
        (KEY, joint_state(1.0, ["elbow", "j2"], [0.1, 0.2]), "names"),
        (KEY, joint_state(1.0, ["shoulder", "j2"], [math.nan, 0.2]), "nan"),
        (KEY, joint_state(1.0, ["shoulder", "j2"], [math.inf, 0.2]), "nan"),
        (KEY, joint_state(1.0, ["shoulder", "j2"], [0.1]), "malformed"),
    ],
)
def test_bad_joint_state_is_counted_by_reason_and_never_used(source, key, payload, reason):
    src = fresh(source)
    assert not src.handle(key, payload)
    assert src.bad == {reason: 1} and src.joints.n_bad == 1 and len(src.joints.buffer) == 0
    assert src.joints.buffer.at(1.0).stale
    assert f"{reason} 1" in src.summary()


def test_an_older_stamp_is_counted_not_used(source):
    src = fresh(source)
    assert src.handle(KEY, joint_state(5.0, ["shoulder", "j2"], [0.1, 0.2]))
    assert not src.handle(KEY, joint_state(4.0, ["shoulder", "j2"], [0.3, 0.3]))
    assert src.bad == {"old": 1} and src.joints.buffer.at(5.0).angles_rad.tolist() == [0.1, 0.2]


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_never_crash_and_never_push_a_wrong_joint(source, data):
    src = fresh(source)
    used = src.handle(KEY, data)
    if used:  # garbage that happens to be a valid JointState with our names and finite positions
        assert len(src.joints.buffer) == 1 and np.all(np.isfinite(src.joints.buffer.at(0.0).angles_rad))
    else:
        assert len(src.joints.buffer) == 0 and sum(src.bad.values()) == 1


@given(
    st.integers(-(2**63), 2**63 - 1), st.integers(-(2**63), 2**63 - 1), st.binary(min_size=16, max_size=16)
)
def test_rmw_zenoh_attachment_round_trips(seq, t_ns, gid):
    from capskin.ros2 import attachment

    data = attachment.encode(seq, t_ns, gid)
    assert attachment.decode(data) == (seq, t_ns, gid)
    from zenoh import ZBytes
    from zenoh.ext import Int64, z_deserialize

    layout = tuple[str, Int64, str, Int64, str, bytes]  # Zenoh's own reading of it agrees
    assert z_deserialize(layout, ZBytes(data)) == (
        "sequence_number",
        seq,
        "source_timestamp",
        t_ns,
        "source_gid",
        gid,
    )
    assert data.startswith(b"\x0fsequence_number")  # Zenoh's serializer: LEB128 length, then the text


@given(st.one_of(st.binary(max_size=80), st.binary(max_size=8).map(lambda b: b"\x0fsequence_number" + b)))
def test_foreign_attachments_are_refused_not_raised(data):
    from capskin.ros2 import attachment

    got = attachment.decode(data)
    assert got is None or len(got[2]) == 16


def test_gids_are_stable_per_key_and_differ_between_keys():
    from capskin.ros2 import attachment

    assert attachment.gid_for("z1", "a") == attachment.gid_for("z1", "a") != attachment.gid_for("z1", "b")
    with pytest.raises(ValueError):
        attachment.encode(1, 2, b"short")


def test_per_sensor_topics_can_be_left_out():
    reading = {"c": 68.0, "base": 68.0, "proximity": 0.0, "contact": False}
    reading |= {"mode": "still", "degraded": False}
    d = {"timestamp": 1.0, "board": "b0", "seq": 1, "sensors": {"s0": reading, "s1": reading}}
    every = [t for t, _, _ in ros_messages(d, "arm")]
    frames = [t for t, _, _ in ros_messages(d, "arm", per_sensor=False)]
    assert len(every) == 2 + 2 * 2 and frames == ["/capskin/arm/b0/diagnostics", "/capskin/arm/b0/frame"]


def test_an_unknown_record_is_never_published_as_a_clear_bool():
    """Board not live: no reading, so no Bool `false` or Float32 on the per-sensor topics (they go
    silent); diagnostics say ERROR and the frame says degraded."""
    unknown = {"c": None, "base": None, "proximity": None, "contact": None}
    unknown |= {"mode": "unknown", "degraded": True}
    d = {"timestamp": 2.0, "t": 2.0, "board": "b0", "link": "closed", "sensors": {"s0": unknown}}
    msgs = {t: m for t, _, m in ros_messages(d, "arm")}
    assert set(msgs) == {"/capskin/arm/b0/diagnostics", "/capskin/arm/b0/frame"}
    assert [st.level for st in msgs["/capskin/arm/b0/diagnostics"].status] == [ERROR]
    assert all(x.degraded for x in msgs["/capskin/arm/b0/frame"].sensors)
