"""This machine's parallel scaling: one compiled, GIL-free loop of transcendental
arithmetic alone, then two copies at once on two Python threads; the speed-up
of two at once over one after the other (2.0x on two real cores).

A shared VM's second vCPU is often not a whole core, and varies between runs;
bench_speed.py prints this before and after its table so that its
two-thread column can be read against what the machine gave at the time.
Run: .venv/bin/python bench/bench_scaling.py
"""

from __future__ import annotations

import math
import threading
import time

import numba

N = 20_000_000


@numba.njit(nogil=True, cache=False)
def work(n):
    s = 0.0
    for i in range(n):
        s += math.asinh(i * 1e-6) / (1.0 + math.sqrt(i * 1e-3))
    return s


def scaling() -> float:
    """Best of three: 2 t(one) / t(two at once)."""
    work(10)
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        work(N)
        one = time.perf_counter() - t0
        threads = [threading.Thread(target=work, args=(N,)) for _ in range(2)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        best = max(best, 2 * one / (time.perf_counter() - t0))
    return best


if __name__ == "__main__":
    print(f"two threads of a trivially parallel compiled loop: {scaling():.2f}x one (best of 3)")
