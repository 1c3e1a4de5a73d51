"""Joint sources by name (`[joints] source`): a new source is one module and one `@joint_source` line.

A factory gets the `JointInput` to feed and the configuration and returns an object with
`poll() -> int` (messages handled) and optionally `close()`, or None for sources the pipeline feeds
itself (`board`: angles in the sample frames; `sim`: the simulated arm, looked up per frame).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from capskin.config import Config
from capskin.joints.sources import JointInput

log = logging.getLogger(__name__)

JointSourceFactory = Callable[[JointInput, Config], Any]
JOINT_SOURCES: dict[str, JointSourceFactory] = {}


def joint_source(name: str) -> Callable[[JointSourceFactory], JointSourceFactory]:
    def add(factory: JointSourceFactory) -> JointSourceFactory:
        if name in JOINT_SOURCES:
            raise ValueError(f"joint source {name!r} registered twice")
        JOINT_SOURCES[name] = factory
        return factory

    return add


def build_joint_source(joints: JointInput, cfg: Config) -> Any:
    """The configured source (None if the pipeline feeds the joints itself); KeyError if unknown."""
    name = cfg.joints.source
    if name not in JOINT_SOURCES:
        raise KeyError(f"joints.source {name!r} is not one of {', '.join(sorted(JOINT_SOURCES))}")
    return JOINT_SOURCES[name](joints, cfg)


@joint_source("udp")
def _udp(joints: JointInput, cfg: Config) -> Any:
    from capskin.joints.sources import UdpJointSource

    src = UdpJointSource(joints, cfg.joints.udp_host, cfg.joints.udp_port)
    log.info("joints: UDP on %s:%d", *src.address)
    return src


@joint_source("file")
def _file(joints: JointInput, cfg: Config) -> Any:
    from capskin.joints.sources import FileJointSource

    return FileJointSource(joints, cfg.joints.file, time.time())


@joint_source("board")
def _board(joints: JointInput, cfg: Config) -> Any:
    return None  # the pipeline reads the angles from each sample frame


@joint_source("sim")
def _sim(joints: JointInput, cfg: Config) -> Any:
    return None  # the pipeline asks the simulated arm per frame (Daemon.device_joints)


@joint_source("zenoh")
def _zenoh(joints: JointInput, cfg: Config) -> Any:
    from capskin.joints.zenoh_source import ZenohJointSource

    return ZenohJointSource(joints, cfg)
