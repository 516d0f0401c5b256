"""Forward kinematics with sagging cables: the pose from the six rest lengths.

The same 18 equations as the IK (docs/method.md, section 3): 12 closure
equations and 6 equilibrium equations, now with the rest lengths L0_i given and
the pose (G, and the orientation as a rotation vector theta about the guess's
orientation) and the 12 forces (fx_i, fz_i) unknown.  They are solved by the
compiled Newton of :mod:`.fk_kernel` from straight-cable forces at the guess;
where it fails, with MINPACK's hybrid Powell method (scipy.optimize.root, "hybr"), in scaled
unknowns (metres, radians, platform weights) and scaled residuals (metres,
platform weights, weight x platform size), Levenberg-Marquardt ("lm") where
Powell's method stalls, from a guess: the controller's
previous pose, or the robot file's section start.  When that fails, a
continuation in the rest lengths from the guess's own IK rest lengths (the pose
the guess is, exactly) to the given ones, in up to 32 sub-steps.

``all_solutions``: the same from a reproducible set of start poses over the
winches' box (FK_SEEDS of them); distinct converged solutions are kept.  Like
the IK's search, it is not a proof that no other solution exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..model import cable
from ..model.pose import PoseError, as_position, as_rotation, matrix_to_rpy
from ..model.robot import Robot
from . import fk_kernel
from .crane import newton as crane_newton
from .crane import kernel_solution, solve_crane_ik
from .continuation import kernel_model
from .ik import (
    SINGULAR_CONDITION,
    Scales,
    cable_quantities,
    condition_number,
    escape_margin,
    pose_geometry,
    rigid_statics,
    scaled_residual,
    solution_flags,
    solve_ik,
    straight_guess,
    wrench_columns,
)
from .ik import residual as ik_residual

#: Largest scaled residual of an accepted FK solution (as the IK's).
TOLERANCE = 1e-9
#: Start poses of the all-solutions search.
FK_SEEDS = 40
#: Iterations of the compiled Newton.
MAX_ITERATIONS = 40
#: Sub-steps of the rest-length continuation, at most.
CONTINUATION_STEPS = 32


class FKError(InputError):
    """Rest lengths or a guess that cannot be used; the message names the field."""


@dataclass(frozen=True)
class FKSolution:
    """A pose reached by the platform with the given rest lengths, SI units."""

    position: np.ndarray  # (3,) m, G in the world frame
    rotation: np.ndarray  # (3, 3)
    fx: np.ndarray  # (n,) N
    fz: np.ndarray  # (n,) N
    rest_length: np.ndarray  # (n,) m, as given
    tension_at_winch: np.ndarray  # (n,) N
    residual: float  # largest scaled residual of the 18 equations
    condition_number: float  # of the scaled reduced IK Jacobian at this pose
    #: Workspace conditions this pose violates (as the IK's flags):
    #: tension_above_limit, below_ground, near_singular, escaped.
    flags: tuple[str, ...] = ()

    @property
    def rpy(self) -> tuple[float, float, float]:
        return matrix_to_rpy(self.rotation)

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        x, y, z, w = Rotation.from_matrix(self.rotation).as_quat()
        return float(x), float(y), float(z), float(w)

    def as_dict(self) -> dict:
        return {
            "position": self.position.tolist(), "rpy": list(self.rpy), "quaternion": list(self.quaternion),
            "fx": self.fx.tolist(), "fz": self.fz.tolist(), "rest_length": self.rest_length.tolist(),
            "tension_at_winch": self.tension_at_winch.tolist(), "residual": self.residual,
            "condition_number": self.condition_number if math.isfinite(self.condition_number) else None,
            "flags": list(self.flags),
        }


def _residuals(robot: Robot, scales: Scales, base: np.ndarray, l0: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The 2n + 6 scaled residuals at scaled unknowns z = (G [m], theta [rad], fx, fz [weights])."""
    n = l0.shape[0]
    position = z[:3]
    rotation = Rotation.from_rotvec(z[3:6]).as_matrix() @ base
    fx = z[6:6 + n] * scales.force
    fz = z[6 + n:6 + 2 * n] * scales.force
    geometry = pose_geometry(robot, position[None], rotation)
    c = cable.closure(fx, fz, l0, robot.cable_weights, robot.stiffnesses)
    m_fx, m_fz = wrench_columns(geometry)
    eq = m_fx[0] @ fx + m_fz[0] @ fz
    eq[2] -= robot.platform_weight
    return np.concatenate([c.x - geometry.x_b[0], c.z - geometry.z_b[0], eq[:3] / scales.force,
                           eq[3:] / scales.moment])


