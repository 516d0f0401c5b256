"""Certified IK solutions: Kantorovich's theorem on the 18 equations, evaluated
with outward-rounded interval (ball) arithmetic (docs/method.md, section 7).

For a computed solution y0 of the IK at a pose, in scaled unknowns
u = (fx / F, fz / F, L0 / L) per cable and scaled equations (closures / L,
forces / F, moments / M; F, L, M the robot's scales of ik.Scales), with
J = dG/du and the infinity norm:

- beta  >= ||J(u0)^-1||, eta >= ||J(u0)^-1 G(u0)||, both from a ball-arithmetic
  inverse of J(u0) (python-flint's arb_mat, every rounding outward);
- gamma >= a Lipschitz constant of J over the ball B(u0, R): the closure rows'
  second derivatives (from sympy's exact differentiation of the Irvine closure,
  section 2) enclosed over the ball in ball arithmetic, summed per row; the
  wrench rows are linear in u;
- h = beta gamma eta.  When h <= 1/2, the 18 equations have a solution within
  r0 = (1 - sqrt(1 - 2h)) / (beta gamma) of u0 and no other within
  r1 = min(R, (1 + sqrt(1 - 2h)) / (beta gamma)).

R is the largest of 1e-2, 1e-3, ..., 1e-8 (and finally 2.5 eta) for which h <= 1/2
holds.  The pose's geometry (cable chords, wrench matrix) is taken as computed
in double precision: the certificate is for those 18 equations, whose
coefficients carry a relative rounding of about 1e-16.

A redundant robot (n > 6 cables) has 2n + 6 equations in 3n unknowns: its
solutions at a pose form an (n - 6)-dimensional family.  The certified system
is made square by n - 6 linear rows N^T (u - u0) = 0, N an orthonormal basis of
the null space of J(u0) (family_basis): a true solution of the 2n + 6 equations
lies within r0 of the reported one, which is what "in" needs, and it is the
only one within r1 on that slice of the family.  The added rows are zero at u0
and linear, so they add nothing to G(u0) nor to gamma.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..kinematics.ik import Scales, pose_geometry, wrench_columns
from ..model.pose import rpy_to_matrix
from ..model.robot import Robot
from .balls import meet

#: Trial radii of the uniqueness ball, in scaled unknowns (largest first).
RADII = tuple(10.0 ** -k for k in range(2, 9))


@dataclass(frozen=True)
class Certificate:
    """Kantorovich's numbers at one solution (scaled, infinity norm):
    ``certified`` when h <= 1/2 (upper bound); then a unique solution lies within
    ``r0`` of the computed one and no other within ``r1``; nan otherwise."""

    h: float
    r0: float
    r1: float
    beta: float
    eta: float
    gamma: float

    @property
    def certified(self) -> bool:
        return bool(self.h <= 0.5)

    def as_dict(self) -> dict:
        def number(v):
            return float(v) if np.isfinite(v) else None

        return {"h": number(self.h), "r0": number(self.r0), "r1": number(self.r1), "certified": self.certified}


#: The Python source of the closure functions, derived by sympy once per
#: installation (``make setup`` runs :func:`closure_sources` for every variant
#: in use) and kept beside the package: deriving them takes sympy 30 to 60 s,
#: loading the source milliseconds.  Ignored once this module's derivation or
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


def _closure_digest() -> str:
    """What the cached sources depend on: the derivation's code and sympy's version."""
    import hashlib
    import inspect
    from importlib.metadata import version

    text = inspect.getsource(_derive_sources) + repr(_TRIPLES) + version("sympy")
    return hashlib.sha256(text.encode()).hexdigest()


def closure_sources(third: bool = False, same_sign: bool = False, fast: bool = False) -> dict:
    """The sources of :func:`_derive_sources`, from CLOSURE_CACHE when it holds
    them for this digest; otherwise derived now (a warning says so, once) and
    added to the cache when its directory is writable."""
    import json
    import os
    import warnings

    key, digest = f"{int(third)}{int(same_sign)}{int(fast)}", _closure_digest()
    try:
        cache = json.loads(CLOSURE_CACHE.read_text())
        if cache.get("digest") == digest and key in cache.get("variants", {}):
            return cache["variants"][key]
    except (OSError, ValueError, AttributeError):
        cache = None
    warnings.warn(f"deriving the certification formulas (variant {key}) with sympy, 30 to 60 s; "
                  f"`make setup` keeps them in {CLOSURE_CACHE.name}", RuntimeWarning, stacklevel=2)
    sources = _derive_sources(third, same_sign, fast)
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
    and asinh and sqrt as python-flint ball methods."""
    import builtins
    import math

    namespace = dict(vars(math), builtins=builtins, asinh=lambda v: v.asinh(), sqrt=lambda v: v.sqrt())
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


