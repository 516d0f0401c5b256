"""Whole-path reachability: can the platform follow this trajectory, on one
continuous IK branch, and where does it first fail, and why?

What a robot controller asks before it moves (docs/method.md, section 9).  IK
follows one solution branch from the first waypoint (the robot's current
solution when given, else the first solution of solve_ik), sub-stepping every
segment, so that a jump to another branch between waypoints is never reported
as reachable.  The same conditions, limits and labels as the cross-section
(:mod:`.conditions`); the compiled following is :mod:`..kinematics.continuation_kernel`.

Margins are in physical units, positive inside the workspace:

- ``tension`` [N]: the smallest, over the cables, of a cable's tension limit
  minus its largest tension;
- ``min_tension`` [N]: the smallest tension minus ``limits.min_tension`` (when set);
- ``ground_clearance`` [m] (6,): altitude of each cable's lowest point above the ground;
- ``rest_length`` [m] (6,): distance of each rest length to its nearest bound (when set);
- ``condition_number`` of the scaled reduced Jacobian (the singular limit is 1e8);
- ``distance_to_border`` [m]: the arc length along the path from the waypoint to
  the next place the path leaves the workspace (a crossing of a requested
  condition or the end of the branch, located to the precision as the first
  violation is); NaN where the path does not leave it after the waypoint (always
  at the last waypoint) and at a waypoint outside.  Arc length of the position,
  as ``first_violation.arc_length``: a segment that only turns adds none.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..kinematics import continuation_kernel as K
from ..kinematics.continuation import kernel_model, with_limits
from ..kinematics.crane import ANGLE_NAMES, kernel_solution, rotations_of, solution_rows, solve_crane_ik
from ..kinematics.ik import SINGULAR_CONDITION, IKSolution, pose_geometry, solution_flags, solve_ik
from ..kinematics.seeds import SEARCH_SEEDS, SeedTable
from ..model import conditions as cond
from ..model.conditions import Condition, Limits
from ..model.interference import worst_pairs
from ..model.stability import margins_of, stiffness_of
from ..model.config_file import ConfigError, check_keys, parse_yaml, read_text, short
from ..model.pose import MAX_COORDINATE, PoseError, as_position, as_rotation, matrix_to_rpy
from ..model.robot import Robot

#: Default largest sub-step: translation [m] and rotation [rad].
STEP = 0.01
ANGLE_STEP = 0.01
#: Default precision of the first violation's location: [m] and [rad].
PRECISION = 1e-3
ANGLE_PRECISION = 1e-3
#: Poses of check_substeps at most (the points of a figure).
MAX_DRAWN = 100_000
#: Bounds of a request (a path check is answered in bounded time).
MAX_WAYPOINTS = 100_000
MAX_SUBSTEPS = 5_000_000
STEP_RANGE = (1e-4, 10.0)  # m
ANGLE_STEP_RANGE = (1e-4, 1.0)  # rad
#: Condition of the waypoints after the end of the branch.
UNREACHED = "unreached"


class PathError(InputError):
    """A path, a step or a start solution that cannot be used; the message names the field."""


@dataclass(frozen=True)
class PathRequest:
    """A path check, SI units.  ``positions`` (n, 3) [m]; ``orientations``: None
    (identity at every waypoint), one orientation for all, or n of them (3x3
    matrices, quaternions (x, y, z, w) or roll, pitch, yaw [rad])."""

    positions: np.ndarray
    orientations: object = None
    conditions: tuple = ()
    limits: Limits = field(default_factory=Limits)
    step: float = STEP  # m
    angle_step: float = ANGLE_STEP  # rad
    start_solution: np.ndarray | None = None  # (6, 3) fx [N], fz [N], rest length [m] at waypoint 0


@dataclass(frozen=True)
class Violation:
    """The first place the path leaves the workspace: on segment ``index`` (from
    waypoint index to index + 1; index -1: at waypoint 0 itself), at arc length
    ``arc_length`` [m] from waypoint 0, the last inside pose (within the location
    precision of the crossing) with its solution."""

    index: int
    position: np.ndarray
    rotation: np.ndarray
    condition: str
    arc_length: float
    solution: np.ndarray | None

    def as_dict(self) -> dict:
        return {"index": self.index, "position": self.position.tolist(), "rpy": list(matrix_to_rpy(self.rotation)),
                "condition": self.condition, "arc_length": self.arc_length}


@dataclass(frozen=True)
class PathResult:
    """Per waypoint (n,): ``reached`` (on the followed branch), ``reachable``
    (reached and no condition holds), ``condition`` (primary one, "none",
    "unreached" after the end of the branch), ``violated`` (all), the solution
    ``y`` (n, 6, 3) (nan where not reached; :meth:`solution` for the whole IK
    solution) and the margins; ``first_violation`` or None; ``stats``."""

    robot: Robot
    positions: np.ndarray
    rotations: np.ndarray
    reached: np.ndarray
    reachable: np.ndarray
    condition: tuple[str, ...]
    violated: tuple[tuple[str, ...], ...]
    y: np.ndarray
    margins: dict[str, np.ndarray]
    #: (n, 5, 6) per cable: tension at the winch, at the platform, smallest
    #: tension [N], lowest point altitude [m]; [:, 4, 0] the residual.
    terms: np.ndarray
    first_violation: Violation | None
    branch_end: Violation | None  # where the followed branch ends (its last waypoint's solution)
    stats: dict

    def solution(self, k: int) -> IKSolution | None:
        """The IK solution at waypoint k, None where it was not reached."""
        if not self.reached[k]:
            return None
        t = self.terms[k]
        q = {"tension_at_winch": t[0].copy(), "tension_at_platform": t[1].copy(), "lowest_point_z": t[3].copy()}
        condition = float(self.margins["condition_number"][k])
        angles = self.robot.free_angles
        crane = {} if not angles else {"rpy": matrix_to_rpy(self.rotations[k]),
                                       "free_angles": tuple(ANGLE_NAMES[a] for a in angles)}
        return IKSolution(fx=self.y[k, :, 0].copy(), fz=self.y[k, :, 1].copy(), rest_length=self.y[k, :, 2].copy(),
                          residual=float(t[4, 0]), condition_number=condition, iterations=0,
                          flags=tuple(solution_flags(self.robot, q, condition)), **q, **crane)

    @property
    def ok(self) -> bool:
        """The whole path is executable on the followed branch."""
        return self.first_violation is None

    def waypoint_dict(self, k: int) -> dict:
        def value(name):
            v = self.margins[name][k]
            if np.ndim(v):
                return None if not np.all(np.isfinite(v)) else np.asarray(v).tolist()
            return float(v) if math.isfinite(v) else None

        solution = self.solution(k)
        return {
            "position": self.positions[k].tolist(), "rpy": list(matrix_to_rpy(self.rotations[k])),
            "reachable": bool(self.reachable[k]), "condition": self.condition[k],
            "violated": list(self.violated[k]),
            "margins": {name: value(name) for name in self.margins} if self.reached[k] else None,
            "solution": solution.as_dict() if solution is not None else None,
        }

    def to_dict(self) -> dict:
        return {
            "reachable": self.ok,
            "waypoints": [self.waypoint_dict(k) for k in range(len(self.positions))],
            "first_violation": self.first_violation.as_dict() if self.first_violation else None,
            "stats": self.stats,
        }


def _number(value, name: str, unit: str, bounds: tuple[float, float]) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise PathError(f"{name}: got {value!r}, expected a number in {unit}") from None
    if not (math.isfinite(v) and bounds[0] <= v <= bounds[1]):
        raise PathError(f"{name}: got {v!r} {unit}, expected {bounds[0]:g} to {bounds[1]:g} {unit}")
    return v


def _rotations(orientations, n: int) -> np.ndarray:
    if orientations is None:
        return np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    array = np.asarray(orientations, dtype=float) if not isinstance(orientations, (list, tuple)) else None
    single = array is not None and array.ndim in (1, 2) and array.shape in ((3,), (4,), (3, 3))
    if single:
        try:
            return np.broadcast_to(as_rotation(array), (n, 3, 3)).copy()
        except PoseError as error:
            raise PathError(str(error).replace("orientation:", "orientations:", 1)) from None
    items = list(orientations)
    if len(items) != n:
        raise PathError(f"orientations: got {len(items)}, expected one or one per waypoint ({n})")
    matrices = _matrices(items)
    if matrices is not None:
        return matrices
    out = np.empty((n, 3, 3))
    for k, item in enumerate(items):
        try:
            out[k] = as_rotation(item)
        except PoseError as error:
            raise PathError(f"orientations[{k}]: {str(error).split(': ', 1)[-1]}") from None
    return out


def _matrices(items) -> np.ndarray | None:
    """(n, 3, 3) when every item is a finite rotation matrix (checked at once), else
    None (the caller converts and checks them one by one, naming a bad one)."""
    try:
        array = np.asarray(items, dtype=float)
    except (TypeError, ValueError):
        return None
    if array.ndim != 3 or array.shape[1:] != (3, 3) or not np.all(np.isfinite(array)):
        return None
    gram = np.einsum("nij,nkj->nik", array, array)
    if np.abs(gram - np.eye(3)).max() > 1e-6 or not np.all(np.linalg.det(array) > 0):
        return None
    return np.ascontiguousarray(array)


def _positions(positions) -> np.ndarray:
    try:
        array = np.asarray(positions, dtype=float)
    except (TypeError, ValueError):
        raise PathError("positions: expected a list of (x, y, z) in m") from None
    if array.ndim != 2 or array.shape[1] != 3 or len(array) == 0:
        raise PathError(f"positions: got shape {array.shape}, expected (n, 3) with n >= 1, in m")
    if len(array) > MAX_WAYPOINTS:
        raise PathError(f"positions: got {len(array)} waypoints, expected at most {MAX_WAYPOINTS}")
    if not (np.all(np.isfinite(array)) and np.abs(array).max() <= MAX_COORDINATE):
        for k, p in enumerate(array):  # name the first bad one
            try:
                as_position(p, f"positions[{k}]")
            except PoseError as error:
                raise PathError(str(error)) from None
    return np.ascontiguousarray(array)


def _rules(codes: np.ndarray, limits_vector: np.ndarray) -> K.Rules:
    """The continuation's rules of a path check: with the ground among the
    conditions, a redundant robot's distribution runs the ground's pass."""
    return K.Rules(SINGULAR_CONDITION, codes, limits_vector, bool(np.any(codes == cond.GROUND_CODE)))


def _builtin(conditions) -> tuple[tuple[Condition, ...], np.ndarray]:
    key = tuple(conditions) if all(isinstance(c, str) for c in conditions) else None
    if key is not None and key in _BUILTIN_CACHE:
        return _BUILTIN_CACHE[key]
    found = _resolve_builtin(conditions)
    if key is not None and len(_BUILTIN_CACHE) < 256:
        _BUILTIN_CACHE[key] = found
    return found


_BUILTIN_CACHE: dict = {}


def _resolve_builtin(conditions) -> tuple[tuple[Condition, ...], np.ndarray]:
    try:
        chosen = cond.resolve(conditions)
    except cond.ConditionError as error:
        raise PathError(str(error)) from None
    optional = [c for c in chosen if not c.solver]
    for c in optional:
        if c.name not in cond.MARGIN_CODES:
            raise PathError(f"conditions: {c.name!r} is not built in; a path check takes "
                            f"{', '.join(cond.MARGIN_CODES)}")
    return tuple(optional), np.array([cond.MARGIN_CODES[c.name] for c in optional], dtype=np.int64)


def _start_seed(robot: Robot, start_solution, position, rotation, table: SeedTable | None):
    """(6, 3) unknowns from which Newton starts at waypoint 0 (the given start
    solution, checked, else solve_ik's first), or None (no solution); a crane's
    (n + 1, 3) with its orientation row (crane.kernel_solution)."""
    if pose_geometry(robot, position[None], rotation).degenerate[0]:
        raise PathError("positions[0]: a platform point is straight below its winch (degenerate pose)")
    if start_solution is not None and robot.free_angles:
        raise PathError(f"start_solution: a start solution is not taken for a robot of {robot.n_cables} cables "
                        "(its free angles are solved at waypoint 0)")
    if start_solution is not None:
        seed = np.asarray(start_solution, dtype=float)
        if seed.shape != (robot.n_cables, 3) or not np.all(np.isfinite(seed)):
            raise PathError(f"start_solution: got shape {seed.shape}, expected ({robot.n_cables}, 3) finite fx [N], "
                            "fz [N], rest length [m]")
        if np.any(seed[:, 0] <= 0) or np.any(seed[:, 2] <= 0):
            raise PathError("start_solution: fx and rest lengths must be positive (N, m)")
        return seed.copy()
    if robot.free_angles:
        found = solve_crane_ik(robot, position, matrix_to_rpy(rotation))
        return kernel_solution(robot, found[0].unknowns, found[0].rpy) if found else None
    seed = table.guess(position, rotation) if table is not None else None
    found = solve_ik(robot, position, rotation, initial_guess=seed, search_seeds=SEARCH_SEEDS)
    return found[0].unknowns.copy() if found else None


def _margins(limits: Limits, lim: np.ndarray, y: np.ndarray, terms: np.ndarray,
             condition: np.ndarray) -> dict[str, np.ndarray]:
    """Physical margins from the kernel's cable terms (n, 5, 6) (nan rows stay nan);
    ``lim``: cond.limits_vector of the limits."""
    out = {
        # (with one limit for all: that limit minus the largest tension, bit for bit)
        "tension": (cond.cable_limits(lim, y.shape[-2]) - np.maximum(terms[:, 0], terms[:, 1])).min(axis=1),
        "ground_clearance": terms[:, 3] - lim[1],
        "condition_number": np.asarray(condition, dtype=float),
    }
    if limits.min_tension is not None:
        out["min_tension"] = terms[:, 2].min(axis=1) - limits.min_tension
    if limits.min_rest_length is not None or limits.max_rest_length is not None:
        lo = -np.inf if limits.min_rest_length is None else limits.min_rest_length
        hi = np.inf if limits.max_rest_length is None else limits.max_rest_length
        out["rest_length"] = np.minimum(y[..., 2] - lo, hi - y[..., 2])
    return out


def _rotvec_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation vectors w (n, 3) with b = a exp([w]) (body frame)."""
    out = np.empty((len(a), 3))
    K.rotvec_between(np.ascontiguousarray(a), np.ascontiguousarray(b), out)
    return out


def _settings(conditions, step, angle_step):
    """(optional conditions, their margin codes, step [m], angle step [rad]), checked."""
    optional, codes = _builtin(conditions)
    return (optional, codes, _number(step, "step", "m", STEP_RANGE),
            _number(angle_step, "angle_step", "rad", ANGLE_STEP_RANGE))


def check_path(robot: Robot, request: PathRequest, table: SeedTable | None = None) -> PathResult:
    """Follow one IK branch along the path; see the module docstring.

    Raises :class:`PathError` for a malformed request (naming the field).
    """
    t0 = time.perf_counter()
    positions = _positions(request.positions)
    rotations = _rotations(request.orientations, len(positions))
    optional, codes, step, angle_step = _settings(request.conditions, request.step,
                                                  request.angle_step)
    seed = _start_seed(robot, request.start_solution, positions[0], rotations[0], table)
    model = with_limits(kernel_model(robot), robot, request.limits.max_tension, request.limits.min_tension)
    return _run(robot, model, positions, rotations, optional, codes, request.limits,
                cond.limits_vector(robot, request.limits), step, angle_step, seed,
                request.start_solution is not None, t0)


def _segments(positions, rotations, step: float, angle_step: float):
    """Per segment: length [m], rotation vector (body frame) and its angle [rad],
    nominal sub-steps; PathError beyond MAX_SUBSTEPS."""
    n = len(positions)
    lengths = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    turns = np.zeros((max(n - 1, 0), 3))
    if n > 1:
        turns = _rotvec_between(rotations[:-1], rotations[1:])
    angles = np.linalg.norm(turns, axis=1)
    substeps = np.maximum(1, np.ceil(np.maximum(lengths / step, angles / angle_step))).astype(np.int64)
    if substeps.sum() > MAX_SUBSTEPS:
        raise PathError(f"step: the path needs {int(substeps.sum())} sub-steps, expected at most {MAX_SUBSTEPS}: "
                        "a larger step or a shorter path")
    return lengths, turns, angles, substeps


def check_substeps(robot: Robot, request: PathRequest, table: SeedTable | None = None,
                   at_most: int = MAX_DRAWN) -> PathResult:
    """:func:`check_path` at the request's sub-step poses, its waypoints among
    them: the margins between waypoints, for a figure.  At most ``at_most`` poses
    (each segment's sub-steps thinned evenly beyond); its stats count this
    dense path's work."""
    positions = _positions(request.positions)
    rotations = _rotations(request.orientations, len(positions))
    _, _, step, angle_step = _settings(request.conditions, request.step, request.angle_step)
    if len(positions) > 1:
        from scipy.spatial.transform import Rotation

        _, turns, _, substeps = _segments(positions, rotations, step, angle_step)
        thin = max(1.0, substeps.sum() / max(at_most - 1, len(substeps)))
        dense_p, dense_r = [], []
        for k, count in enumerate(np.maximum(1, np.floor(substeps / thin)).astype(np.int64)):
            t = np.arange(count) / count
            dense_p.append(positions[k] + t[:, None] * (positions[k + 1] - positions[k]))
            dense_r.append(rotations[k] @ Rotation.from_rotvec(t[:, None] * turns[k]).as_matrix())
        positions = np.vstack(dense_p + [positions[-1:]])
        rotations = np.concatenate(dense_r + [rotations[-1:]])
    return check_path(robot, PathRequest(positions, rotations, request.conditions, request.limits, step, angle_step,
                                         request.start_solution), table)


def _run(robot: Robot, model: tuple, positions, rotations, optional, codes, limits: Limits, limits_vector, step,
         angle_step, seed, seed_is_given: bool, t0: float) -> PathResult:
    """check_path on validated arguments; ``seed``: the start of Newton at waypoint 0
    (None: no solution there), given by the caller when ``seed_is_given``."""
    n = len(positions)
    rotations = np.ascontiguousarray(rotations)
    lengths, turns, angles, substeps = _segments(positions, rotations, step, angle_step)
    h_min = np.minimum(1.0, 1.0 / np.maximum.reduce([lengths / PRECISION, angles / ANGLE_PRECISION,
                                                      np.ones_like(lengths)]))
    names = tuple(c.name for c in optional)

    n_c = robot.n_cables
    y = np.full((n, solution_rows(robot), 3), np.nan)  # a crane's orientation rows too, until the result
    reached = np.zeros(n, dtype=np.bool_)
    condition = np.full(n, np.nan)
    mask = np.zeros(n, dtype=np.int64)
    terms = np.full((n, 5, n_c), np.nan)
    event = np.zeros(7)
    event_y = np.full((y.shape[1], 3), np.nan)
    counters = np.zeros(2, dtype=np.int64)
    last = -1
    if seed is not None:
        given = seed.copy()
        last = K.follow(model, _rules(codes, limits_vector),
                        K.Route(positions, rotations, turns, substeps, h_min), seed,
                        K.Waypoints(y, reached, condition, mask, terms), event, event_y, counters, False)
        if seed_is_given and (
                last == -1 or np.max(np.abs(seed - given) / (np.abs(given) + 1.0)) > 1e-3):
            raise PathError("start_solution: it is not an IK solution of the first waypoint (Newton from it "
                            "converged elsewhere or not at all)")
    if last < 0:  # no regular solution at waypoint 0
        code = K.SINGULAR if last == -2 else K.NO_SOLUTION
        event[:] = (K.BRANCH_END, -1, 0.0, code, -1, 0.0, code)

    def label_name(code: int) -> str:
        return "singular" if code == K.SINGULAR else "no_solution" if code == K.NO_SOLUTION else names[code]

    def violation(k: int, t: float, label: str, solution) -> Violation:
        # A crane's platform stands as its solution's orientation row says.
        own = None if solution is None or not robot.free_angles else rotations_of(robot, solution[None], None)[0]
        solution = None if solution is None else solution[:n_c]
        if k < 0:
            return Violation(k, positions[0], rotations[0] if own is None else own, label, 0.0, solution)
        from scipy.spatial.transform import Rotation  # 0.18 s to import: not for the commands without paths

        p = positions[k] + t * (positions[k + 1] - positions[k])
        r = rotations[k] @ Rotation.from_rotvec(t * turns[k]).as_matrix() if own is None else own
        return Violation(k, p, r, label, float(lengths[:k].sum() + t * lengths[k]), solution)

    kind = int(event[0])
    first = None
    if kind != K.NO_EVENT:
        first = violation(int(event[1]), float(event[2]), label_name(int(event[3])),
                          event_y.copy() if last >= 0 else None)
    branch_end = None
    if event[4] > -2:
        k_end = int(event[4])
        branch_end = violation(k_end, float(event[5]), label_name(int(event[6])),
                               y[k_end].copy() if last >= 0 else None)
    margins = _margins(limits, limits_vector, y[:, :n_c], terms, condition)
    reachable = reached & (mask == 0)
    margins["distance_to_border"] = np.full(n, np.nan) if last < 0 else _distance(
        model, positions, rotations, turns, substeps, h_min, codes, limits_vector, y, reachable, event, lengths)
    if robot.free_angles:  # a crane: the waypoints' orientations are its solutions'
        rotations = rotations.copy()
        rotations[reached] = rotations_of(robot, y[reached], None)
    y = np.ascontiguousarray(y[:, :n_c])
    if "interference" in names:  # distance - clearance of the pair of cables nearest its clearance [m]
        margins["cable_clearance"] = np.full(n, np.nan)
        if reached.any():
            g = pose_geometry(robot, positions[reached], rotations[reached])
            margins["cable_clearance"][reached] = -worst_pairs(robot, y[reached], g.x_b, g.z_b, g.u, g.lever).margin
    if "stability" in names:  # the smallest eigenvalue of the scaled stiffness at fixed rest lengths [N/m]
        margins["smallest_stiffness"] = np.full(n, np.nan)
        if reached.any():
            g = pose_geometry(robot, positions[reached], rotations[reached])
            k = stiffness_of(robot, y[reached], g.x_b, g.z_b, g.u, g.lever)
            margins["smallest_stiffness"][reached] = -margins_of(robot, k) * robot.platform_weight / robot.platform_size

    labels = {}  # by mask
    violated, primary = [], []
    for m in range(n):
        if not reached[m]:
            violated.append(())
            primary.append(UNREACHED)
            continue
        key = int(mask[m])
        if key not in labels:
            labels[key] = tuple(names[b] for b in range(len(names)) if key >> b & 1)
        violated.append(labels[key])
        primary.append(labels[key][0] if labels[key] else "none")
    stats = {"waypoints": n, "substeps": int(counters[K.N_TRIED]), "newton_iterations": int(counters[K.N_ITERATIONS]),
             "arc_length": float(lengths.sum()), "seconds": time.perf_counter() - t0,
             "branch_end": branch_end.as_dict() if branch_end else None}
    return PathResult(robot, positions, rotations, reached, reachable, tuple(primary), tuple(violated), y, margins,
                      terms, first, branch_end, stats)


def _distance(model, positions, rotations, turns, substeps, h_min, codes, limits_vector, y, reachable, event,
              lengths) -> np.ndarray:
    """distance_to_border (n,) [m] (see the module docstring): the arc length to the
    next exit, ``event`` the following's first; after it, the path is followed
    again from each waypoint where it is back inside, to its next exit."""
    n = len(positions)
    distance = np.full(n, np.nan)
    arc = np.r_[0.0, np.cumsum(lengths)]
    rows, n_c = y.shape[1], model.winches.shape[0]
    scratch = K.Waypoints(np.empty((n, rows, 3)), np.zeros(n, dtype=np.bool_), np.empty(n),
                          np.zeros(n, dtype=np.int64), np.empty((n, 5, n_c)))
    rules = _rules(codes, limits_vector)
    event_y, counters = np.empty((rows, 3)), np.zeros(2, dtype=np.int64)
    start = 0
    while int(event[0]) != K.NO_EVENT:
        segment = start + int(event[1])  # the exit's segment; start - 1: at waypoint start itself
        if segment >= start:
            inside = np.arange(start, segment + 1)
            inside = inside[reachable[inside]]
            distance[inside] = arc[segment] + float(event[2]) * lengths[segment] - arc[inside]
        back = np.flatnonzero(reachable[segment + 1:])
        if not len(back):
            break
        start = segment + 1 + int(back[0])
        event = np.empty(7)
        K.follow(model, rules, K.Route(positions[start:], rotations[start:], turns[start:], substeps[start:],
                                       h_min[start:]), y[start].copy(),
                 K.Waypoints(*(a[:n - start] for a in scratch)), event, event_y, counters, True)
    return distance


class Follower:
    """Consecutive poses on one branch: what a controller streaming its setpoints
    asks (the node's ``~/query``).  Each :meth:`query` is :func:`check_path` over
    the step from the previous reached pose, from its solution; the first query,
    and the first after the branch was lost, start afresh (``solve_ik``'s first
    solution, seeded by ``table``).  Conditions, limits and steps are checked once,
    here; poses must come validated (finite, rotation matrices)."""

    def __init__(self, robot: Robot, conditions=(), limits: Limits = Limits(), step: float = STEP,
                 angle_step: float = ANGLE_STEP, table: SeedTable | None = None):
        self.robot, self.limits, self.table = robot, limits, table
        self.optional, self.codes, self.step, self.angle_step = _settings(conditions, step, angle_step)
        self.model = kernel_model(robot)
        self.limits_vector = cond.limits_vector(robot, limits)
        self._state: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self._state = None

    def query(self, position: np.ndarray, rotation: np.ndarray) -> tuple[PathResult, bool]:
        """(result over the step, continued): the queried pose is the result's last
        waypoint; ``continued`` false after a fresh start."""
        t0 = time.perf_counter()
        state = self._state
        if state is not None:
            positions, rotations, seed = np.array([state[0], position]), np.array([state[1], rotation]), state[2]
        else:
            positions, rotations = np.array([position], dtype=float), np.array([rotation], dtype=float)
            seed = _start_seed(self.robot, None, position, rotation, self.table)
        result = _run(self.robot, self.model, positions, rotations, self.optional, self.codes, self.limits,
                      self.limits_vector, self.step, self.angle_step, seed, state is not None, t0)
        last = len(positions) - 1
        self._state = None
        if result.reached[last]:  # (a crane's seed carries the orientation its solution stands at)
            y = kernel_solution(self.robot, result.y[last].copy(), matrix_to_rpy(result.rotations[last]))
            self._state = (positions[last], result.rotations[last], y)
        return result, state is not None


# -- path files -----------------------------------------------------------------------


def read_path_file(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Waypoints of a CSV file (columns x, y, z[, roll, pitch, yaw], a header row
    naming them optional) or a YAML file (``waypoints: [{position: [x, y, z],
    rpy: [r, p, y]}, ...]`` or a list of [x, y, z(, r, p, y)]); metres and radians.

    Returns (positions (n, 3), rpy (n, 3) or None).  Raises PathError naming the
    file, the line and the reason.
    """
    try:
        text = read_text(path, what="path file")
    except ConfigError as error:
        raise PathError(str(error)) from None
    name = str(path)
    if name.endswith((".yaml", ".yml")):
        return _yaml_path(text, name)
    rows = []
    reader = csv.reader(io.StringIO(text))
    line_no = 0
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as error:  # a field over csv's size limit, a NUL byte
            raise PathError(f"{name}, line {reader.line_num}: not a CSV row of numbers ({short(str(error))})") from None
        line_no = reader.line_num
        cells = [c.strip() for c in row if c.strip()]
        if not cells or cells[0].startswith("#"):
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not rows and all(c.lower() in ("x", "y", "z", "roll", "pitch", "yaw") for c in cells):
                continue  # header
            raise PathError(f"{name}, line {line_no}: expected numbers x, y, z[, roll, pitch, yaw] "
                            f"(m, rad), got {short(','.join(cells[:6]))}") from None
        if len(values) not in (3, 6):
            raise PathError(f"{name}, line {line_no}: got {len(values)} columns, expected 3 (x, y, z in m) "
                            "or 6 (and roll, pitch, yaw in rad)")
        if rows and len(values) != len(rows[0]):
            raise PathError(f"{name}, line {line_no}: got {len(values)} columns, the first row has "
                            f"{len(rows[0])}")
        rows.append(values)
        if len(rows) > MAX_WAYPOINTS:
            raise PathError(f"{name}, line {line_no}: more than {MAX_WAYPOINTS} waypoints")
    return _split(rows, name)


def _is_number(value) -> bool:
    """A number as robot files take one: an int or a float, or a string that is
    one float (YAML 1.1 reads ``1e3`` as text); never a bool (``true``)."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return False
        return True
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _yaml_path(text: str, name: str):
    """Waypoints of a YAML path file, read as strictly as a robot file: duplicate
    and unknown keys refused, numbers only as YAML numbers, every echo bounded."""
    try:
        data = parse_yaml(text, name, "path file")
        if isinstance(data, dict):
            check_keys(data, ("waypoints",), "", name, what="path file")
            if "waypoints" not in data:
                raise PathError(f"{name}: expected 'waypoints:' with a list of waypoints")
            data = data["waypoints"]
        if not isinstance(data, list):
            raise PathError(f"{name}: expected 'waypoints:' with a list of waypoints, got {short(data)}")
        if len(data) > MAX_WAYPOINTS:
            raise PathError(f"{name}: waypoints: got {len(data)}, expected at most {MAX_WAYPOINTS}")
        rows = []
        for k, item in enumerate(data):
            where = f"{name}: waypoints[{k}]"
            if isinstance(item, dict):
                check_keys(item, ("position", "rpy"), f"waypoints[{k}]", name, what="path file")
                if "position" not in item:
                    raise PathError(f"{where}: position is missing, expected [x, y, z] in m")
                parts = [(item["position"], 3, "position", "m")] + (
                    [(item["rpy"], 3, "rpy", "rad")] if "rpy" in item else [])
            else:
                parts = [(item, None, "", "m, rad")]
            values = []
            for part, size, key, unit in parts:
                label = f"{where}.{key}" if key else where
                if not isinstance(part, list) or (size is not None and len(part) != size) or (
                        size is None and len(part) not in (3, 6)):
                    expected = f"a list of {size}" if size else "[x, y, z] or [x, y, z, roll, pitch, yaw]"
                    raise PathError(f"{label}: got {short(part)}, expected {expected} numbers ({unit})")
                bad = [v for v in part if not _is_number(v)]
                if bad:
                    raise PathError(f"{label}: got {short(bad[0])}, expected a number ({unit}), not text or a bool")
                values += [float(v) for v in part]
            if rows and len(values) != len(rows[0]):
                raise PathError(f"{where}: every waypoint needs the same fields as the first")
            rows.append(values)
    except ConfigError as error:
        raise PathError(str(error)) from None
    return _split(rows, name)


def _split(rows, name):
    if not rows:
        raise PathError(f"{name}: no waypoints")
    array = np.array(rows, dtype=float)
    if not np.all(np.isfinite(array)):
        raise PathError(f"{name}: waypoints must be finite numbers")
    return array[:, :3], (array[:, 3:] if array.shape[1] == 6 else None)


__all__ = ["Follower", "PathError", "PathRequest", "PathResult", "Violation", "check_path", "read_path_file"]
