"""The stability margin bounded at a certified pose (docs/method.md, sections 7
and 13): the platform's stiffness K over the ball of solutions a pose's
certificate encloses, in ball arithmetic, and the smallest eigenvalue of the
symmetric part of D K D bounded below by an LDL^T factorisation of D K D - c I
in ball arithmetic (every pivot positive: every matrix of the enclosure is
positive definite beyond c) and above by a Rayleigh quotient.

K has the terms of model.stability.stiffness_of: per cable, G^T M^-1 G (M the
closure's 2 x 2 matrix d(x, z)/d(fx, fz), G = d(x_b, z_b)/dX) minus the wrench's
derivative at fixed forces (the directions u_i and the levers r_i turning).
The pose's geometry (u_i, r_i, x_b) is taken as computed in double precision,
as the pose's certificate takes it (certify.poses); the cables' unknowns are
the balls y0 +- r0 s (the certificate's radius in its scales).  The cells have
no such bound: over a cell's box M is too ill-conditioned (section 13).
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics.ik import Scales
from ..model.robot import Robot
from .balls import down, up
from .crane import M_FX, M_FZ, X_B, geometry_balls
from .formulas import closure_functions
from .kantorovich import Certificate, cable_balls, force_scales


def stiffness_ball(robot: Robot, geometry, y0: np.ndarray, radius: float):
    """K (6 x 6 arb_mat; force rows N, moment rows N m; columns x, y, z [m] and a
    small rotation [rad]) over every solution within ``radius`` (the scaled
    unknowns of certify.poses, infinity norm) of ``y0`` (n, 3), for the pose's
    ``geometry``: per cable (x_b [m], u (3 balls, horizontal unit vector from
    the winch), r (3 balls, the lever R b_i [m])), as :func:`pose_geometry`
    and :func:`crane_geometry` give it."""
    from flint import arb, arb_mat

    y0 = np.asarray(y0, dtype=float)[:robot.n_cables]
    _, _, gradients, _ = closure_functions()
    w, ea = cable_balls(robot)
    scale = force_scales(robot, y0)
    length = Scales.of(robot).length
    k = arb_mat(6, 6)
    e_z = [arb(0), arb(0), arb(1)]
    for i, (x_b, u, r) in enumerate(geometry):
        fx, fz, l0 = (arb(float(y0[i, j]), radius * s) for j, s in enumerate((scale[i], scale[i], length)))
        g = gradients(fx, fz, l0, w[i], ea[i])
        x_fx, x_fz, z_fz = g[0][0], g[0][1], g[1][1]
        det = x_fx * z_fz - x_fz * x_fz
        inverse = arb_mat([[z_fz / det, -x_fz / det], [-x_fz / det, x_fx / det]])
        rows = arb_mat([list(u) + _cross(r, u), list(e_z) + _cross(r, e_z)])  # G = d(x_b, z_b)/dX, 2 x 6
        k += rows.transpose() * inverse * rows
        # minus dW/dX at fixed forces (f = -(fx u + fz e_z)): the direction turns
        # as du = (I_h - u u^T) dB / x_b, the lever as dr = theta x r
        f = [-(fx * u[a]) - (fz * e_z[a]) for a in range(3)]
        rx = arb_mat(_cross_matrix(r))
        d_b = arb_mat([[1 if a == b else 0 for b in range(3)] + [-rx[a, b] for b in range(3)] for a in range(3)])
        project = arb_mat([[(1 if (a == b and a < 2) else 0) - u[a] * u[b] for b in range(3)] for a in range(3)])
        force = (project * d_b) * (-fx / x_b)
        moment = rx * force
        turn = arb_mat(_cross_matrix(f)) * rx
        for a in range(3):
            for b in range(6):
                k[a, b] -= force[a, b]
                k[3 + a, b] -= moment[a, b] + (turn[a, b - 3] if b >= 3 else 0)
    return k


def pose_geometry(robot: Robot, position, rotation) -> list:
    """Per cable (x_b, u, r) as point balls of the pose's geometry computed in
    double precision (as certify.poses' certificate takes it)."""
    from flint import arb

    lever = (np.asarray(rotation, dtype=float) @ robot.attachments.T).T
    out = []
    for i in range(robot.n_cables):
        d = np.asarray(position, dtype=float) + lever[i] - robot.winches[i]
        x_b = math.hypot(d[0], d[1])
        out.append((arb(x_b), [arb(d[0] / x_b), arb(d[1] / x_b), arb(0)], [arb(float(v)) for v in lever[i]]))
    return out


def crane_geometry(robot: Robot, position, rpy, radius: float) -> list:
    """Per cable (x_b, u, r) of a crane's pose with its free angles as balls of
    ``radius`` [rad] about ``rpy`` (the crane certificate's unknowns): from the
    chord and wrench columns of formulas.geometry_functions, u = -m_fx[0:2]
    and r = (m_fz[4], -m_fz[3], m_fx[3] u_y - m_fx[4] u_x)."""
    from flint import arb

    out = []
    for values, _, _ in geometry_balls(robot, position, rpy, radius):
        m_fx, m_fz = values[M_FX:M_FX + 6], values[M_FZ:M_FZ + 6]
        u = [-m_fx[0], -m_fx[1], arb(0)]
        out.append((values[X_B], u, [m_fz[4], -m_fz[3], m_fx[3] * u[1] - m_fx[4] * u[0]]))
    return out


def _cross(a, b) -> list:
    """a x b of two 3-vectors of balls."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _cross_matrix(v):
    """[v]x (3 x 3 nested lists) of a 3-vector of balls."""
    return [[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]


def _positive_definite(a) -> bool:
    """Whether every matrix of the symmetric arb_mat ``a``'s enclosure is
    positive definite: LDL^T in ball arithmetic, every pivot certainly > 0."""
    n = a.nrows()
    lower = [[None] * n for _ in range(n)]
    pivots = []
    for j in range(n):
        pivot = a[j, j] - sum((lower[j][m] ** 2 * pivots[m] for m in range(j)), 0)
        if not pivot > 0:
            return False
        pivots.append(pivot)
        for i in range(j + 1, n):
            lower[i][j] = (a[i, j] - sum((lower[i][m] * lower[j][m] * pivots[m] for m in range(j)), 0)) / pivot
    return True


def smallest_eigenvalue_bounds(a) -> tuple[float, float]:
    """(lower, upper) bounds of the smallest eigenvalue of every symmetric
    matrix in the enclosure ``a`` (arb_mat).  Below: a = m + E with m its
    midpoint (floats) and |E| within its radii, so (Weyl) lambda_min(a) >=
    lambda_min(m) - ||E||_F; lambda_min(m) > c for the largest of a few c under
    m's computed eigenvalue for which m - c I is certified positive definite
    (-inf if none).  Above: the Rayleigh quotient of m's eigenvector over a."""
    from flint import arb, arb_mat

    n = a.nrows()
    if not all(a[r, c].is_finite() for r in range(n) for c in range(n)):
        return -math.inf, math.inf  # e.g. a closure matrix whose determinant's enclosure holds 0
    mid = np.array([[float(a[r, c].mid()) for c in range(n)] for r in range(n)])
    values, vectors = np.linalg.eigh(0.5 * (mid + mid.T))
    v = arb_mat([[float(x)] for x in vectors[:, 0]])
    high = up((v.transpose() * a * v)[0, 0] / (v.transpose() * v)[0, 0])
    spread = sum((arb(float(a[r, c].rad())) ** 2 for r in range(n) for c in range(n)), arb(0)).sqrt()
    size = max(float(abs(values).max()), 1e-300)
    for gap in (1e-13, 1e-11, 1e-9, 1e-7):
        c = float(values[0]) - gap * size
        shifted = arb_mat([[arb(float(mid[r, q])) - (arb(c) if r == q else 0) for q in range(n)] for r in range(n)])
        if _positive_definite(shifted):
            return down(arb(c) - spread), high
    return -math.inf, high


def stability_bounds(robot: Robot, position, rotation, y0: np.ndarray, certificate: Certificate):
    """(lower, upper) bounds of the stability margin (model.stability.margins_of:
    minus the smallest eigenvalue of the symmetric part of D K D over m g / l,
    positive when unstable) over the solutions the pose's ``certificate``
    encloses; None when it is not certified.  A crane's ``y0`` is (n + 1, 3)
    with its orientation row, whose free angles are balls of the certificate's
    radius too (``rotation`` is not read)."""
    from flint import arb, arb_mat

    if not certificate.certified:
        return None
    if robot.n_cables < 6:
        geometry = crane_geometry(robot, position, np.asarray(y0, dtype=float)[robot.n_cables], certificate.r0)
    else:
        geometry = pose_geometry(robot, position, rotation)
    k = stiffness_ball(robot, geometry, y0, certificate.r0)
    size = robot.platform_size
    d = arb_mat([[(arb(1) if r < 3 else 1 / arb(size)) if r == c else 0 for c in range(6)] for r in range(6)])
    scaled = d * k * d
    symmetric = (scaled + scaled.transpose()) * arb(0.5)
    low, high = smallest_eigenvalue_bounds(symmetric)
    unit = arb(robot.platform_weight) / arb(size)
    return (down(-arb(high) / unit) if math.isfinite(high) else -math.inf,
            up(-arb(low) / unit) if math.isfinite(low) else math.inf)
