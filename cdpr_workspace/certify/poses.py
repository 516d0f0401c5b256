"""Certified IK solutions: Kantorovich's theorem on the 18 equations, evaluated
with outward-rounded interval (ball) arithmetic (docs/method.md, section 7).

For a computed solution y0 of the IK at a pose, in scaled unknowns
u = (fx / s_i, fz / s_i, L0 / L) per cable, s_i = min(F, fx_i)
(kantorovich.force_scales), and scaled equations (closures / L, forces / F,
moments / M; F, L, M the robot's scales of ik.Scales), with J = dG/du and the
infinity norm:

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

import numpy as np

from ..kinematics.ik import Scales, pose_geometry, wrench_columns
from ..model.pose import rpy_to_matrix
from ..model.robot import Robot
from .crane import certify_crane
from .formulas import closure_functions
from .kantorovich import Certificate, cable_balls, force_scales, hessian_blocks, kantorovich
from .stiffness import stability_bounds

def certify(robot: Robot, position, rotation, y0: np.ndarray) -> Certificate:
    """Kantorovich's certificate of the IK solution ``y0`` (n, 3) at the pose
    (``position`` [m], ``rotation`` 3x3); see the module docstring.  For a
    redundant robot (n > 6) the system is made square by n - 6 rows fixing the
    tension distribution: N^T (u - u0) = 0 (:func:`family_basis`).  For a crane
    (n < 6) ``y0`` is (n + 1, 3) with its orientation row, whose angles the
    certificate takes (``rotation`` is not read): certify.crane."""
    if robot.n_cables < 6:
        return certify_crane(robot, position, y0)
    y0, cols, jac, g = _system(robot, position, rotation, y0)
    arb, _, _, hessians = closure_functions()
    w, ea = cable_balls(robot)
    return kantorovich(jac, g, lambda radius: _lipschitz(arb, hessians, y0, cols, w, ea, radius))


def _system(robot: Robot, position, rotation, y0: np.ndarray):
    """(y0, unknown scales per cable (s_i, s_i, L: kantorovich.force_scales),
    J(u0) as arb_mat, G(u0) as arb_mat), scaled: the 2n + 6 equations, then for
    n > 6 the n - 6 rows of family_basis."""
    from flint import arb_mat

    arb, values, gradients, hessians = closure_functions()
    geometry = pose_geometry(robot, np.asarray(position, dtype=float)[None], np.asarray(rotation, dtype=float))
    m_fx, m_fz = (m[0] for m in wrench_columns(geometry))
    scales = Scales.of(robot)
    f_s, l_s, m_s = arb(scales.force), arb(scales.length), arb(scales.moment)
    w, ea = cable_balls(robot)
    y0 = np.asarray(y0, dtype=float)
    cols = [[arb(float(v)), arb(float(v)), l_s] for v in force_scales(robot, y0)]  # unknown scales per cable

    # G(u0) and J(u0), scaled, in ball arithmetic.
    n = robot.n_cables
    g = arb_mat(3 * n, 1)
    jac = arb_mat(3 * n, 3 * n)
    for i in range(n):
        fx, fz, l0 = (arb(float(v)) for v in y0[i])
        x, z = values(fx, fz, l0, w[i], ea[i])
        g[2 * i, 0] = (x - arb(float(geometry.x_b[0, i]))) / l_s
        g[2 * i + 1, 0] = (z - arb(float(geometry.z_b[0, i]))) / l_s
        grad = gradients(fx, fz, l0, w[i], ea[i])
        for r in range(2):
            for j in range(3):
                jac[2 * i + r, 3 * i + j] = grad[r][j] * cols[i][j] / l_s
    for k in range(6):
        row_scale = f_s if k < 3 else m_s
        total = arb(-robot.platform_weight) if k == 2 else arb(0)
        for i in range(n):
            a, b = arb(float(m_fx[k, i])), arb(float(m_fz[k, i]))
            total += a * arb(float(y0[i, 0])) + b * arb(float(y0[i, 1]))
            jac[2 * n + k, 3 * i] = a * cols[i][0] / row_scale
            jac[2 * n + k, 3 * i + 1] = b * cols[i][0] / row_scale
        g[2 * n + k, 0] = total / row_scale
    if n > 6:  # rows N^T (u - u0) = 0: zero at u0, linear (no term in the Lipschitz bound)
        basis = family_basis(np.array([[float(jac[r, c].mid()) for c in range(3 * n)] for r in range(2 * n + 6)]))
        for r in range(n - 6):
            for c in range(3 * n):
                jac[2 * n + 6 + r, c] = arb(float(basis[c, r]))
    return y0, cols, jac, g


def family_basis(jacobian: np.ndarray) -> np.ndarray:
    """(3n, n - 6) orthonormal basis N of the null space of the scaled (2n + 6)
    x 3n Jacobian (floating point, from its SVD): the directions of the tension
    distribution's family at u0.  The rows N^T (u - u0) = 0 fix the family
    member; any fixed N works (their coefficients are exact numbers), and this
    one makes the square Jacobian [J; N^T] as regular as J allows."""
    rows, size = jacobian.shape
    _, _, vt = np.linalg.svd(jacobian)
    return vt[rows:].T.copy()


def _lipschitz(arb, hessians, y0, cols, w, ea, radius: float) -> float:
    """Upper bound of the Lipschitz constant of the scaled J over the ball of
    ``radius`` about y0 (``cols``: each cable's unknown scales): the largest
    closure row's sum of second derivatives (the wrench rows are linear); inf
    where :func:`hessian_blocks` gives none."""
    blocks = []
    for i, col in enumerate(cols):
        block = hessian_blocks(arb, hessians, y0[i:i + 1], col, col[2], w[i:i + 1], ea[i:i + 1], radius)
        if block is None:
            return np.inf
        blocks += block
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
    ("canceled", "time budget"), the ``seconds`` taken and, with stability,
    how many certified in poses are certified stable."""

    in_poses: int
    in_poses_certified: int
    vertices: int
    vertices_certified: int
    largest_r0_certified: float | None
    truncated: bool
    truncated_reason: str
    seconds: float
    #: With the stability condition: how many certified in poses are
    #: certified stable equilibria (certify.stiffness); else None.
    in_poses_certified_stable: int | None = None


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
    called as it goes.  With the stability condition each certified one
    carries its margin's bounds (certify.stiffness).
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
    solutions = _full_solutions(section.solutions, section.orientation)
    stability = "stability" in section.conditions

    def certified(position, y):
        c = certify(robot, position, rotation, y)
        if stability and c.certified:
            c = dataclasses.replace(c, stability=stability_bounds(robot, position, rotation, y, c))
        return c

    for n, k in enumerate(todo):
        why = stop_reason(cancel, deadline)
        if why:
            break
        poses[k] = certified((section.x[k], section.y[k], z), solutions[k])
        if progress is not None:
            progress(n + 1, total)
    vertex_certificates = []
    vertex_solutions = (_full_solutions(section.polygons.vertex_solutions, section.polygons.vertex_orientation)
                        if len(vertices) else [])
    for n, (xy, y) in enumerate(zip(vertices, vertex_solutions)):
        why = why or stop_reason(cancel, deadline)
        if why:
            break
        vertex_certificates.append(certified((xy[0], xy[1], z), y))
        if progress is not None:
            progress(len(todo) + n + 1, total)
    certified_poses = [c for c in poses if c is not None and c.certified]
    summary = CertificateSummary(
        in_poses=sum(c is not None for c in poses), in_poses_certified=len(certified_poses),
        vertices=len(vertex_certificates), vertices_certified=sum(c.certified for c in vertex_certificates),
        largest_r0_certified=max((c.r0 for c in certified_poses), default=None),
        truncated=bool(why), truncated_reason=why, seconds=time.perf_counter() - t0,
        in_poses_certified_stable=sum(c.stable is True for c in certified_poses) if stability else None)
    return SectionCertificates(poses, vertex_certificates, summary)


def _full_solutions(solutions: np.ndarray, orientation: np.ndarray | None) -> np.ndarray:
    """The solutions as :func:`certify` takes them: a crane's (``orientation``
    not None) with its orientation row appended, (k, n + 1, 3)."""
    if orientation is None:
        return solutions
    return np.concatenate([solutions, np.asarray(orientation, dtype=float)[:, None, :]], axis=1)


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
