"""The ready layouts in examples/ are valid and name only topics and fields capskin sends.

Sensor and joint names are the demo scenario's (what `./tools/demo` and its recording have)."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

from capskin.paths import REPO_ROOT
from capskin.record import schemas
from capskin.sim import scenarios

DEMO = scenarios.get("demo", 0)
SENSOR_FIELDS = set(schemas.DECISIONS_SCHEMA["properties"]["sensors"]["additionalProperties"]["properties"])
LINK_FIELDS = set(schemas.LINK_SCHEMA["properties"])


def _check_foxglove_path(path: str) -> None:
    topic, _, fields = path.partition(".")
    if topic == schemas.DECISIONS_TOPIC and not fields:
        return  # the whole message (a raw messages panel)
    if topic == schemas.DECISIONS_TOPIC:
        sensors, name, field = fields.split(".")
        assert sensors == "sensors" and name in DEMO.electrode_names and field in SENSOR_FIELDS, path
    elif topic == schemas.JOINTS_TOPIC:
        angles, joint = fields.split(".")
        assert angles == "angles_rad" and joint in DEMO.joint_names, path
    else:
        assert topic == schemas.LINK_TOPIC.format(board="board0"), path
        assert not fields or fields in LINK_FIELDS, path


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def test_foxglove_layout_names_capskin_topics_and_fields():
    layout = json.loads((REPO_ROOT / "examples" / "foxglove_layout.json").read_text())
    panels = _panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])  # every panel placed, none missing
    paths = []
    for panel_id, cfg in layout["configById"].items():
        kind = panel_id.split("!")[0]
        assert kind in ("Plot", "RawMessages"), panel_id
        paths += [p["value"] for p in cfg.get("paths", [])]
        if "topicPath" in cfg:
            paths.append(cfg["topicPath"])
    assert len(paths) > 5
    for p in paths:
        _check_foxglove_path(p)
    for name in DEMO.electrode_names:  # each sensor's proximity and contact are plotted
        assert f"{schemas.DECISIONS_TOPIC}.sensors.{name}.proximity" in paths
        assert f"{schemas.DECISIONS_TOPIC}.sensors.{name}.contact" in paths


def test_plotjuggler_layout_names_the_udp_series():
    """UDP datagrams are the decision messages (and reference updates), flattened by PlotJuggler's
    JSON parser to /sensors/<name>/<field> and /reference_update/<name>/new_pf."""
    root = ET.parse(REPO_ROOT / "examples" / "plotjuggler_layout.xml").getroot()
    assert root.find("previouslyLoaded_Streamer").get("name") == "UDP Server"
    curves = [c.get("name") for c in root.iter("curve")]
    assert curves
    for name in curves:
        parts = name.strip("/").split("/")
        assert len(parts) == 3 and parts[1] in DEMO.electrode_names, name
        if parts[0] == "sensors":
            assert parts[2] in SENSOR_FIELDS, name
        else:
            assert parts[0] == "reference_update" and parts[2] in ("old_pf", "new_pf"), name
    for s in root.iter("DockSplitter"):
        assert int(s.get("count")) == len(s.findall("DockArea")) + len(s.findall("DockSplitter"))