def certify(robot: Robot, position, rotation, y0: np.ndarray) -> Certificate:
    """Kantorovich's certificate of the IK solution ``y0`` (n, 3) at the pose
    (``position`` [m], ``rotation`` 3x3); see the module docstring.  For a
    redundant robot (n > 6) the system is made square by n - 6 rows fixing the
    tension distribution: N^T (u - u0) = 0 (:func:`family_basis`)."""
    return _kantorovich(robot, *_system(robot, position, rotation, y0))


def _system(robot: Robot, position, rotation, y0: np.ndarray):
    """(y0, unknown scales, J(u0) as arb_mat, G(u0) as arb_mat), scaled: the
    2n + 6 equations, then for n > 6 the n - 6 rows of family_basis."""
    from flint import arb_mat

    arb, values, gradients, hessians = closure_functions()
    geometry = pose_geometry(robot, np.asarray(position, dtype=float)[None], np.asarray(rotation, dtype=float))
    m_fx, m_fz = (m[0] for m in wrench_columns(geometry))
    scales = Scales.of(robot)
    f_s, l_s, m_s = arb(scales.force), arb(scales.length), arb(scales.moment)
    w, ea = arb(robot.cable_weight), arb(robot.stiffness)
    col = [f_s, f_s, l_s]  # unknown scales
    y0 = np.asarray(y0, dtype=float)

    # G(u0) and J(u0), scaled, in ball arithmetic.
    n = robot.n_cables
    g = arb_mat(3 * n, 1)
    jac = arb_mat(3 * n, 3 * n)
    for i in range(n):
        fx, fz, l0 = (arb(float(v)) for v in y0[i])
        x, z = values(fx, fz, l0, w, ea)
        g[2 * i, 0] = (x - arb(float(geometry.x_b[0, i]))) / l_s
        g[2 * i + 1, 0] = (z - arb(float(geometry.z_b[0, i]))) / l_s
        grad = gradients(fx, fz, l0, w, ea)
        for r in range(2):
            for j in range(3):
                jac[2 * i + r, 3 * i + j] = grad[r][j] * col[j] / l_s
    for k in range(6):
        row_scale = f_s if k < 3 else m_s
        total = arb(-robot.platform_weight) if k == 2 else arb(0)
        for i in range(n):
            a, b = arb(float(m_fx[k, i])), arb(float(m_fz[k, i]))
            total += a * arb(float(y0[i, 0])) + b * arb(float(y0[i, 1]))
            jac[2 * n + k, 3 * i] = a * f_s / row_scale
            jac[2 * n + k, 3 * i + 1] = b * f_s / row_scale
        g[2 * n + k, 0] = total / row_scale
    if n > 6:  # rows N^T (u - u0) = 0: zero at u0, linear (no term in the Lipschitz bound)
        basis = family_basis(np.array([[float(jac[r, c].mid()) for c in range(3 * n)] for r in range(2 * n + 6)]))
        for r in range(n - 6):
            for c in range(3 * n):
                jac[2 * n + 6 + r, c] = arb(float(basis[c, r]))
    return y0, col, jac, g


