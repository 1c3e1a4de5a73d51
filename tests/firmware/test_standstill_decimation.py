"""Window decimation (window_step_us): k = max(1, round(window_step_us / period_us)), only every k-th
sample enters the standstill window, detection on every sample (firmware/DESIGN.md, "Sample rate").

- k for any period and step (hypothesis, and on MicroPython);
- window_step_us = period_us is exactly the behaviour before decimation (the tracker of commit
  a4133fa, run next to the new one on real MicroPython, sample by sample);
- at 100 Hz with the defaults the simulator's trembling hand is not absorbed and the fig12b block is
  (DEGRADED first), as at 0.15 s; the same counts give the same outputs on MicroPython and CPython.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from fractions import Fraction
from functools import cache
from pathlib import Path

import pytest
from capskin.paths import import_firmware_module
from hypothesis import given, settings
from hypothesis import strategies as st

standstill = import_firmware_module("standstill")
ROOT = Path(__file__).resolve().parents[2]
OLD_COMMIT = "a4133fa"  # the last tracker without decimation


def expected_k(step_us: int, period_us: int) -> int:
    return max(1, int(Fraction(step_us, period_us) + Fraction(1, 2)))  # round half up


@settings(max_examples=300, deadline=None)
@given(st.integers(1000, 10_000_000), st.integers(1000, 10_000_000))
def test_k_for_any_period_and_step(period_us, step_us):
    assert standstill.window_step(step_us, period_us) == expected_k(step_us, period_us)
    ch = standstill.Channel(period_us=period_us, window_step_us=step_us)
    assert ch.wstep == expected_k(step_us, period_us) and ch._span == ch.n * ch.wstep
    ch.set_params(period_us=10000)  # recomputed when either changes
    assert ch.wstep == expected_k(step_us, 10000)
    ch.set_params(window_step_us=150000)
    assert ch.wstep == 15


def test_k_defaults_errors_and_micropython(micropython):
    assert standstill.Channel().wstep == 15  # 100 Hz, 0.15 s
    assert standstill.Channel(period_us=150000).wstep == 1
    assert standstill.Channel(period_us=100000).wstep == 2  # 1.5 rounds up
    with pytest.raises(ValueError, match="period_us"):
        standstill.Channel(period_us=999)
    with pytest.raises(ValueError, match="window_step_us"):
        standstill.Channel(window_step_us=10**8)
    periods = (1000, 2500, 10000, 33333, 100000, 150000, 10**7)
    cases = [(p, s) for p in periods for s in (1000, 15000, 150000, 10**7)]
    ks = "[standstill.Channel(period_us=p, window_step_us=s).wstep for p, s in CASES]"
    code = f"import standstill\nCASES = {cases!r}\nprint({ks})"
    assert micropython.run(code).text.strip() == str([expected_k(s, p) for p, s in cases])


def test_every_kth_sample_enters_the_window_detection_every_sample():
    ch = standstill.Channel(window_step_us=50000)  # k = 5
    for i in range(ch.n):  # until the first reference every sample enters: a reference after n samples
        assert not ch.base
        ch.step(12_500_000 + (i * 7919) % 300)
        assert ch.count_in == i + 1
    assert ch.base
    entered = []
    for i in range(40):  # then only every k-th sample enters the (full, sliding) window
        pos = ch.pos
        ch.step(12_500_000 + (i * 7919) % 300)
        entered.append(ch.pos != pos)
    at = [i for i, e in enumerate(entered) if e]
    assert len(at) == 8 and all(b - a == 5 for a, b in zip(at, at[1:], strict=False))
    touch = ch.count(ch.c_pf(12_500_000) + 1.5)
    ch2 = standstill.Channel(window_step_us=50000)
    for i in range(600):
        ch2.step(12_500_000 + (i * 7919) % 300)
    assert ch2.base
    flags = [ch2.step(int(touch)) for _ in range(4)]
    assert [bool(f & standstill.CONTACT) for f in flags] == [False, False, True, True]  # debounce 3 samples


@cache
def old_tracker() -> bytes:
    try:
        out = subprocess.run(
            ["git", "show", f"{OLD_COMMIT}:firmware/standstill.py"], cwd=ROOT, capture_output=True, check=True
        )
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("no git history: the old tracker is not available")
    return out.stdout


CMP = """
import standstill, standstill_old
def lcg(x):
    return (x * 1103 + 12345) & 0x3FFFF
