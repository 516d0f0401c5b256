"""The formulas the certificates evaluate in ball arithmetic, derived by sympy
(docs/method.md, sections 2, 7 and 11): one cable's Irvine closure (x, z) with
its derivatives in (fx, fz, L0), in the general form and the one for a vertical
force of one sign, and (for a crane, certify.crane) one cable's chord and
wrench columns with their derivatives in the platform's three angles.

sympy differentiates and writes the Python source (sympy.lambdify); the
sources are cached beside the package (CLOSURE_CACHE, written by ``make
setup``), and executed with python-flint's ball methods for asinh, sqrt, sin
and cos, so every evaluation rounds outward.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from .balls import meet

#: The Python source of the closure functions, derived by sympy once per
#: installation (``make setup`` runs :func:`closure_sources` for every variant
#: in use) and kept beside the package: deriving them takes sympy 30 to 60 s,
#: loading the source milliseconds.  Ignored once this module's derivations or
#: sympy's version changes (its ``digest``).
CLOSURE_CACHE = Path(__file__).with_name("_closure_cache.json")
#: The variants (third, same_sign, fast) the product uses.
CLOSURE_VARIANTS = ((False, False, False), (True, False, True), (True, True, True))


def _derive_sources(third: bool, same_sign: bool, fast: bool) -> dict:
    """The closure (x, z) of one cable, its gradient and Hessian in (fx, fz,
    L0), and (``third``) its ten distinct third derivatives, as the Python
    source of functions of (fx, fz, L0, w, EA) returning flat lists: sympy
    differentiates the formulas of docs/method.md, section 2 (the
    cancellation-free form of z) and writes the code (sympy.lambdify).

    ``same_sign``: x in a form for fz and va = fz - w L0 of one sign (the
    vertical force keeps its sign along the cable) without the difference of
    two asinh: asinh(a) - asinh(b) = asinh(w L0 (fz + va) / (fz ta + va tb))
    (a = fz / fx, b = va / fx, ta and tb the end tensions).  Over a box the
    difference loses about (box width) / w, which light cables cannot afford.

    ``fast``: common subexpressions eliminated, 5 to 25 times faster; its
    enclosures of the Hessians over a ball are a little wider (measured: 93
    instead of 108 of the 436 polygon vertices of case 3 at 5 cm certified), so
    the certificate of a single pose does without."""
    import inspect

    import sympy as sp

    fx, l0, w, ea = sp.symbols("fx l0 w ea", positive=True)
    fz = sp.Symbol("fz", real=True)
    va = fz - w * l0
    if same_sign:
        ta, tb = sp.sqrt(fx**2 + va**2), sp.sqrt(fx**2 + fz**2)
        x = fx * l0 / ea + fx / w * sp.asinh(w * l0 * (fz + va) / (fz * ta + va * tb))
    else:
        x = fx * l0 / ea + fx / w * (sp.asinh(fz / fx) - sp.asinh(va / fx))
    z = fz * l0 / ea - w * l0**2 / (2 * ea) + l0 * (2 * fz - w * l0) / (sp.sqrt(fx**2 + va**2) + sp.sqrt(fx**2 + fz**2))
    unknowns = (fx, fz, l0)

    def source(rows) -> str:
        # sympy eliminates the common subexpressions (``fast``) of a flat list only.
        modules = [{"asinh": lambda v: v.asinh(), "sqrt": lambda v: v.sqrt()}, "math"]
        return inspect.getsource(sp.lambdify((fx, fz, l0, w, ea), rows, modules=modules, cse=fast))

    pairs = [(j, k) for j in range(3) for k in range(3)]
    out = {"values": source([x, z]),
           "gradients": source([sp.diff(f, u) for f in (x, z) for u in unknowns]),
           "hessians": source([sp.diff(f, unknowns[j], unknowns[k]) for f in (x, z) for j, k in pairs])}
    if third:
        out["thirds"] = source([sp.diff(f, unknowns[j], unknowns[k], unknowns[m]) for f in (x, z)
                                for j, k, m in _TRIPLES])
    return out


#: The distinct third derivatives (j <= k <= m) of each of x, z.
_TRIPLES = [(j, k, m) for j in range(3) for k in range(j, 3) for m in range(k, 3)]


def _derive_geometry() -> dict:
    """One cable's chord (x_b, z_b) and wrench columns (m_fx, m_fz: 6 rows each,
    model.pose.wrench_rows) as functions of the platform's (roll, pitch, yaw)
    [rad], G's position, the winch and the attachment point b (platform frame)
    [m], with their first and second derivatives in the three angles: Python
    source (sympy.lambdify, common subexpressions eliminated) of functions of
    those 12 balls returning flat lists: ``values`` (14), ``firsts`` (3 x 14),
    ``seconds`` (6 x 14, the pairs of _PAIRS).  A crane's certificate
    (certify.crane) has its free angles among the unknowns; the chords and the
    wrench move with them (R = Rz(yaw) Ry(pitch) Rx(roll), docs/method.md
    section 1)."""
    import inspect

    import sympy as sp

    angles = sp.symbols("roll pitch yaw", real=True)
    p, a, b = (sp.Matrix(sp.symbols(f"{name}0:3", real=True)) for name in ("p", "a", "b"))
    roll, pitch, yaw = angles
    rotation = sp.rot_axis3(-yaw) * sp.rot_axis2(-pitch) * sp.rot_axis1(-roll)  # sympy's rot_axis is passive
    lever = rotation * b
    d = p + lever - a
    x_b = sp.sqrt(d[0] ** 2 + d[1] ** 2)
    ux, uy = d[0] / x_b, d[1] / x_b
    rx, ry, rz = lever
    m_fx = [-ux, -uy, sp.Integer(0), rz * uy, -rz * ux, ry * ux - rx * uy]
    m_fz = [sp.Integer(0), sp.Integer(0), sp.Integer(-1), -ry, rx, sp.Integer(0)]
    rows = [x_b, d[2]] + m_fx + m_fz
    args = (*angles, *p, *a, *b)

    def source(items) -> str:
        modules = [{"sin": lambda v: v.sin(), "cos": lambda v: v.cos(), "sqrt": lambda v: v.sqrt()}, "math"]
        return inspect.getsource(sp.lambdify(args, items, modules=modules, cse=True))

    return {"values": source(rows),
            "firsts": source([sp.diff(f, angles[j]) for j in range(3) for f in rows]),
            "seconds": source([sp.diff(f, angles[j], angles[k]) for j, k in _PAIRS for f in rows])}


#: The distinct pairs (j <= k) of the angles' second derivatives.
_PAIRS = [(j, k) for j in range(3) for k in range(j, 3)]


def _closure_digest() -> str:
    """What the cached sources depend on: the derivations' code and sympy's version."""
    import hashlib
    import inspect
    from importlib.metadata import version

    text = (inspect.getsource(_derive_sources) + inspect.getsource(_derive_geometry) + repr(_TRIPLES)
            + repr(_PAIRS) + version("sympy"))
    return hashlib.sha256(text.encode()).hexdigest()


def closure_sources(third: bool = False, same_sign: bool = False, fast: bool = False) -> dict:
    """The sources of :func:`_derive_sources`, from CLOSURE_CACHE when it holds
    them for this digest; otherwise derived now (a warning says so, once) and
    added to the cache when its directory is writable."""
    return _cached_sources(f"{int(third)}{int(same_sign)}{int(fast)}", lambda: _derive_sources(third, same_sign, fast))


def geometry_sources() -> dict:
    """The sources of :func:`_derive_geometry`, cached as closure_sources'."""
    return _cached_sources("geometry", _derive_geometry)


