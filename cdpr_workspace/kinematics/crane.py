"""Inverse kinematics of an under-constrained robot: 3 to 5 cables (a crane run
on some of its winches), docs/method.md, section 11.

Only n of the platform's six coordinates can be imposed; the others follow from
equilibrium.  The imposed coordinates are the position of G and, for n = 4, the
yaw, for n = 5 the yaw and the pitch (robot.FREE_ANGLES lists the free ones).  The
2n + 6 unknowns (the free angles, fx, fz and L0 of each cable) solve the 2n
closure and 6 equilibrium equations: a square system, solved by the compiled
Newton of :mod:`.crane_kernel` (the one the cross-sections and paths
continue) from the rigid massless statics (6 equations in the free angles and
the n tensions, solved first by MINPACK's hybrid Powell method).

Of the equilibria at a position (a crane's platform also balances upside
down), the one found is the one continued from the start orientation (the
request's, level by default); whether it is stable is issue 27's condition.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..model.pose import as_position, as_rotation, matrix_to_rpy, rpy_to_matrix
from ..model.robot import Robot
from . import ik

ANGLE_NAMES = ("roll", "pitch", "yaw")
#: MINPACK's tolerance on the scaled unknowns of the rigid statics.
XTOL = 1e-13
#: Newton iterations (with ik.FAR_BACKTRACKS halvings) from the rigid start.
NEWTON_ITERATIONS = 40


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
    of ``rpy`` (roll, pitch, yaw) [rad] kept and the free ones
    (Robot.free_angles) solved from their values there (the solution's ``rpy``
    says where they went).  An empty list when no solution was reached; the
    solution's flags are those of solve_ik."""
    n = robot.n_cables
    free = robot.free_angles
    position = np.asarray(position, dtype=float)
    rpy0 = np.asarray(rpy, dtype=float)
    start = _rigid_start(robot, position, rpy0, free)
    if start is None:
        return []
    angles, tensions = start
    geometry = ik.pose_geometry(robot, position[None], _rotation(rpy0, free, angles))
    y = np.empty((n + 1, 3))
    y[:n] = ik.straight_guess(geometry, tensions[None])[0]
    y[n] = rpy0
    y[n, list(free)] = angles
    found = newton(robot, position, y, max_iterations=NEWTON_ITERATIONS, backtracks=ik.FAR_BACKTRACKS)
    if found is None:
        return []
    iterations, residual, condition, _ = found
    rotation = rpy_to_matrix(y[n])
    geometry = ik.pose_geometry(robot, position[None], rotation)
    cables = y[None, :n]
    quantities = {key: value[0] for key, value in ik.cable_quantities(robot, geometry, cables).items()}
    escaped = bool(ik.escape_margin(robot, geometry, cables)[0] > 0.0)
    flags = ik.solution_flags(robot, quantities, condition, escaped)
    solution = ik.IKSolution(fx=y[:n, 0].copy(), fz=y[:n, 1].copy(), rest_length=y[:n, 2].copy(),
                             residual=residual, condition_number=condition, iterations=iterations,
                             flags=tuple(flags), free_angles=tuple(ANGLE_NAMES[a] for a in free),
                             rpy=tuple(float(v) for v in matrix_to_rpy(rotation)), **quantities)
    return [solution]


def newton(robot: Robot, position, y: np.ndarray, max_iterations: int, backtracks: int):
    """crane_kernel.newton_crane at G = ``position`` from ``y`` (n + 1, 3),
    updated in place: (iterations, residual, condition number, sign of det),
    None when it did not converge to positive fx and L0."""
    from .continuation import kernel_model
    from .crane_kernel import newton_crane
    from .ik_kernel import workspace

    n = robot.n_cables
    model = kernel_model(robot)
    geo = (np.empty(n), np.empty(n), np.empty((6, n)), np.empty((6, n)))
    ws = workspace(n, np.ones(n), model.fx_floor, model.kappa)  # (a crane has no tension distribution)
    px, py, pz = (float(v) for v in position)
    converged, iterations, residual, condition, sign = newton_crane(model, px, py, pz, y, geo, ws,
                                                                    int(max_iterations), -1, int(backtracks))
    if not (converged and np.all(y[:n, 0] > 0) and np.all(y[:n, 2] > 0)):
        return None
    return int(iterations), float(residual), float(condition), float(sign)


def solution_rows(robot: Robot) -> int:
    """Rows of a solution as the kernels keep it: one per cable, and a crane's
    orientation row (its (roll, pitch, yaw) [rad], crane_kernel)."""
    return robot.n_cables + (1 if robot.free_angles else 0)


def kernel_solution(robot: Robot, cables: np.ndarray, rpy) -> np.ndarray:
    """A solution as the kernels keep it, (solution_rows, 3): the cables' (n, 3)
    unknowns and, for a crane, the orientation row ``rpy`` [rad] below them."""
    if not robot.free_angles:
        return cables
    return np.vstack([cables, rpy])


def rotations_of(robot: Robot, y: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """The rotations (p, 3, 3) solutions ``y`` (p, solution_rows, 3) stand at: a
    crane's from its orientation row, ``rotation`` for every other robot."""
    y = np.asarray(y, dtype=float)
    if not robot.free_angles:
        return np.broadcast_to(rotation, (len(y), 3, 3))
    return np.array([rpy_to_matrix(row) for row in y[:, robot.n_cables]]).reshape(-1, 3, 3)


def solve_ik(robot: Robot, position, orientation=None, **options) -> list[ik.IKSolution]:
    """The IK of any robot: :func:`.ik.solve_ik` (``options`` are its) for 6 to
    12 cables, :func:`solve_crane_ik` for 3 to 5, ``orientation`` then giving
    the imposed angles and the start of the free ones (the solutions' ``rpy``
    say where they went).  What the package exports as ``solve_ik``."""
    if robot.n_cables >= 6:
        return ik.solve_ik(robot, position, orientation, **options)
    if options.get("all_solutions"):
        raise InputError(f"all_solutions: {robot.name} has {robot.n_cables} cables, and the multi-start search "
                         "for every solution is not available for a crane (3 to 5 cables) yet; ask for the "
                         "first solution (the equilibrium continued from the orientation given)")
    rpy = matrix_to_rpy(as_rotation(orientation))
    return solve_crane_ik(robot, as_position(position), rpy)
