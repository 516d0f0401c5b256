"""Compiled kernels: numba's JIT with its on-disk cache, and an ahead-of-time
module for a fast start-up of the command line.

Every kernel is a plain Python function decorated with :func:`kernel`.  Loading
numba and initialising its compiler costs a process many times the compiled
work of a one-pose ``cdpr-workspace ik`` or a 5 cm section, even when every
kernel comes from numba's cache (docs/performance.md, start-up of the command
line).  So the kernel modules of the IK,
the propagation and the polygons (AOT_MODULES) do not import numba: their
kernels are :class:`Kernel` objects that, when called from Python before numba
is loaded,

1. call the function of the same name in ``cdpr_workspace._aot`` when that
   module exists, was built from the current sources (a hash of them is
   compiled in) and accepts the arguments' types: numba's ahead-of-time
   compilation (``numba.pycc``) of the same functions, built by
   ``scripts/build_aot.py`` (``make setup`` runs it) for the argument types the
   ``ik`` and ``section`` commands pass.  It has no thread pool: its parallel
   kernels run on the calling thread (with the same results);
2. otherwise load numba (:func:`materialize`): every kernel becomes a numba
   dispatcher, in its module and in every module that imported it, ``prange``
   becomes numba's, and the call goes to it.

Code that wants numba's thread pool calls :func:`materialize` first (a section
on more than one thread does); so do the modules that need numba anyway (FK),
and code outside the package that calls a kernel from a numba function of its
own.  Both ways run the code numba compiles from the same source for the same
CPU, with the same options; test_jit checks that they agree bit for bit.
"""

from __future__ import annotations

import hashlib
import os
import sys
import threading
from pathlib import Path

import numpy as np

#: numba options of every kernel: cached on disk, releasing the GIL, IEEE
#: results (inf, nan) instead of Python exceptions on a division by zero.
OPTIONS = dict(cache=True, nogil=True, error_model="numpy")
#: Modules whose kernels may come from the ahead-of-time module (the sources
#: its hash covers).
AOT_MODULES = ("cdpr_workspace.model.cable", "cdpr_workspace.model.interference", "cdpr_workspace.model.stability",
               "cdpr_workspace.model.conditions",
               "cdpr_workspace.kinematics.ik_kernel",
               "cdpr_workspace.kinematics.crane_kernel", "cdpr_workspace.kinematics.continuation_kernel",
               "cdpr_workspace.section.propagation_kernel")
#: The directory above the package (module names are dotted paths from it).
ROOT = Path(__file__).resolve().parents[2]

_kernels: list["Kernel"] = []
_numba = None
_lock = threading.Lock()  # one materialisation, whichever threads call kernels first
_aot = None  # the _aot module, False when absent or stale, None before a look
_building = False  # set by scripts/build_aot.py: serial kernels, not cached


def prange(*args):
    """numba's ``prange`` in a kernel's source: ``range`` until numba is loaded,
    numba.prange after (:func:`materialize` replaces it in every module)."""
    return range(*args)


def claim(counter):
    """The next index of a shared work list: ``counter[0]``, incremented; in a
    kernel, by one atomic instruction (:func:`_atomic_claim`), so the threads of
    a parallel region each take the next item when they are free.  In Python
    (no threads share it), a plain increment."""
    counter[0] += 1
    return counter[0] - 1


def _atomic_claim(numba):
    """numba's :func:`claim`: an atomic fetch-and-add on an int64 array's first
    item (an LLVM ``atomicrmw``; numba has no atomic operations of its own on
    the CPU)."""
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def claim(typingctx, counter):
        if not (isinstance(counter, types.Array) and counter.dtype == types.int64 and counter.ndim == 1):
            return None

        def codegen(context, builder, signature, args):
            array_type = signature.args[0]
            array = context.make_array(array_type)(context, builder, args[0])
            first = cgutils.get_item_pointer(context, builder, array_type, array, [context.get_constant(types.intp, 0)])
            return builder.atomic_rmw("add", first, context.get_constant(types.int64, 1), "monotonic")

        return types.int64(counter), codegen

    return claim


class Kernel:
    """A kernel before numba is loaded (see the module's docstring)."""

    def __init__(self, function, options: dict):
        self.py_func = function
        self.options = options
        self.dispatcher = None
        self.aot_name = f"{function.__module__}.{function.__name__}"  # its key in the _aot index
        self.exports = None  # [(exported function, argument types)], looked up at the first call
        self.__name__, self.__doc__, self.__module__ = function.__name__, function.__doc__, function.__module__

    def __call__(self, *args):
        if _numba is None:  # set once every kernel and every module holding one is numba's
            if self.exports is None:
                self.exports = _aot_functions(self.aot_name)
            types = None
            for exported, signature in self.exports:
                types = types or tuple(type_of(a) for a in args)
                if types == signature:
                    return exported(*args)
            materialize()  # no export for these types: numba's dispatcher types any
        return self.dispatcher(*args)

    def __repr__(self) -> str:
        return f"<kernel {self.__module__}.{self.__name__}>"