def _cached_sources(key: str, derive) -> dict:
    """CLOSURE_CACHE's variant ``key`` when the cache holds it for this digest;
    otherwise ``derive()`` now (a warning says so) and kept in the cache when
    its directory is writable."""
    import json
    import os
    import warnings

    digest = _closure_digest()
    try:
        cache = json.loads(CLOSURE_CACHE.read_text())
        if cache.get("digest") == digest and key in cache.get("variants", {}):
            return cache["variants"][key]
    except (OSError, ValueError, AttributeError):
        cache = None
    warnings.warn(f"deriving the certification formulas (variant {key}) with sympy, 30 to 60 s; "
                  f"`make setup` keeps them in {CLOSURE_CACHE.name}", RuntimeWarning, stacklevel=3)
    sources = derive()
    if not (isinstance(cache, dict) and cache.get("digest") == digest):
        cache = {"digest": digest, "variants": {}}
    cache["variants"][key] = sources
    try:
        tmp = CLOSURE_CACHE.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(cache, indent=0))
        os.replace(tmp, CLOSURE_CACHE)
    except OSError:
        pass  # a read-only installation: derived again by the next process
    return sources


def _function(source: str):
    """The function a lambdify source defines, with lambdify's names: math's,
    and asinh, sqrt, sin and cos as python-flint ball methods."""
    import builtins
    import math

    namespace = dict(vars(math), builtins=builtins, asinh=lambda v: v.asinh(), sqrt=lambda v: v.sqrt(),
                     sin=lambda v: v.sin(), cos=lambda v: v.cos())
    exec(compile(source, "<certify closure>", "exec"), namespace)  # noqa: S102 -- our own generated source
    return namespace["_lambdifygenerated"]


