"""Joint angles: sources (board frames, UDP, file, simulated arm), device-time mapping, buffering."""

from capskin.joints.buffer import JointBuffer, JointState
from capskin.joints.timemap import T_WRAP_US, DeviceClock, TickUnwrapper

__all__ = ["T_WRAP_US", "DeviceClock", "JointBuffer", "JointState", "TickUnwrapper"]