def family_basis(jacobian: np.ndarray) -> np.ndarray:
    """(3n, n - 6) orthonormal basis N of the null space of the scaled (2n + 6)
    x 3n Jacobian (floating point, from its SVD): the directions of the tension
    distribution's family at u0.  The rows N^T (u - u0) = 0 fix the family
    member; any fixed N works (their coefficients are exact numbers), and this
    one makes the square Jacobian [J; N^T] as regular as J allows."""
    rows, size = jacobian.shape
    _, _, vt = np.linalg.svd(jacobian)
    return vt[rows:].T.copy()


def _norm(matrix) -> float:
    """Upper bound of the infinity norm of an arb_mat."""
    from flint import arb

    return float(max(sum((abs(matrix[r, c]) for c in range(matrix.ncols())), arb(0)).upper()
                     for r in range(matrix.nrows())))


def _kantorovich(robot: Robot, y0, col, jac, g) -> Certificate:
    """The certificate from J(u0) and G(u0) (module docstring)."""
    arb, _, _, hessians = closure_functions()
    w, ea, l_s = arb(robot.cable_weight), arb(robot.stiffness), col[2]
    try:
        inverse = jac.inv()
    except ZeroDivisionError:  # J(u0) singular within its enclosure
        return Certificate(np.inf, np.nan, np.nan, np.inf, np.nan, np.nan)
    beta = _norm(inverse)
    eta = _norm(inverse * g)

    best = Certificate(np.inf, np.nan, np.nan, beta, eta, np.inf)
    for radius in RADII + (2.5 * eta,):
        gamma = _lipschitz(arb, hessians, y0, col, l_s, w, ea, radius)
        h = float((arb(beta) * arb(gamma) * arb(eta)).upper()) if np.isfinite(gamma) else np.inf
        if h <= 0.5:
            bg = arb(beta) * arb(gamma)  # a ball: the radii below are bounds, not roundings
            root = (1 - 2 * arb(h)).sqrt()
            r0 = float(((1 - root) / bg).upper()) if gamma > 0 else eta
            r1 = min(radius, float(((1 + root) / bg).lower())) if gamma > 0 else radius
            if r0 <= radius:
                return Certificate(h, r0, r1, beta, eta, gamma)
        if h < best.h:
            best = Certificate(h, np.nan, np.nan, beta, eta, gamma)
    return best


def _hessian_blocks(arb, hessians, y0, col, l_s, w, ea, radius: float):
    """Per cable, the scaled second derivatives of its two closure rows (2 x 3 x 3
    balls) enclosed over the ball of ``radius`` (scaled unknowns, infinity norm)
    about y0; None when the ball reaches fx <= 0 or L0 <= 0 or a derivative has
    no finite enclosure there."""
    blocks = []
    for i in range(len(y0)):
        balls = []
        for j in range(3):
            half = radius * float(col[j].mid())
            if j != 1 and y0[i, j] - half <= 0.0:
                return None
            balls.append(arb(float(y0[i, j]), half))
        try:
            hess = hessians(*balls, w, ea)
        except (ZeroDivisionError, ValueError):
            return None
        blocks.append([[[hess[r][j][k] * col[j] * col[k] / l_s for k in range(3)] for j in range(3)]
                       for r in range(2)])
    return blocks


def _lipschitz(arb, hessians, y0, col, l_s, w, ea, radius: float) -> float:
    """Upper bound of the Lipschitz constant of the scaled J over the ball of
    ``radius`` about y0: the largest closure row's sum of second derivatives
    (the wrench rows are linear); inf where :func:`_hessian_blocks` gives none."""
    blocks = _hessian_blocks(arb, hessians, y0, col, l_s, w, ea, radius)
    if blocks is None:
        return np.inf
    worst = 0.0
    for block in blocks:
        for row in block:
            bound = float(sum((abs(v) for line in row for v in line), arb(0)).upper())
            if not np.isfinite(bound):
                return np.inf
            worst = max(worst, bound)
    return worst


