"""numba's thread pool, for the kernels that solve many independent poses.

The poses of a propagation wave and the edges of a polygonal border are solved on
several threads (``parallel=True`` kernels with ``prange``), each pose from its
own seed, and their results are committed in a fixed order: the result does not
depend on the number of threads.

The ROS node and the atlas call these kernels from several Python threads at
once, which numba's default fallback, the ``workqueue`` layer, does not allow
(it aborts the process).  Loading numba (jit.materialize) therefore asks it
for a *thread-safe* layer (OpenMP or TBB, jit._choose_layer), unless the
user chose one with NUMBA_THREADING_LAYER; where neither can load (or the user
chose workqueue), the kernels run on one thread and never enter a parallel
region.  One thread needs no numba at all: the kernels may then come from the
ahead-of-time module (jit.py).
"""

from __future__ import annotations

import importlib
import os

import numpy as np

from . import jit

_LAYER_MODULES = {"omp": "numba.np.ufunc.omppool", "tbb": "numba.np.ufunc.tbbpool"}
_threadsafe: bool | None = None


#: NUMBA_THREADING_LAYER values that only ever give a thread-safe layer.
_THREADSAFE_CHOICES = ("omp", "tbb", "safe", "threadsafe")


def _numba():
    return jit.materialize()


def threadsafe_layer() -> bool:
    """True when numba's layer will be thread-safe: chosen so by the user
    (NUMBA_THREADING_LAYER omp, tbb, safe or threadsafe); for workqueue, False;
    otherwise when a thread-safe layer numba would pick can load (OpenMP or TBB;
    TBB alone for ``forksafe``, which prefers workqueue to GNU OpenMP)."""
    global _threadsafe
    if _threadsafe is None:
        chosen = os.environ.get("NUMBA_THREADING_LAYER", "")
        if chosen in _THREADSAFE_CHOICES or chosen == "workqueue":
            _threadsafe = chosen != "workqueue"
        else:
            _threadsafe = False
            for layer, module in _LAYER_MODULES.items():
                if chosen == "forksafe" and layer != "tbb":
                    continue
                try:
                    importlib.import_module(module)
                except ImportError:  # e.g. no libgomp, no libtbb
                    continue
                _threadsafe = True
                break
    return _threadsafe


def default_threads() -> int:
    """Threads of a computation that does not say: numba's number for the calling
    thread (the cores, NUMBA_NUM_THREADS or numba.set_num_threads), 1 without a
    thread-safe layer.  NUMBA_NUM_THREADS=1 (the atlas's workers) says 1 before
    numba is loaded, so their sections need not load it (jit.py)."""
    if not jit.loaded() and os.environ.get("NUMBA_NUM_THREADS", "").strip() == "1":
        return 1
    return _numba().get_num_threads() if threadsafe_layer() else 1


def check(threads) -> str | None:
    """Why ``threads`` is not a thread count (None when it is one)."""
    if threads is None or (type(threads) is int and threads == 1):  # one thread: no need to load numba
        return None
    top = _numba().config.NUMBA_NUM_THREADS
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads <= top:
        return f"got {threads!r}, expected 1 to {top} threads (numba's pool)"
    if threads > 1 and not threadsafe_layer():
        return f"got {threads!r}, but numba has no thread-safe layer (OpenMP or TBB) here: use 1"
    return None


def use_in_this_thread(threads: int) -> None:
    """Computations of the calling thread that do not say use ``threads`` threads
    (numba's count is per calling thread)."""
    _numba().set_num_threads(int(threads) if threadsafe_layer() else 1)
