"""Contact debounce as a time (issue: latency in time, not samples): `debounce_us` with a floor of
`debounce` conversions, on CPython and on real MicroPython, and the host's twin of the rule."""

from __future__ import annotations

import json

from capskin.model.config import FusionConfig
from capskin.model.config import debounce_samples as host_debounce_samples
from capskin.paths import import_firmware_module
from hypothesis import given
from hypothesis import strategies as st

standstill = import_firmware_module("standstill")

# Per case: a settled channel at the period, then a touch (c_touch + 0.3 pF) held for `hold`
# conversions after `lead` quiet ones; prints the index of the first CONTACT (-1: none).
ONSET = """
import json
import standstill, keys

def onset(period_us, hold, **params):
    ch = standstill.Channel(period_us=period_us, window_step_us=period_us, **params)
    quiet = int(ch.count(68.0))
    for _ in range(150):
        ch.update(quiet)
    touch = int(ch.count(68.0 + 1.3))
    for i in range(hold):
        f = ch.update(touch)[2]
        if f & keys.CONTACT:
            return i
    for _ in range(5):
        ch.update(quiet)
    return -1

print(json.dumps([
    onset(150000, 10),                 # the paper's sampling: defaults
    onset(10000, 10),                  # 100 Hz: defaults
    onset(150000, 1),                  # a one-conversion spike at 150 ms
    onset(10000, 1),                   # and at 100 Hz
    onset(10000, 10, debounce_us=0),   # time off: the floor alone
    onset(10000, 20, debounce_us=95000),
    onset(150000, 10, debounce=4),     # a higher floor wins over the time
]))
"""


def test_contact_is_reported_one_period_late_at_150_ms_and_20_ms_late_at_100_hz(runtime):
    got = json.loads(runtime.run(ONSET).text.strip().splitlines()[-1])
    first_150, first_100, spike_150, spike_100, floor_only, long_time, floor4 = got
    assert first_150 == 1  # the second conversion: 150 ms after the first above touch
    assert first_100 == 2  # the third: 20 ms after the first
    assert spike_150 == -1 and spike_100 == -1  # a single conversion is never a contact
    assert floor_only == 1  # debounce 2 conversions
    assert long_time == 9  # 95 ms at 10 ms: 1 + 9 conversions
    assert floor4 == 3


@given(
    floor=st.integers(1, 1000),
    debounce_us=st.integers(0, 10_000_000),
    period_us=st.integers(1000, 10_000_000),
)
def test_debounce_samples_rule_and_host_twin(floor, debounce_us, period_us):
    n = standstill.debounce_samples(floor, debounce_us, period_us)
    assert n == host_debounce_samples(floor, debounce_us, period_us)
    assert n >= floor
    latency_us = (n - 1) * period_us  # after the first conversion above touch
    assert latency_us <= max(debounce_us, (floor - 1) * period_us)  # never later than asked
    if n > floor:
        assert latency_us + period_us > debounce_us  # and not a conversion earlier than asked


def test_host_contact_follows_the_boards_period_and_time():
    dev = standstill.Channel().params()
    assert dev["debounce"] == 2 and dev["debounce_us"] == 20000
    at = FusionConfig().with_device_params
    assert at({**dev, "period_us": 150000}).debounce_samples == 2
    assert at({**dev, "period_us": 10000}).debounce_samples == 3
    assert (
        FusionConfig(debounce_ms=50.0).with_device_params({**dev, "period_us": 10000}).debounce_samples == 6
    )
    assert FusionConfig(debounce=4).with_device_params({**dev, "period_us": 150000}).debounce_samples == 4
    # an older firmware's hello (no debounce_us): its `debounce` alone, as the board did
    assert at({"debounce": 3, "period_us": 150000}).debounce_samples == 3
    assert FusionConfig().debounce_samples == 3  # no board yet: the defaults at 100 Hz
