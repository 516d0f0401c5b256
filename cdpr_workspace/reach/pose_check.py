"""Reachability of one pose: is it in the workspace, and with which IK solution?

What a controller asks at tens of hertz.  The same outside conditions as the
cross-section (:mod:`.conditions`).  The answer is a function of the robot and
the request alone: without a seed, the first solution (as solve_ik); a caller
that follows a path passes its current solution as the seed, explicitly.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..kinematics.crane import solve_ik
from ..kinematics.ik import SINGULAR_CONDITION, IKSolution, pose_geometry, solution_flags
from ..kinematics.seeds import SEARCH_SEEDS, SeedTable, compiled_newton
from ..model import conditions as cond
from ..model.conditions import Limits, Solutions
from ..model.interference import BODY, worst_pairs
from ..model.pose import PoseError, as_position, as_rotation, rpy_to_matrix
from ..model.robot import PLATFORM_BODY, Robot
from ..model.stability import stability_margin


@dataclass(frozen=True)
class PoseCheck:
    """``reachable``; ``condition``: primary outside condition ("none" when
    reachable); ``violated``: every one that holds; ``solution``: the IK solution
    used, None when none was reached."""

    reachable: bool
    condition: str
    violated: tuple[str, ...]
    solution: IKSolution | None
    #: With the interference condition and a solution: where the cables come
    #: nearest to violating it, {"cables": [i, j] (numbered from 1), "distance": [m],
    #: "clearance": [m] (their radii plus the robot's clearance), "margin":
    #: distance - clearance [m], positive inside} for a pair of cables, or
    #: {"cables": [i], "obstacle": its name, ...} for cable i against an
    #: obstacle of the robot file (its distance negative when the cable goes
    #: through it), or {"cables": [i], "obstacle": "platform body", ...} for
    #: cable i leaving the platform's body, its "distance" then the departure
    #: (interference.body_departure, negative inwards); None otherwise.
    cable_clearance: dict | None = None
    #: With the stability condition and a solution: {"smallest_eigenvalue":
    #: of the scaled stiffness at fixed rest lengths [N/m], "margin": minus it
    #: over m g / l, positive when unstable} (docs/method.md, section 13).
    stability: dict | None = None

    @property
    def message(self) -> str:
        if self.reachable:
            return "reachable"
        words = []
        for name in self.violated:
            c = self.cable_clearance
            if name == "interference" and c is not None and c.get("obstacle") == PLATFORM_BODY:
                name += (f" (cable {c['cables'][0]} leaves the platform's body "
                         f"{'inwards' if c['distance'] < 0 else 'too close to its surface'}: its departure is "
                         f"{c['distance']:.4g} m, {c['clearance']:.4g} m needed)")
            elif name == "interference" and c is not None and "obstacle" in c:
                inside = " (through it)" if c["distance"] < 0 else ""
                name += (f" (cable {c['cables'][0]} is {c['distance']:.4g} m from obstacle {c['obstacle']!r}"
                         f"{inside}, {c['clearance']:.4g} m needed)")
            elif name == "interference" and c is not None:
                name += (f" (cables {c['cables'][0]} and {c['cables'][1]} are {c['distance']:.4g} m apart, "
                         f"{c['clearance']:.4g} m needed)")
            if name == "stability" and self.stability is not None:
                name += f" (smallest stiffness eigenvalue {self.stability['smallest_eigenvalue']:.4g} N/m)"
            words.append(name)
        return "out: " + ", ".join(words)


def cable_clearance(robot: Robot, position, rotation, solution: IKSolution) -> dict | None:
    """:attr:`PoseCheck.cable_clearance` of ``solution`` at the pose (None when
    the robot has no pair of cables to check)."""
    if solution.rpy is not None:  # a crane stands as its solution says
        rotation = rpy_to_matrix(solution.rpy)
    geometry = pose_geometry(robot, np.asarray(position, dtype=float)[None], rotation)
    worst = worst_pairs(robot, solution.unknowns[None], geometry.x_b, geometry.z_b, geometry.u, geometry.lever)
    if worst.pair[0, 0] < 0:
        return None
    i, j = (int(v) for v in worst.pair[0])
    margin = float(worst.margin[0])
    if worst.obstacle[0] == BODY:
        needed = float(robot.diameters[i] / 2.0 + robot.clearance)  # (Robot.body_table's: radius + clearance)
        return {"cables": [i + 1], "obstacle": PLATFORM_BODY, "distance": needed - margin, "clearance": needed,
                "margin": -margin}
    if worst.obstacle[0] >= 0:
        k = int(worst.obstacle[0])
        needed = float(robot.obstacle_rows[k * robot.n_cables + i, 8])
        return {"cables": [i + 1], "obstacle": robot.obstacles[k].name, "distance": needed - margin,
                "clearance": needed, "margin": -margin}
    pairs, clearances = robot.interference_pairs
    needed = float(clearances[int(np.flatnonzero((pairs[:, 0] == i) & (pairs[:, 1] == j))[0])])
    return {"cables": [i + 1, j + 1], "distance": needed - margin, "clearance": needed, "margin": -margin}


def check_pose(
    robot: Robot,
    position,
    orientation=None,
    conditions=(),
    limits: Limits = Limits(),
    seed: np.ndarray | None = None,
    table: SeedTable | None = None,
) -> PoseCheck:
    """Check one pose against the always-on and the named outside conditions.

    ``seed``: (6, 3) unknowns of a nearby solution (the caller's current state),
    tried first (not for a crane of 3 to 5 cables: ``orientation`` gives its
    imposed angles and the start of its free ones).  Else ``table``'s guess for this pose; else solve_ik's first
    solution.  Either way the answer depends on the arguments only.  Raises
    :class:`PoseError` for a malformed pose and :class:`conditions.ConditionError`
    for an unknown condition name.
    """
    chosen = cond.resolve(conditions)
    position = as_position(position)
    rotation = as_rotation(orientation)
    if robot.free_angles:  # a crane: its IK from the rigid statics, the free angles solved
        if seed is not None:
            raise PoseError(f"seed: a seed is not taken for a robot of {robot.n_cables} cables (its free angles "
                            "are solved from the rigid statics)")
        return _with_clearance(robot, position, rotation, chosen,
                               _check_solved(robot, position, rotation, chosen, limits, None))
    if seed is None and table is not None:
        seed = table.guess(position, rotation)
    found = None
    if seed is not None:
        found = _check_from_seed(robot, position, rotation, chosen, limits, seed)
    if found is None:
        found = _check_solved(robot, position, rotation, chosen, limits, seed)
        if robot.n_cables > 6 and not found.reachable and found.solution is not None and found.condition != "singular":
            # solve_ik's member is the distribution under the robot's own limits and without the
            # ground (docs/method.md, section 11): the compiled distribution, from it, takes the
            # request's limits and the ground; its answer counts when it finds a member in.
            again = _check_from_seed(robot, position, rotation, chosen, limits, found.solution.unknowns)
            if again is not None and again.reachable:
                found = again
    return _with_clearance(robot, position, rotation, chosen, found)


def _with_clearance(robot: Robot, position, rotation, chosen, found: PoseCheck) -> PoseCheck:
    """``found`` with its cable_clearance and stability when they are conditions."""
    names = {c.name for c in chosen}
    if found.solution is None or not names & {"interference", "stability"}:
        return found
    extra = {}
    if "interference" in names:
        extra["cable_clearance"] = cable_clearance(robot, position, rotation, found.solution)
    if "stability" in names:
        turned = rpy_to_matrix(found.solution.rpy) if found.solution.rpy is not None else rotation
        margin = stability_margin(robot, position, turned, found.solution.unknowns)
        extra["stability"] = {"smallest_eigenvalue": -margin * robot.platform_weight / robot.platform_size,
                              "margin": margin}
    return dataclasses.replace(found, **extra)


def _check_solved(robot: Robot, position, rotation, chosen, limits: Limits, seed) -> PoseCheck:
    """check_pose through solve_ik (from the seed, else its first solution) and
    the conditions' own functions: every request, custom conditions included."""
    solutions = solve_ik(robot, position, rotation, initial_guess=seed, search_seeds=SEARCH_SEEDS)
    if not solutions:
        return PoseCheck(False, "no_solution", ("no_solution",), None)
    solution = solutions[0]
    if "escaped" in solution.flags:  # beyond the escape bound: no solution of the workspace
        return PoseCheck(False, "no_solution", ("no_solution",), None)
    if not solution.condition_number < SINGULAR_CONDITION:
        return PoseCheck(False, "singular", ("singular",), solution)
    if solution.rpy is not None:  # a crane stands as its solution says
        rotation = rpy_to_matrix(solution.rpy)
    geometry = pose_geometry(robot, position[None], rotation)
    quantities = Solutions.of(robot, position[None], solution.unknowns[None], geometry)
    violated = tuple(
        c.name for c in chosen if not c.solver and bool(np.asarray(c.violated(robot, limits, quantities))[0])
    )
    if violated:
        return PoseCheck(False, violated[0], violated, solution)
    return PoseCheck(True, "none", (), solution)


def _check_from_seed(robot: Robot, position, rotation, chosen, limits: Limits, seed) -> PoseCheck | None:
    """The same answer as :func:`_check_solved` in one compiled call
    (seeds.compiled_newton: Newton from the seed with solve_ik's budget,
    the built-in conditions' margins), about 20 us instead of 260; None when it
    cannot decide (a custom condition, a malformed seed, or Newton from the seed
    reaching no solution within the escape bound: solve_ik then decides)."""
    names = [c.name for c in chosen if not c.solver]
    if any(n not in cond.MARGIN_CODES for n in names):
        return None
    y = np.array(seed, dtype=float)
    if y.shape != (robot.n_cables, 3):
        return None
    codes = np.array([cond.MARGIN_CODES[n] for n in names], dtype=np.int64)
    reached, condition, bits, terms, iterations = compiled_newton(robot, position, rotation, y, codes,
                                                                   cond.limits_vector(robot, limits))
    if not reached:
        return None
    # Rows of fresh arrays (terms is this call's own): no copies needed.
    q = {"tension_at_winch": terms[0], "tension_at_platform": terms[1], "lowest_point_z": terms[3]}
    fx, fz, rest_length = y.T.copy()
    solution = IKSolution(fx=fx, fz=fz, rest_length=rest_length, residual=float(terms[4, 0]),
                          condition_number=condition, iterations=iterations,
                          flags=tuple(solution_flags(robot, q, condition)), **q)
    if not condition < SINGULAR_CONDITION:
        return PoseCheck(False, "singular", ("singular",), solution)
    violated = tuple(n for k, n in enumerate(names) if bits >> k & 1)
    if violated:
        return PoseCheck(False, violated[0], violated, solution)
    return PoseCheck(True, "none", (), solution)


__all__ = ["PoseCheck", "PoseError", "check_pose"]
