"""Inverse kinematics of an under-constrained robot: 3 to 5 cables (a crane run
on some of its winches), docs/method.md, section 11.

Only n of the platform's six coordinates can be imposed; the others follow from
equilibrium.  The imposed coordinates are the position of G and, for n = 4, the
yaw, for n = 5 the yaw and the pitch (FREE_ANGLES lists the free ones).  The
2n + 6 unknowns (the free angles, fx, fz and L0 of each cable) solve the 2n
closure and 6 equilibrium equations: a square system, solved by MINPACK's
hybrid Powell method (scipy.optimize.root) on the residuals of :mod:`.ik`,
scaled as the IK's, from the rigid massless statics (6 equations in the free
angles and the n tensions, solved first).  One pose costs milliseconds: this
is the IK of a crane's pose, not yet a section's kernel.

Of the equilibria at a position (a crane's platform also balances upside
down), the one found is the one continued from the start orientation (the
request's, level by default); whether it is stable is issue 27's condition.
"""

from __future__ import annotations

import numpy as np

from ..model.pose import as_position, as_rotation, matrix_to_rpy, rpy_to_matrix
from ..model.robot import Robot
from . import ik

#: The free angles (indices into (roll, pitch, yaw)) of a robot of n cables.
FREE_ANGLES = {3: (0, 1, 2), 4: (0, 1), 5: (0,)}
ANGLE_NAMES = ("roll", "pitch", "yaw")
#: MINPACK's tolerance on the scaled unknowns.
XTOL = 1e-13


def _rotation(rpy0: np.ndarray, free: tuple, angles: np.ndarray) -> np.ndarray:
    rpy = rpy0.copy()
    rpy[list(free)] = angles
    return rpy_to_matrix(rpy)


def _rigid_start(robot: Robot, position: np.ndarray, rpy0: np.ndarray, free: tuple):
    """(free angles, tensions) of straight rigid massless cables in equilibrium
    at the position: 6 equations in 6 - n angles and n tensions; None where
    MINPACK finds no root with positive tensions."""
    from scipy.optimize import root  # here: importing scipy.optimize takes 0.35 s (measured), not every command's

    n = robot.n_cables
    rows = np.r_[1.0, 1.0, 1.0, [robot.platform_size] * 3] * robot.platform_weight  # forces, moments scaled
    weight = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]) * robot.platform_weight

    def statics(z):
        geometry = ik.pose_geometry(robot, position[None], _rotation(rpy0, free, z[:len(free)]))
        return (ik.straight_wrench(geometry)[0] @ (z[len(free):] * robot.platform_weight) - weight) / rows

    z0 = np.r_[rpy0[list(free)], np.full(n, 1.0 / n)]
    found = root(statics, z0, method="hybr", options={"xtol": XTOL})
    if not found.success or np.max(np.abs(statics(found.x))) > 1e-9 or np.any(found.x[len(free):] <= 0):
        return None
    return found.x[:len(free)], found.x[len(free):] * robot.platform_weight


def solve_crane_ik(robot: Robot, position, rpy=(0.0, 0.0, 0.0)) -> list[ik.IKSolution]:
    """IK of a robot of 3 to 5 cables at G = ``position`` [m], the imposed angles
    of ``rpy`` (roll, pitch, yaw) [rad] kept and the free ones (FREE_ANGLES)
    solved from their values there (the solution's ``rpy`` says where they
    went).  An empty list when no solution was reached; the solution's flags
    are those of solve_ik."""
    from scipy.optimize import root

    n = robot.n_cables
    free = FREE_ANGLES[n]
    position = np.asarray(position, dtype=float)
    rpy0 = np.asarray(rpy, dtype=float)
    start = _rigid_start(robot, position, rpy0, free)
    if start is None:
        return []
    angles, tensions = start
    geometry = ik.pose_geometry(robot, position[None], _rotation(rpy0, free, angles))
    y0 = ik.straight_guess(geometry, tensions[None])[0]
    scales = ik.Scales.of(robot)
    column = np.tile([scales.force, scales.force, scales.length], n)
    k = len(free)

    def equations(z):
        geo = ik.pose_geometry(robot, position[None], _rotation(rpy0, free, z[:k]))
        closure, eq = ik.residual(robot, geo, (z[k:] * column).reshape(1, n, 3))
        return np.r_[closure.ravel() / scales.length, eq[0, :3] / scales.force, eq[0, 3:] / scales.moment]

    with np.errstate(all="ignore"):
        found = root(equations, np.r_[angles, y0.ravel() / column], method="hybr", options={"xtol": XTOL})
    z = found.x
    y = (z[k:] * column).reshape(n, 3)
    if not (np.all(np.isfinite(z)) and np.all(y[:, 0] > 0) and np.all(y[:, 2] > 0)):
        return []
    rotation = _rotation(rpy0, free, z[:k])
    geometry = ik.pose_geometry(robot, position[None], rotation)
    closure, equilibrium = ik.residual(robot, geometry, y[None])
    residual = float(ik.scaled_residual(robot, closure, equilibrium)[0])
    if not residual <= ik.TOLERANCE:
        return []
    # Condition number of the square system's scaled Jacobian (the free angles
    # among its unknowns), by central differences of the residuals.
    jac = np.empty((2 * n + 6, 2 * n + 6))
    for j in range(2 * n + 6):
        h = np.zeros(2 * n + 6)
        h[j] = 1e-6 * max(1.0, abs(z[j]))
        jac[:, j] = (equations(z + h) - equations(z - h)) / (2 * h[j])
    condition = float(np.linalg.cond(jac))
    quantities = {key: value[0] for key, value in ik.cable_quantities(robot, geometry, y[None]).items()}
    escaped = bool(ik.escape_margin(robot, geometry, y[None])[0] > 0.0)
    flags = ik.solution_flags(robot, quantities, condition, escaped)
    solution = ik.IKSolution(fx=y[:, 0].copy(), fz=y[:, 1].copy(), rest_length=y[:, 2].copy(), residual=residual,
                             condition_number=condition, iterations=int(found.nfev), flags=tuple(flags),
                             free_angles=tuple(ANGLE_NAMES[a] for a in free),
                             rpy=tuple(float(v) for v in matrix_to_rpy(rotation)), **quantities)
    return [solution]


def solve_ik(robot: Robot, position, orientation=None, **options) -> list[ik.IKSolution]:
    """The IK of any robot: :func:`.ik.solve_ik` (``options`` are its) for 6 to
    12 cables, :func:`solve_crane_ik` for 3 to 5, ``orientation`` then giving
    the imposed angles and the start of the free ones (the solutions' ``rpy``
    say where they went).  What the package exports as ``solve_ik``."""
    if robot.n_cables >= 6:
        return ik.solve_ik(robot, position, orientation, **options)
    rpy = matrix_to_rpy(as_rotation(orientation))
    return solve_crane_ik(robot, as_position(position), rpy)
