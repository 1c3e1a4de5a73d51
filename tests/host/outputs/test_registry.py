"""Outputs and joint sources by name: every configurable one is registered, a new one is one line."""

from __future__ import annotations

import io
import json

import pytest
from capskin.config import EXAMPLE_TOML, loads_config
from capskin.config.schema import JOINT_SOURCES as CONFIG_JOINT_SOURCES
from capskin.joints.registry import JOINT_SOURCES, build_joint_source, joint_source
from capskin.joints.sources import JointInput
from capskin.outputs import registry
from capskin.outputs.registry import OUTPUTS, OutputOptions, build_outputs, output


def test_every_configurable_joint_source_is_registered():
    assert set(JOINT_SOURCES) == set(CONFIG_JOINT_SOURCES) - {"none"}


def test_the_builtin_outputs_are_registered_with_the_recorder_first():
    assert list(OUTPUTS)[:4] == ["record", "udp", "jsonl", "foxglove"]


def test_outputs_are_built_only_when_switched_on(tmp_path):
    cfg = loads_config(EXAMPLE_TOML)
    assert build_outputs(cfg, OutputOptions()) == []
    built = build_outputs(cfg, OutputOptions(record_path=str(tmp_path / "r.mcap"), jsonl=True))
    assert [name for name, _ in built] == ["record", "jsonl"]
    for _, sink in built:
        sink.close()


def test_a_new_output_is_one_registration(monkeypatch):
    monkeypatch.setattr(registry, "OUTPUTS", dict(OUTPUTS))
    buf = io.StringIO()

    @output("memory")
    def _memory(cfg, options):
        from capskin.outputs.streams import JsonlSink

        return JsonlSink(buf)

    with pytest.raises(ValueError, match="registered twice"):
        output("memory")(_memory)
    ((name, sink),) = [x for x in registry.build_outputs(loads_config(EXAMPLE_TOML), OutputOptions())]
    sink.send("/capskin/decisions", {"timestamp": 1.0, "t": 1.0, "sensors": {}}, 1, 1)
    assert name == "memory" and json.loads(buf.getvalue())["timestamp"] == 1.0


def test_unknown_joint_source_is_named():
    cfg = loads_config(EXAMPLE_TOML)
    import dataclasses

    bad = dataclasses.replace(cfg, joints=dataclasses.replace(cfg.joints, source="carrier_pigeon"))
    with pytest.raises(KeyError, match="carrier_pigeon"):
        build_joint_source(JointInput(["j1"], 0.1), bad)
    with pytest.raises(ValueError, match="registered twice"):
        joint_source("udp")(lambda joints, cfg: None)


def test_an_output_that_cannot_start_closes_the_ones_started(monkeypatch, tmp_path):
    from capskin.record.mcap_reader import read_recording

    monkeypatch.setattr(registry, "OUTPUTS", dict(OUTPUTS))

    @output("broken")
    def _broken(cfg, options):
        raise OSError("port 1 in use")

    rec = tmp_path / "r.mcap"
    with pytest.raises(OSError, match="port 1 in use"):
        registry.build_outputs(loads_config(EXAMPLE_TOML), OutputOptions(record_path=str(rec)))
    info, _ = read_recording(rec)
    assert not info.truncated  # the recorder was closed: summary and footer written