def kernel(function=None, *, refcounts: bool = True, **options):
    """``@kernel`` or ``@kernel(parallel=True)``: a numba kernel with OPTIONS.

    ``refcounts=False``: compiled without numba's reference counting (its
    ``_nrt`` option), for the kernels of Newton's inner loop, which allocate
    nothing and only read and write the arrays they are given.  With it, every
    array argument and every array taken out of a tuple costs an atomic
    increment and decrement per call: perf put 38 % of a 1 cm section's time
    in them (the AOT module, one thread).  numba refuses to compile such a
    kernel if it allocates."""
    if not refcounts:
        options["_nrt"] = False

    def wrap(f):
        k = Kernel(f, dict(OPTIONS, **options))
        _kernels.append(k)
        if _numba is None:
            return k
        k.dispatcher = _dispatcher(_numba, k)
        return k.dispatcher

    return wrap(function) if function is not None else wrap


def loaded() -> bool:
    """Whether numba is loaded (the kernels are its dispatchers)."""
    return _numba is not None


def materialize():
    """Load numba and turn every :class:`Kernel` into its dispatcher, wherever a
    module of the package holds it; returns the numba module."""
    global _numba
    with _lock:
        if _numba is not None:
            return _numba
        import numba

        _choose_layer(numba)
        placeholders = ((prange, numba.prange), (claim, _atomic_claim(numba)))
        for k in _kernels:
            k.dispatcher = _dispatcher(numba, k)
        for name, module in list(sys.modules.items()):
            if module is None or not (name == "cdpr_workspace" or name.startswith("cdpr_workspace.")):
                continue
            for attr, value in list(vars(module).items()):
                if isinstance(value, Kernel) and value.dispatcher is not None:
                    setattr(module, attr, value.dispatcher)
                else:
                    for original, replacement in placeholders:  # (in the jit module too)
                        if value is original:
                            setattr(module, attr, replacement)
        _numba = numba
        return numba


def _choose_layer(numba) -> None:
    """Ask ``numba`` (being loaded, no kernel run yet) for a thread-safe layer,
    unless NUMBA_THREADING_LAYER says which: the ROS node and the atlas call
    parallel kernels from several Python threads at once, which numba's
    ``workqueue`` layer does not allow (it aborts the process; threads.py)."""
    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = "threadsafe"


def _dispatcher(numba, k: Kernel):
    return numba.njit(**_build_options(k.options) if _building else k.options)(k.py_func)


def build_mode() -> None:
    """Kernels for the ahead-of-time module (scripts/build_aot.py, before
    :func:`materialize`): numba.pycc compiles no parallel region, so the
    ``parallel=True`` kernels are compiled serial (``prange`` is ``range``:
    they give the same results on one thread, as every kernel of the package
    does on any number), and nothing goes to numba's cache, whose index does not
    tell a serial compilation from a parallel one."""
    global _building
    if _numba is not None:
        raise RuntimeError("jit.build_mode() after numba was loaded")
    _building = True


def _build_options(options: dict) -> dict:
    return {k: v for k, v in options.items() if k not in ("parallel", "cache")}


def source_hash() -> int:
    """63-bit hash of the sources of AOT_MODULES (what the _aot module was built from)."""
    digest = hashlib.sha256()
    for name in AOT_MODULES:
        digest.update((ROOT / f"{name.replace('.', '/')}.py").read_bytes())
    return int.from_bytes(digest.digest()[:8], "little") >> 1


_DTYPE_NAMES: dict = {}  # numpy's dtype.name is a Python property, slow to ask at every call


def type_of(value):
    """numba's type of an argument, as the _aot index spells it: (dtype, ndim,
    layout, writeable) for an array, "float64", "int64" or "bool" for a scalar,
    ("tuple", (types of the items)) for a tuple, None for anything else (which
    no export takes)."""
    if isinstance(value, np.ndarray):  # (every call types its arguments: this is the hot path)
        flags = value.flags
        if not flags.aligned:
            return None
        name = _DTYPE_NAMES.get(value.dtype)
        if name is None:
            name = _DTYPE_NAMES[value.dtype] = value.dtype.name
        return (name, value.ndim, "C" if flags.c_contiguous else "F" if flags.f_contiguous else "A", flags.writeable)
    if isinstance(value, tuple):
        items = tuple(type_of(v) for v in value)
        return ("tuple", items) if value and None not in items else None
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, (int, np.int64)):
        return "int64" if -2**63 <= value < 2**63 else None
    if isinstance(value, (float, np.float64)):
        return "float64"
    return None


def _aot_functions(name: str) -> list:
    """[(exported function, argument types)] of the kernel ``name`` (its dotted
    path) in the _aot module, when that was built from the current sources (and
    CDPR_WORKSPACE_AOT is not 0)."""
    global _aot
    if _aot is None:
        _aot = False
        if os.environ.get("CDPR_WORKSPACE_AOT", "1") != "0":
            try:
                from . import _aot as module
                from . import _aot_index as index
            except ImportError:
                module = index = None
            current = source_hash()
            if module is not None and module.source_hash() == index.SOURCE_HASH == current:
                _aot = (module, index.SIGNATURES)
    if _aot is False:
        return []
    module, signatures = _aot
    return [(getattr(module, export), types) for export, types in signatures.get(name, ())]