def stop_reason(cancel, deadline: float | None) -> str:
    """Why a certification must stop now: "canceled" (a true ``cancel()``),
    "time budget" (``deadline``, a time.monotonic() value, passed), or ""."""
    import time

    if cancel is not None and cancel():
        return "canceled"
    if deadline is not None and time.monotonic() > deadline:
        return "time budget"
    return ""


class Summary:
    """A certification's summary: its JSON is its fields, in their order."""

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class CertificateSummary(Summary):
    """How many of a section's ``in_poses`` (in border poses with their own
    solution) and polygon ``vertices`` are certified, the largest r0 of a
    certified pose (None without one), ``truncated`` and its reason
    ("canceled", "time budget") and the ``seconds`` taken."""

    in_poses: int
    in_poses_certified: int
    vertices: int
    vertices_certified: int
    largest_r0_certified: float | None
    truncated: bool
    truncated_reason: str
    seconds: float


@dataclass(frozen=True)
class SectionCertificates:
    """A :class:`Certificate` or None per border pose (``poses``), one per
    polygon vertex in the chains' order (``vertices``), and the summary."""

    poses: list
    vertices: list
    summary: CertificateSummary


def certify_section(robot: Robot, section, progress=None, cancel=None, vertices: bool = True,
                    deadline: float | None = None) -> SectionCertificates:
    """Certificates of a cross-section's in border poses (their own solutions)
    and (``vertices``) of its polygon vertices; ``progress(done, total)`` is
    called as it goes.
    A true ``cancel()`` or the ``deadline`` (time.monotonic()) passed stops: the
    poses left get no certificate, and the summary says ``truncated`` and why."""
    import time

    t0 = time.perf_counter()
    why = ""
    rotation = rpy_to_matrix(section.rpy)
    z = section.altitude
    todo = [k for k in range(len(section.x)) if section.inside[k] and section.own_solution[k]]
    vertices = (np.concatenate([c.vertices for c in section.polygons.chains])
                if vertices and section.polygons is not None and section.polygons.chains else np.empty((0, 2)))
    total = len(todo) + len(vertices)
    poses: list = [None] * len(section.x)
    for n, k in enumerate(todo):
        why = stop_reason(cancel, deadline)
        if why:
            break
        poses[k] = certify(robot, (section.x[k], section.y[k], z), rotation, section.solutions[k])
        if progress is not None:
            progress(n + 1, total)
    vertex_certificates = []
    for n, (xy, y) in enumerate(zip(vertices, section.polygons.vertex_solutions if len(vertices) else [])):
        why = why or stop_reason(cancel, deadline)
        if why:
            break
        vertex_certificates.append(certify(robot, (xy[0], xy[1], z), rotation, y))
        if progress is not None:
            progress(len(todo) + n + 1, total)
    certified = [c for c in poses if c is not None and c.certified]
    summary = CertificateSummary(
        in_poses=sum(c is not None for c in poses), in_poses_certified=len(certified),
        vertices=len(vertex_certificates), vertices_certified=sum(c.certified for c in vertex_certificates),
        largest_r0_certified=max((c.r0 for c in certified), default=None),
        truncated=bool(why), truncated_reason=why, seconds=time.perf_counter() - t0)
    return SectionCertificates(poses, vertex_certificates, summary)


def add_to_json(data: dict, certificates: SectionCertificates) -> dict:
    """The section's JSON with ``certificate`` on each in border pose, the
    chains' ``vertex_certificates`` and the top-level ``certificates`` summary."""
    for point, c in zip(data["points"], certificates.poses):
        if c is not None:
            point["certificate"] = c.as_dict()
    start = 0
    for chain in data.get("chains", []):
        n = len(chain["vertices"])
        chain["vertex_certificates"] = [c.as_dict() for c in certificates.vertices[start:start + n]]
        start += n
    data["certificates"] = certificates.summary.as_dict()
    return data
