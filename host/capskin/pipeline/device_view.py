"""One sample frame as the host's per-sensor arrays: counts to pF, prox 0..1, flags, all vectorised.

The hello's channel constants are gathered once per (hello, sensors) into arrays, so a frame costs
one compiled pass (pipeline/counts_kernel.py `view`) instead of one `counts_to_pf` call per channel
(at 64 sensors the loop was ~460 µs of a 10 ms period; the numpy form of the same ~20 µs at 4).
It does `counts_to_pf`'s operations in the same order as its scalar path, so the results are the
scalar ones bit for bit (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from capskin.config import SensorConfig
from capskin.pipeline import counts_kernel
from capskin.pipeline.policy import RESULT_BITS
from capskin.protocol import ChannelConfig, Hello, Sample
from capskin.protocol.keys import PROX_SCALE


@dataclass(frozen=True)
class _ChannelArrays:
    """The four ChannelConfig constants of the sensors' channels, one array each (counts_to_pf's input)."""

    l_nh: np.ndarray
    c_tank_ff: np.ndarray
    f_ref_hz: np.ndarray
    fin_sel: np.ndarray


def channel_arrays(channels: Sequence[ChannelConfig]) -> ChannelConfig:
    """The channels' constants as one array each, which counts_to_pf and pf_to_counts take in place
    of one channel (duck-typed: they read only these four attributes, elementwise)."""
    return cast(
        ChannelConfig,
        _ChannelArrays(
            l_nh=np.array([c.l_nh for c in channels], dtype=np.int64),
            c_tank_ff=np.array([c.c_tank_ff for c in channels], dtype=np.int64),
            f_ref_hz=np.array([c.f_ref_hz for c in channels], dtype=np.int64),
            fin_sel=np.array([c.fin_sel for c in channels], dtype=np.int64),
        ),
    )


class DeviceView:
    """Per configured sensor, from one frame: c_pf, base_pf (nan if none yet), prox 0..1 and flags."""

    def __init__(self, hello: Hello, sensors: Sequence[SensorConfig]) -> None:
        self.hello = hello
        self.idx = np.array([s.channel for s in sensors], dtype=np.intp)
        self.need = int(self.idx.max()) + 1 if len(self.idx) else 0
        if self.need > len(hello.channels):
            n = len(hello.channels)
            raise ValueError(f"the board has {n} channels, sensors need channel {self.need - 1}")
        self._consts = channel_arrays([hello.channels[i] for i in self.idx])

    def __call__(self, sample: Sample) -> dict[str, np.ndarray]:
        """c_pf, base_pf, prox, flags; and "device" (policy.device_result's base_pf and flag rows,
        made in the same pass: numpy calls cost several µs each on a frame that arrives cold)."""
        if self.need > len(sample.raw):
            raise ValueError(f"sample has {len(sample.raw)} channels, sensors need channel {self.need - 1}")
        frame = np.array((sample.raw, sample.base, sample.prox, sample.flags), dtype=np.int64)
        k = len(self.idx)
        out, flags = np.empty((4, k)), np.empty(k, dtype=np.int64)
        bits = np.empty((len(RESULT_BITS), k), dtype=np.bool_)
        ch = self._consts
        counts_kernel.view(
            frame,
            self.idx,
            ch.l_nh,
            ch.c_tank_ff,
            ch.f_ref_hz,
            ch.fin_sel,
            PROX_SCALE,
            RESULT_BITS,
            out,
            flags,
            bits,
        )  # one compiled pass; base 0 = no reference yet (NaN), prox at most 1
        return {"c_pf": out[0], "base_pf": out[1], "prox": out[2], "flags": flags, "device": (out[3], bits)}


def device_view(hello: Hello, sample: Sample, sensors: Sequence[SensorConfig]) -> dict[str, np.ndarray]:
    """One-off form of DeviceView (the pipeline keeps one per board and hello)."""
    return DeviceView(hello, sensors)(sample)