def _compiled(robot: Robot, l0: np.ndarray, position: np.ndarray, rotation: np.ndarray,
              forces: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The compiled Newton (fk_kernel) from a start; forces None: straight rigid
    cables at the start pose.  (position, rotation, y (6, 3)) or None."""
    model = kernel_model(robot)
    position = np.array(position, dtype=float)
    rotation = np.array(rotation, dtype=float)
    if forces is None:
        forces = np.zeros((robot.n_cables, 2))
        if not fk_kernel.straight_forces(model, position, rotation, forces):
            return None
    else:
        forces = np.array(forces, dtype=float)
    converged, _, residual, condition, _ = fk_kernel.fk_newton(model, l0, position, rotation, forces,
                                                               TOLERANCE, MAX_ITERATIONS)
    if not converged:
        return None
    y = np.stack([forces[:, 0], forces[:, 1], l0], axis=-1)
    if robot.free_angles:
        condition = _crane_condition(robot, position, rotation, y)
    return position, rotation, y, residual, condition


def _crane_condition(robot: Robot, position, rotation, y) -> float:
    """A crane's condition number at a solution: that of its IK's reduced
    matrix (crane_kernel, the free angles among its unknowns), as its IK and
    sections report it; inf where that Newton does not hold the solution."""
    kernel_y = kernel_solution(robot, y, matrix_to_rpy(rotation))
    found = crane_newton(robot, position, kernel_y, max_iterations=0, backtracks=0)
    return math.inf if found is None else found[2]


def _solve(robot: Robot, l0: np.ndarray, position: np.ndarray, rotation: np.ndarray,
           forces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Root of the 18 equations from a start; (position, rotation, y (6, 3)) or None.

    The compiled Newton first, MINPACK where it fails."""
    fast = _compiled(robot, l0, position, rotation, forces)
    if fast is not None:
        return fast[:3]
    scales = Scales.of(robot)
    z0 = np.concatenate([position, np.zeros(3), forces[:, 0] / scales.force, forces[:, 1] / scales.force])
    def equations(z):
        return _residuals(robot, scales, rotation, l0, z)

    with np.errstate(all="ignore"):
        found = root(equations, z0, method="hybr", options={"xtol": 1e-13, "maxfev": 400})
        if not found.success:  # Levenberg-Marquardt where Powell's dogleg stalls
            found = root(equations, z0, method="lm", options={"xtol": 1e-13, "ftol": 1e-15, "maxiter": 2000})
    z = found.x
    n = robot.n_cables
    if not np.all(np.isfinite(z)) or not np.all(z[6:6 + n] > 0):
        return None
    new_rotation = Rotation.from_rotvec(z[3:6]).as_matrix() @ rotation
    y = np.stack([z[6:6 + n] * scales.force, z[6 + n:6 + 2 * n] * scales.force, l0], axis=-1)
    geometry = pose_geometry(robot, z[:3][None], new_rotation)
    if geometry.degenerate[0]:
        return None
    closure, equilibrium = ik_residual(robot, geometry, y[None])
    if not scaled_residual(robot, closure, equilibrium)[0] <= TOLERANCE:
        return None
    return z[:3].copy(), new_rotation, y


def _start_forces(robot: Robot, position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(forces (6, 2), IK rest lengths (6,)) of the IK solution at a start pose."""
    try:
        found = (solve_ik(robot, position, rotation, search_seeds=100) if not robot.free_angles
                 else solve_crane_ik(robot, position, matrix_to_rpy(rotation)))
    except PoseError:
        return None
    if not found:
        return None
    return np.stack([found[0].fx, found[0].fz], axis=-1), found[0].rest_length


def _from_guess(robot: Robot, l0: np.ndarray, position: np.ndarray, rotation: np.ndarray):
    # A controller's previous pose is close: straight-cable forces there are
    # usually enough for the compiled Newton (about 60 us on MARIONET-CRANE).
    fast = _compiled(robot, l0, position, rotation, None)
    if fast is not None:
        return fast[:3]
    start = _start_forces(robot, position, rotation)
    if start is None:
        return None
    forces, l0_guess = start
    direct = _solve(robot, l0, position, rotation, forces)
    if direct is not None:
        return direct
    # Near a change of branch the guess's IK solution may be a slack one: try the
    # forces of straight rigid cables at the guess too.
    geometry = pose_geometry(robot, position[None], rotation)
    tensions, feasible = rigid_statics(robot, geometry)
    if feasible[0]:
        straight = _solve(robot, l0, position, rotation, straight_guess(geometry, tensions)[0, :, :2])
        if straight is not None:
            return straight
    # Continuation in the rest lengths, from those the guess pose has.
    t, step = 0.0, 1.0 / 4
    current = (position, rotation, np.stack([forces[:, 0], forces[:, 1], l0_guess], axis=-1))
    for _ in range(CONTINUATION_STEPS):
        trial_t = min(1.0, t + step)
        trial = _solve(robot, l0_guess + trial_t * (l0 - l0_guess), current[0], current[1], current[2][:, :2])
        if trial is None:
            step /= 2
            continue
        t, current = trial_t, trial
        if t >= 1.0:
            return current
        step = min(2 * step, 1.0 - t)
    return None


def _check(robot: Robot, rest_lengths, guess_position, guess_orientation):
    l0 = np.asarray(rest_lengths, dtype=float).reshape(-1)
    if l0.shape != (robot.n_cables,):
        raise FKError(f"rest_length: got {l0.size} values, expected {robot.n_cables} (one per cable, m)")
    if not (np.all(np.isfinite(l0)) and np.all(l0 > 0)):
        raise FKError(f"rest_length: got {l0.tolist()}, expected positive finite lengths (m)")
    try:
        position = None if guess_position is None else as_position(guess_position)
        rotation = as_rotation(guess_orientation)
    except PoseError as error:
        raise FKError(f"guess: {error}") from None
    return l0, position, rotation


def solve_fk(robot: Robot, rest_lengths, guess_position=None, guess_orientation=None,
             all_solutions: bool = False) -> list[FKSolution]:
    """Poses of the platform with the given rest lengths [m] (6,).

    ``guess_position`` [m] and ``guess_orientation`` (None, rpy, quaternion or a
    matrix): the controller's previous pose; default the robot file's section
    start.  Returns the solution reached from the guess (an empty list when none:
    a clear answer, never a hang), or with ``all_solutions`` every distinct one
    found, the one nearest the guess first.
    """
    l0, position, rotation = _check(robot, rest_lengths, guess_position, guess_orientation)
    if position is None:
        position = np.array([*robot.start_xy, robot.section_altitude])
    if not all_solutions:
        # The controller's case, in about 70 us: the compiled Newton from the guess
        # with straight-cable forces, its residual and condition number kept.
        fast = _compiled(robot, l0, position, rotation, None)
        if fast is not None:
            return [_fast_solution(robot, *fast)]
    found = [f for f in [_from_guess(robot, l0, position, rotation)] if f is not None]
    if all_solutions:
        rng = np.random.default_rng(0)
        lo = robot.winches.min(axis=0)
        hi = robot.winches.max(axis=0)
        for _ in range(FK_SEEDS):
            start = lo + rng.random(3) * (hi - lo)
            start[2] = robot.ground_altitude + rng.random() * (robot.winches[:, 2].min() - robot.ground_altitude)
            candidate = _from_guess(robot, l0, start, rotation)
            if candidate is not None and all(np.linalg.norm(candidate[0] - f[0]) > 1e-6 for f in found):
                found.append(candidate)
        found.sort(key=lambda f: float(np.linalg.norm(f[0] - position)))
    return [_solution(robot, *f) for f in found]


def _fast_solution(robot: Robot, position, rotation, y, residual, condition) -> FKSolution:
    """An FKSolution from the compiled Newton's own residual and condition number."""
    fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
    w = robot.cable_weights
    z_b = position[2] + (rotation @ robot.attachments.T)[2] - robot.winches[:, 2]
    q = {"tension_at_winch": cable.tension_at_winch(fx, fz, l0, w),
         "tension_at_platform": cable.tension_at_platform(fx, fz),
         "lowest_point_z": robot.winches[:, 2] + cable.lowest_point(fx, fz, l0, w, robot.stiffnesses, z_b)}
    escaped = bool(escape_margin(robot, pose_geometry(robot, position[None], rotation), y[None])[0] > 0.0)
    return FKSolution(position=position, rotation=rotation, fx=fx.copy(), fz=fz.copy(), rest_length=l0.copy(),
                      tension_at_winch=q["tension_at_winch"], residual=float(residual),
                      condition_number=float(condition), flags=tuple(solution_flags(robot, q, condition, escaped)))


def _solution(robot: Robot, position, rotation, y) -> FKSolution:
    geometry = pose_geometry(robot, position[None], rotation)
    closure, equilibrium = ik_residual(robot, geometry, y[None])
    condition, _ = condition_number(robot, geometry, y[None])
    if robot.free_angles:
        condition = np.array([_crane_condition(robot, position, rotation, y)])
    q = {k: v[0] for k, v in cable_quantities(robot, geometry, y[None]).items()}
    flags = solution_flags(robot, q, condition[0], bool(escape_margin(robot, geometry, y[None])[0] > 0.0))
    return FKSolution(
        position=position, rotation=rotation, fx=y[:, 0].copy(), fz=y[:, 1].copy(), rest_length=y[:, 2].copy(),
        tension_at_winch=cable.tension_at_winch(y[:, 0], y[:, 1], y[:, 2], robot.cable_weights),
        residual=float(scaled_residual(robot, closure, equilibrium)[0]),
        condition_number=float(condition[0]), flags=tuple(flags),
    )


__all__ = ["FKError", "FKSolution", "SINGULAR_CONDITION", "solve_fk"]
