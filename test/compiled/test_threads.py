"""numba's thread pool: a thread-safe layer, or one thread."""

import json
import os

import numba
import numpy as np
import pytest

from cdpr_workspace.compiled import jit, threads

from test.support.processes import fresh


@pytest.fixture
def no_threadsafe_layer(monkeypatch):
    """A machine where neither OpenMP nor TBB loads (and the user chose no layer)."""
    monkeypatch.delenv("NUMBA_THREADING_LAYER", raising=False)
    monkeypatch.setattr(threads, "_threadsafe", None)
    real = threads.importlib.import_module

    def refuse(name, *args):
        if name in threads._LAYER_MODULES.values():
            raise ImportError(f"{name}: no such library (test)")
        return real(name, *args)

    monkeypatch.setattr(threads.importlib, "import_module", refuse)
    yield
    monkeypatch.setattr(threads, "_threadsafe", None)


@pytest.mark.skipif("NUMBA_THREADING_LAYER" in os.environ, reason="the user chose numba's layer")
def test_numba_is_asked_for_a_threadsafe_layer():
    jit.materialize()  # which asks
    assert numba.config.THREADING_LAYER == "threadsafe"
    assert threads.threadsafe_layer()  # libgomp is on this machine


def test_without_a_threadsafe_layer_everything_runs_on_one_thread(no_threadsafe_layer):
    assert not threads.threadsafe_layer()
    assert threads.default_threads() == 1
    assert threads.check(1) is None
    if numba.config.NUMBA_NUM_THREADS > 1:
        assert "no thread-safe layer" in threads.check(2)


@pytest.mark.parametrize("value", [0, -1, 1.0, True, "1"])
def test_a_thread_count_is_a_positive_integer_within_the_pool(value):
    assert threads.check(value).startswith(f"got {value!r}, expected 1 to")
    assert threads.check(numba.config.NUMBA_NUM_THREADS + 1) is not None
    assert threads.check(None) is None and threads.check(numba.config.NUMBA_NUM_THREADS) is None


def test_with_the_workqueue_layer_concurrent_sections_stay_on_one_thread():
    """NUMBA_THREADING_LAYER=workqueue (not thread-safe): one thread by default,
    more refused, and six sections from six Python threads at once complete
    (a parallel region run concurrently on workqueue would abort the process)."""
    code = """
import json
from concurrent.futures import ThreadPoolExecutor
from cdpr_workspace import load_robot
from cdpr_workspace.compiled import threads
from cdpr_workspace.section.border import SectionError, SectionRequest, cross_section
robot = load_robot()
requests = [SectionRequest(altitude=2.0, alpha=0.03, start=(3.0, 8.0), conditions=c)
            for c in ((), ("tension", "ground")) * 3]
with ThreadPoolExecutor(6) as pool:
    areas = list(pool.map(lambda r: cross_section(robot, r).polygons.as_dict()["area"], requests))
try:
    cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0), threads=2))
    refused = ""
except SectionError as error:
    refused = str(error)
print(json.dumps({"default": threads.default_threads(), "areas": areas, "refused": refused}))
"""
    out = json.loads(fresh(code, NUMBA_THREADING_LAYER="workqueue"))
    assert out["default"] == 1 and len(set(out["areas"][0::2])) == 1 and len(set(out["areas"][1::2])) == 1
    if numba.config.NUMBA_NUM_THREADS > 1:
        assert "no thread-safe layer" in out["refused"]


def test_claim_gives_every_item_to_exactly_one_thread():
    """jit.claim, the atomic fetch-and-add by which the threads of a wave take
    its poses: over 200 000 claims from every thread of the pool at once, each
    index goes to one thread, none is lost, and the counter ends at the total."""
    numba = jit.materialize()
    threads_ = numba.config.NUMBA_NUM_THREADS
    n = 200_000

    @numba.njit(parallel=True)
    def share(counter, taken):
        for t in numba.prange(taken.shape[0]):
            while True:
                m = jit.claim(counter)
                if m >= taken.shape[1]:
                    break
                taken[t, m] = 1

    counter, taken = np.zeros(1, dtype=np.int64), np.zeros((threads_, n), dtype=np.int8)
    share(counter, taken)
    assert counter[0] == n + threads_  # every thread's last claim is past the end
    assert (taken.sum(axis=0) == 1).all()
