"""Every compiled path a serving node takes, run once before it serves.

A node loads numba (FK needs it), so its kernels are numba's dispatchers, and
a dispatcher compiles a signature the first time it meets it unless numba's
on-disk cache has it.  :func:`warm_up` runs one small instance of each request
the node answers — IK (first and every solution), a pose check with and
without a seed, a path with its sub-steps and fold detection, the streaming
follower, FK, cross-sections with polygons on one and on two threads, an atlas
level's seed scan — so that each signature is compiled or loaded from the
cache *then*, not inside a controller's first call.  ``make setup`` runs it
(``python -m cdpr_workspace.warmup``) to fill numba's cache; the node runs it
at start-up and logs whether anything had to be compiled.  Pure core: no ROS.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .compiled import jit
from .model.robot import Robot


@dataclass(frozen=True)
class WarmUp:
    seconds: float
    #: Kernel signatures numba compiled (its cache did not have them) and loaded from its cache.
    compiled: int
    loaded: int
    steps: tuple[tuple[str, float], ...]

    def summary(self) -> str:
        text = f"kernels ready in {self.seconds:.1f} s"
        if self.compiled:
            slowest = ", ".join(f"{name} {s:.1f} s" for name, s in sorted(self.steps, key=lambda p: -p[1])[:3])
            text += (f": numba compiled {self.compiled} kernel signatures its on-disk cache did not have "
                     f"({slowest}); `make setup` fills the cache ahead")
        return text


def _counts() -> tuple[int, int]:
    """(cache misses, cache hits) of every kernel's dispatcher so far."""
    misses = hits = 0
    for k in jit._kernels:
        stats = getattr(k.dispatcher, "stats", None)
        if stats is not None:
            misses += sum(stats.cache_misses.values())
            hits += sum(stats.cache_hits.values())
    return misses, hits


def warm_up(robot: Robot, seeds=None, conditions=("tension", "ground"), threads: tuple[int, ...] = (1, 2)) -> WarmUp:
    """Run each of the node's compiled paths once on ``robot`` (module docstring)."""
    from .atlas.levels import AtlasRequest, scan_seeds
    from .compiled import threads as thread_pool
    from .kinematics.fk import solve_fk
    from .kinematics.crane import solve_ik
    from .kinematics.seeds import SeedTable
    from .model.pose import rpy_to_matrix
    from .reach.path import Follower, PathRequest, check_path
    from .reach.pose_check import check_pose
    from .section.border import SectionRequest, cross_section

    jit.materialize()
    # Pose and path checks with interference too, whatever the node's defaults:
    # its margin's batch kernel serves those that ask for it.  (Not the
    # sections: the start pose may be out by interference, as on CoGiRo-size-8.)
    checks = tuple(dict.fromkeys([*conditions, "interference"]))
    seeds = seeds if seeds is not None else SeedTable(robot)
    t0 = time.perf_counter()
    before = _counts()
    steps = []
    z = robot.section_altitude
    x, y = robot.start_xy
    level = rpy_to_matrix(robot.section_rpy)  # the robot file's (a crane's imposed yaw)
    start = np.array([x, y, z])

    def step(name, function):
        s0 = time.perf_counter()
        function()
        steps.append((name, time.perf_counter() - s0))

    solutions = []
    step("solve_ik", lambda: solutions.extend(solve_ik(robot, start, level)))
    crane = bool(robot.free_angles)  # (its IK takes no seed; its multi-start search runs the IK's kernel)
    if not crane:
        step("solve_ik all", lambda: solve_ik(robot, start, rpy_to_matrix((0.0, 0.0, 0.1)), all_solutions=True))
    step("check_pose", lambda: check_pose(robot, start, level, checks, table=seeds))
    if solutions and not crane:
        step("check_pose seeded", lambda: check_pose(robot, start + 0.01, level, checks,
                                                     seed=solutions[0].unknowns, table=seeds))
    if solutions:
        rest = solutions[0].rest_length
        step("solve_fk", lambda: solve_fk(robot, rest, start + 0.005, level))
    path = np.array([start, start + [0.5, 0.0, 0.0], start + [1.0, 0.3, 0.0]])
    step("check_path", lambda: check_path(robot, PathRequest(positions=path, orientations=level,
                                                             conditions=checks), table=seeds))
    follower = Follower(robot, checks, table=seeds)
    step("stream", lambda: [follower.query(p, level) for p in (start, start + 0.02)])
    for n in threads:
        if thread_pool.check(n) is None:
            step(f"section on {n} thread(s)", lambda n=n: cross_section(robot, SectionRequest(
                altitude=z, start=(x, y), rotation=level, alpha=0.25, conditions=conditions, threads=n)))
    step("atlas scan", lambda: scan_seeds(robot, AtlasRequest(z, z, 1.0, alpha=0.25, conditions=conditions),
                                          z, level))
    after = _counts()
    return WarmUp(time.perf_counter() - t0, after[0] - before[0], after[1] - before[1], tuple(steps))


#: The built-in robots whose compiled paths ``make setup`` fills numba's cache
#: with: six cables, a redundant robot (the tension distribution's kernels) and
#: a crane (its free angles'); any other robot of the same kind uses the same.
BUILT_IN = ("marionet_crane.yaml", "cogiro_8.yaml", "marionet_crane_4.yaml")


def main() -> None:
    """``python -m cdpr_workspace.warmup [ROBOT_FILE]``: fill numba's cache
    (for the built-in robots of each kind without an argument)."""
    import sys

    from .model.robot import load_robot, share_file

    files = sys.argv[1:] or [share_file("config", name) for name in BUILT_IN]
    for file in files:
        robot = load_robot(file)
        done = warm_up(robot)
        print(f"cdpr_workspace.warmup: every compiled path of a node serving {robot.name} run in "
              f"{done.seconds:.1f} s ({done.compiled} compiled, {done.loaded} from the cache); numba's cache holds "
              "them now")


if __name__ == "__main__":
    main()