def _nest(flat, *shape):
    """``flat(*args)`` as nested lists of ``shape``."""
    def nest(items, dims):
        if len(dims) == 1:
            return list(items)
        step = len(items) // dims[0]
        return [nest(items[k * step:(k + 1) * step], dims[1:]) for k in range(dims[0])]

    return lambda *args: nest(flat(*args), shape)


@lru_cache(maxsize=4)
def closure_functions(third: bool = False, same_sign: bool = False, fast: bool = False):
    """The closure (x, z) of one cable, its gradient and Hessian in (fx, fz, L0),
    as functions of python-flint balls (fx, fz, L0, w, EA), from
    :func:`closure_sources`; ``third``: the third derivatives too, as a fifth
    function (the full 3 x 3 x 3 array of each of x, z, by symmetry)."""
    from flint import arb

    sources = closure_sources(third, same_sign, fast)
    values = _function(sources["values"])
    gradients = _nest(_function(sources["gradients"]), 2, 3)
    hessians = _nest(_function(sources["hessians"]), 2, 3, 3)
    if not third:
        return arb, values, gradients, hessians
    return arb, values, gradients, hessians, _full_thirds(_nest(_function(sources["thirds"]), 2, len(_TRIPLES)))


@lru_cache(maxsize=1)
def geometry_functions():
    """One cable's chord and wrench columns (:func:`_derive_geometry`) as
    functions of 12 python-flint balls (roll, pitch, yaw, G, winch, b):
    ``values`` (14 balls: x_b, z_b, m_fx's 6 rows, m_fz's 6), ``firsts`` (3 x
    14, by angle) and ``seconds`` (a function of the two angles (j, k), giving
    the 14 second derivatives)."""
    from flint import arb

    sources = geometry_sources()

    def balls(source):
        f = _function(source)
        return lambda *args: [v if isinstance(v, arb) else arb(v) for v in f(*args)]

    firsts = _nest(balls(sources["firsts"]), 3, 14)
    flat = balls(sources["seconds"])
    where = {pair: n for n, pair in enumerate(_PAIRS)}

    def seconds(*args):
        d = _nest(flat, len(_PAIRS), 14)(*args)
        return lambda j, k: d[where[(min(j, k), max(j, k))]]

    return balls(sources["values"]), firsts, seconds


def _full_thirds(distinct):
    """The full 2 x 3 x 3 x 3 third derivatives from a function of the
    distinct ones (2 x len(_TRIPLES)), by symmetry."""
    where = {tuple(sorted((j, k, m))): n for n, (j, k, m) in enumerate(_TRIPLES)}
    layout = [[[where[tuple(sorted((j, k, m)))] for m in range(3)] for k in range(3)] for j in range(3)]

    def thirds(*args):
        d = distinct(*args)
        return [[[[d[r][n] for n in line] for line in plane] for plane in layout] for r in range(2)]

    return thirds


def _meet(first: list, second: list) -> list:
    """Two enclosures (flat lists of arb balls) of the same values intersected
    entry by entry (balls.meet)."""
    return [meet(a, b) for a, b in zip(first, second)]


@lru_cache(maxsize=2)
def closure_meets(fast: bool = True):
    """The closure's Hessians and third derivatives (as closure_functions'
    fourth and fifth functions) enclosed by both forms of x, the general one
    and the one for fz and va of one sign, intersected: each is the tighter
    somewhere (docs/method.md, section 7).  Valid where the one-sign form is,
    fz and va = fz - w L0 of one sign over the balls."""
    general, one = closure_sources(True, False, fast), closure_sources(True, True, fast)
    h = [_function(general["hessians"]), _function(one["hessians"])]
    t = [_function(general["thirds"]), _function(one["thirds"])]
    hessians = _nest(lambda *args: _meet(h[0](*args), h[1](*args)), 2, 3, 3)
    distinct = _nest(lambda *args: _meet(t[0](*args), t[1](*args)), 2, len(_TRIPLES))
    return hessians, _full_thirds(distinct)
