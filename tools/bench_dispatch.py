#!/usr/bin/env python3
"""What one call of a compiled (numba) kernel costs before it does anything, by argument count.

Usage: .venv/bin/python tools/bench_dispatch.py

Measurement only. A kernel that returns its first argument's first element is called with 0 to
50 arrays (1-d and 3-d) and with the pose model's two interfaces: the 51 arguments the bank's
per-frame kernel took before its state moved into one buffer per dtype (capskin.model.arena),
and the 18 it takes now. Baseline: the same call with no arguments, and a plain Python function
with 50 arguments, same run. Best of 7 repeats.
"""

from __future__ import annotations

import timeit

import numba
import numpy as np


def kernel(n: int):  # noqa: ANN201
    """A compiled function of n arguments returning a0[0] (or 0)."""
    names = ", ".join(f"a{i}" for i in range(n))
    body = "a0.ravel()[0]" if n else "0"
    ns: dict = {}
    exec(f"def f({names}):\n    return {body}\n", ns)  # noqa: S102 - generated test functions
    return numba.njit(ns["f"])


def cost_us(f, args: list, number: int = 20000) -> float:  # noqa: ANN001
    f(*args)  # compile
    return min(timeit.repeat(lambda: f(*args), number=number, repeat=7)) / number * 1e6


def main() -> int:
    one_d = [np.zeros(8) for _ in range(50)]
    three_d = [np.zeros((2, 3, 4)) for _ in range(50)]
    base = cost_us(kernel(0), [])
    print(f"numba dispatch, us per call (best of 7); baseline: no arguments {base:.2f} us")
    print(f"{'arguments':>10} {'1-d arrays':>11} {'3-d arrays':>11} {'per 1-d':>8} {'per 3-d':>8}")
    for n in (1, 5, 10, 20, 50):
        f = kernel(n)
        a, b = cost_us(f, one_d[:n]), cost_us(f, three_d[:n])
        print(f"{n:>10} {a:11.2f} {b:11.2f} {(a - base) / n:8.3f} {(b - base) / n:8.3f}")
    # the bank's per-frame kernel: before, 20 1-d, 20 2-d, 7 3-d arrays, 2 ints, 2 bools; now
    # 10 1-d, 3 2-d arrays, 3 ints, 2 bools (capskin.model.kernel.evaluate)
    before = [np.zeros(8)] * 20 + [np.zeros((2, 4))] * 20 + [np.zeros((2, 3, 4))] * 7 + [1, 2, True, False]
    after = [np.zeros(8)] * 10 + [np.zeros((2, 4))] * 3 + [1, 2, 3, True, False]
    b, a = cost_us(kernel(len(before)), before), cost_us(kernel(len(after)), after)
    nb, na = len(before), len(after)
    print(f"the bank's per-frame kernel's arguments: before ({nb}) {b:.2f} us, now ({na}) {a:.2f} us")
    py = min(timeit.repeat(lambda: (lambda *x: x[0])(*one_d), number=20000, repeat=7)) / 20000 * 1e6
    print(f"a plain Python function with 50 arguments: {py:.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