PARAMS = %r
OLD_DEBOUNCE = {"debounce": 3, "debounce_us": 0}  # that commit's: 3 samples at any period
new = standstill.Channel(window_step_us=PERIOD, period_us=PERIOD, **dict(OLD_DEBOUNCE, **PARAMS))
old = standstill_old.Channel(**dict({"absorb": standstill.PARAMS["absorb"][0]}, **PARAMS))  # today's default
x = SEED
level = 12500000
diff = 0
for i in range(N):
    x = lcg(x)
    if i %% 700 == 350:
        level -= 40000 + (x & 0xFFFF)  # a held level (a block): absorbed after DEGRADED
    if i %% 700 == 0:
        level = 12500000
    raw = level + (x & 0x1FF) - (60000 if i %% 997 < 30 else 0)  # brief contacts
    in_flags = 128 if x & 0xFF == 7 else 0  # STALE now and then
    if i == N // 2:
        new.set_moving(True); old.set_moving(True)
    if i == N // 2 + 50:
        new.set_moving(False); old.set_moving(False)
    a = (new.step(raw, in_flags), new.base, new.prox, new.event)
    b = (old.step(raw, in_flags), old.base, old.prox, old.event)
    new.event = old.event = 0
    if a != b:
        diff += 1
print(diff, new.updates, old.updates)
"""


@pytest.mark.parametrize("params", [{}, {"n": 20, "absorb": 10, "report_ff": 20}, {"freeze": 0}])
@pytest.mark.parametrize("period_us", [10000, 150000])
def test_window_step_equal_to_the_period_is_the_old_behaviour(micropython, params, period_us):
    code = f"PERIOD = {period_us}\nSEED = 5\nN = 4000\n" + CMP % (params,)
    out = micropython.run(code, files={"/standstill_old.py": old_tracker()}, timeout=300).text.split()
    assert out[0] == "0" and int(out[1]) > 0 and out[1] == out[2]


@cache
def sim_traces() -> dict[str, object]:
    spec = importlib.util.spec_from_file_location("bench_firmware", ROOT / "tools" / "bench_firmware.py")
    bench = importlib.util.module_from_spec(spec)
    sys.modules["bench_firmware"] = bench  # its dataclasses look their module up
    spec.loader.exec_module(bench)
    return {tr.name: tr for tr in bench._traces(0, 0.01)}, bench


MP_RUN = """
import standstill
ch = standstill.Channel(period_us=10000)
base = []; deg = []
with open("/counts.txt") as f:
    for line in f:
        ch.step(int(line))
        base.append(ch.base)
        deg.append(1 if ch.flags & standstill.DEGRADED else 0)
print(sum(base) & 0x3FFFFFFF, sum(deg), base[-1], ch.updates)
"""


@pytest.mark.parametrize("name", ["hand 6 mm, tremor", "block (fig12b)"])
def test_at_100_hz_the_hand_is_held_and_the_block_absorbed_as_at_0_15_s(micropython, name):
    traces, bench = sim_traces()
    tr = traces[name]
    res = bench._outcome(tr, {}, standstill)
    if name.startswith("hand"):
        assert not res.absorbed and res.end_pct < 30  # held, as at 0.15 s (14/13/14 % there)
    else:
        assert res.absorbed and res.t_degraded_s < res.t_absorbed_s  # DEGRADED first, as at 0.15 s
    ch = standstill.Channel(period_us=10000)
    counts = [int(round(ch.count(float(c)))) for c in tr.c_pf]
    base, deg = [], 0
    for r in counts:
        ch.step(r)
        base.append(ch.base)
        deg += 1 if ch.flags & standstill.DEGRADED else 0
    expect = f"{sum(base) & 0x3FFFFFFF} {deg} {base[-1]} {ch.updates}"
    files = {"/counts.txt": "\n".join(map(str, counts)).encode()}
    assert micropython.run(MP_RUN, files=files, timeout=300).text.strip() == expect
