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
#: The multi-start search (search_crane_solutions): seeds, Newton iterations
#: per seed (ik.search_solutions' 60), and how far [rad] the "near" seeds move
#: the free angles.
SEARCH_SEEDS = 600
SEARCH_ITERATIONS = 60
ANGLE_NEAR = 0.5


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


def solve_crane_ik(robot: Robot, position, rpy=(0.0, 0.0, 0.0), all_solutions: bool = False,
                   search_seeds: int = SEARCH_SEEDS) -> list[ik.IKSolution]:
    """IK of a robot of 3 to 5 cables at G = ``position`` [m], the imposed angles
    of ``rpy`` (roll, pitch, yaw) [rad] kept and the free ones
    (Robot.free_angles) solved from their values there (the solution's ``rpy``
    says where they went).  An empty list when no solution was reached; the
    solution's flags are those of solve_ik.  ``all_solutions``: every distinct
    equilibrium the multi-start search (:func:`search_crane_solutions`, with
    ``search_seeds`` seeds) finds as well, shortest cables first."""
    n = robot.n_cables
    free = robot.free_angles
    position = np.asarray(position, dtype=float)
    rpy0 = np.asarray(rpy, dtype=float)
    found = []  # (y (n + 1, 3), newton's (iterations, residual, condition, sign))
    start = _rigid_start(robot, position, rpy0, free)
    if start is not None:
        angles, tensions = start
        y = _straight(robot, _geometry(robot, position, rpy0, free, angles), rpy0, free, angles, tensions)
        solved = newton(robot, position, y, max_iterations=NEWTON_ITERATIONS, backtracks=ik.FAR_BACKTRACKS)
        if solved is not None:
            found.append((y, solved))
    if all_solutions:
        known = found[0][0] if found else None
        for y, solved in search_crane_solutions(robot, position, rpy0, known, n_seeds=search_seeds):
            if all(not _same_equilibrium(robot, y, other) for other, _ in found):
                found.append((y, solved))
        found.sort(key=lambda item: float(item[0][:n, 2].sum()))
    return [_solution(robot, position, y, *solved[:3]) for y, solved in found]


def _geometry(robot: Robot, position, rpy0, free, angles) -> ik.Geometry:
    """The pose's geometry at the orientation rpy0 with the free angles set to ``angles``."""
    return ik.pose_geometry(robot, position[None], _rotation(rpy0, free, angles))


def _straight(robot: Robot, geometry: ik.Geometry, rpy0, free, angles, tensions) -> np.ndarray:
    """A kernel solution (n + 1, 3) of straight inextensible cables with
    ``tensions`` in ``geometry`` (:func:`_geometry` of rpy0 and ``angles``)."""
    n = robot.n_cables
    y = np.empty((n + 1, 3))
    y[:n] = ik.straight_guess(geometry, np.asarray(tensions, dtype=float)[None])[0]
    y[n] = rpy0
    y[n, list(free)] = angles
    return y


def _solution(robot: Robot, position, y: np.ndarray, iterations: int, residual: float,
              condition: float) -> ik.IKSolution:
    """The IKSolution of the kernel solution ``y`` (n + 1, 3) Newton converged
    to at G = ``position``, with its iterations, residual and condition number."""
    n = robot.n_cables
    rotation = rpy_to_matrix(y[n])
    geometry = ik.pose_geometry(robot, position[None], rotation)
    cables = y[None, :n]
    quantities = {key: value[0] for key, value in ik.cable_quantities(robot, geometry, cables).items()}
    escaped = bool(ik.escape_margin(robot, geometry, cables)[0] > 0.0)
    flags = ik.solution_flags(robot, quantities, condition, escaped)
    return ik.IKSolution(fx=y[:n, 0].copy(), fz=y[:n, 1].copy(), rest_length=y[:n, 2].copy(),
                         residual=residual, condition_number=condition, iterations=iterations,
                         flags=tuple(flags), free_angles=tuple(ANGLE_NAMES[a] for a in robot.free_angles),
                         rpy=_reported_rpy(robot, rotation, y[n]), **quantities)


def _reported_rpy(robot: Robot, rotation: np.ndarray, angles: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of ``rotation`` that keep the imposed angles as
    the kernel held them (``angles``, its orientation row).  The usual form
    (pitch in [-pi/2, pi/2], pose.matrix_to_rpy) does, except for a platform
    turned over (the solved pitch beyond pi/2): there it gives the same rotation
    as (roll + pi, pi - pitch, yaw + pi), which would show a 4-cable crane's
    imposed yaw moved by pi; the other form, each angle in [-pi, pi), is taken."""
    roll, pitch, yaw = (float(v) for v in matrix_to_rpy(rotation))
    imposed = [a for a in range(3) if a not in robot.free_angles]
    if imposed and np.max(np.abs(_wrap(np.array([roll, pitch, yaw])[imposed] - angles[imposed]))) > 1e-9:
        roll, pitch, yaw = (float(v) for v in _wrap(np.array([roll + np.pi, np.pi - pitch, yaw + np.pi])))
    return roll, pitch, yaw


def _wrap(angles: np.ndarray) -> np.ndarray:
    """Angles [rad] brought into [-pi, pi)."""
    return (angles + np.pi) % (2.0 * np.pi) - np.pi


def search_crane_solutions(robot: Robot, position, rpy0, known: np.ndarray | None = None, *,
                           n_seeds: int = SEARCH_SEEDS, seed: int = 0) -> list:
    """Every distinct equilibrium a multi-start Newton reaches at G = ``position``
    [m], the imposed angles of ``rpy0`` [rad] kept: [(y (n + 1, 3), newton's
    (iterations, residual, condition, sign))], in the order found.

    As ik.search_solutions does for six cables, the seeds perturb cables (rest
    lengths of random subsets stretched up to 100 times: the slack branches;
    forces by factors in [0.05, 3]); here their free angles are drawn too.  A
    quarter of the seeds keep ``known``'s angles (or rpy0's), a quarter move
    them by up to ANGLE_NEAR, and half draw them over every orientation (roll
    and yaw in [-pi, pi], pitch in [-pi/2, pi/2]: a crane's platform also
    balances turned over).  Each seed's cables start straight at its own
    orientation, with the least-squares rigid tensions there (at least a tenth
    of the platform's weight each), before the perturbation.  Reproducible
    (``seed``)."""
    n, free = robot.n_cables, list(robot.free_angles)
    position = np.asarray(position, dtype=float)
    rpy0 = np.asarray(rpy0, dtype=float)
    rng = np.random.default_rng(seed)
    centre = (known[n] if known is not None else rpy0)[free]
    kind = np.arange(n_seeds) * 4 // n_seeds  # 0: the centre's angles, 1: near them, 2 and 3: anywhere
    near = centre + rng.uniform(-ANGLE_NEAR, ANGLE_NEAR, (n_seeds, len(free)))
    wide = rng.uniform(-1.0, 1.0, (n_seeds, len(free))) * np.where(np.array(free) == 1, 0.5 * np.pi, np.pi)
    angles = np.where((kind == 0)[:, None], centre, np.where((kind == 1)[:, None], near, wide))
    chosen = rng.random((n_seeds, n)) < rng.uniform(0.15, 0.85, (n_seeds, 1))
    stretch = np.where(chosen, np.exp(rng.uniform(np.log(1.001), np.log(100.0), (n_seeds, n))), 1.0)
    force = np.exp(rng.uniform(np.log(0.05), np.log(3.0), (n_seeds, n, 2)))
    floor = 0.1 * robot.platform_weight
    found = []
    for j in range(n_seeds):
        if j == 0 and known is not None:
            y = known.copy()
        else:
            geometry = _geometry(robot, position, rpy0, free, angles[j])
            y = _straight(robot, geometry, rpy0, free, angles[j], _rigid_tensions(robot, geometry, floor))
            if j > 0:
                y[:n, 2] *= stretch[j]
                y[:n, :2] *= force[j]
        solved = newton(robot, position, y, max_iterations=SEARCH_ITERATIONS, backtracks=ik.FAR_BACKTRACKS)
        if solved is not None and all(not _same_equilibrium(robot, y, other) for other, _ in found):
            found.append((y, solved))
    return found


def _rigid_tensions(robot: Robot, geometry: ik.Geometry, floor: float) -> np.ndarray:
    """Least-squares tensions of straight rigid massless cables balancing the
    platform's weight in ``geometry`` (a crane's W is 6 x n), at least ``floor``."""
    wrench = ik.straight_wrench(geometry)[0]
    weight = np.array([0.0, 0.0, robot.platform_weight, 0.0, 0.0, 0.0])
    tensions = np.linalg.lstsq(wrench, weight, rcond=None)[0]
    return np.where(np.isfinite(tensions), np.maximum(tensions, floor), floor)


def _same_equilibrium(robot: Robot, a: np.ndarray, b: np.ndarray, rtol: float = 1e-6) -> bool:
    """Two kernel solutions (n + 1, 3) are one: cables as ik._same_solution
    compares them, orientations the same rotation to 1e-6 rad."""
    n = robot.n_cables
    if not ik._same_solution(a[:n], b[:n], rtol):
        return False
    turn = rpy_to_matrix(a[n]).T @ rpy_to_matrix(b[n])
    return bool(np.arccos(np.clip(0.5 * (np.trace(turn) - 1.0), -1.0, 1.0)) <= 1e-6)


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
    if options.get("initial_guess") is not None:
        raise InputError(f"initial_guess: {robot.name} has {robot.n_cables} cables, whose IK starts from the rigid "
                         "statics at the orientation given (a guess of the cables alone would not set the free angles)")
    rpy = matrix_to_rpy(as_rotation(orientation))
    return solve_crane_ik(robot, as_position(position), rpy, all_solutions=bool(options.get("all_solutions")),
                          search_seeds=int(options.get("search_seeds", SEARCH_SEEDS)))
