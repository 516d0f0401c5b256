"""The stability condition's cost (docs/method.md, section 13): its margin per
pose, compiled (stability.margin_scalar, what the propagation, paths and the
stream call at each solved pose) and in numpy (stiffness_of and margins_of over
a batch, what check_pose calls); and case 3 (MARIONET-CRANE, z = 2 m, tension
and ground) at 2 and 1 cm, and a 5 m path with 1 cm sub-steps, each with and
without stability, polygons off, one thread, best of 3 after a warm-up.

Run: .venv/bin/python bench/bench_stability.py
"""

from __future__ import annotations

import numpy as np
from bench_ik import machine
from bench_interference import _best

from cdpr_workspace import load_robot, solve_ik
from cdpr_workspace.kinematics.ik import pose_geometry
from cdpr_workspace.kinematics.ik_kernel import pose_geometry_scalar
from cdpr_workspace.model.stability import margin_scalar, margins_of, stiffness_of
from cdpr_workspace.reach.path import PathRequest, check_path
from cdpr_workspace.section.border import SectionRequest, cross_section


def _per_pose(robot, position) -> tuple[float, float]:
    """Microseconds per pose: the compiled margin (one pose, 2000 calls) and
    the numpy one (a batch of 2000 copies)."""
    y = np.ascontiguousarray(solve_ik(robot, position)[0].unknowns)
    n = robot.n_cables
    x_b, z_b, m_fx, m_fz = np.empty(n), np.empty(n), np.empty((6, n)), np.empty((6, n))
    pose_geometry_scalar(*position, np.ascontiguousarray(robot.attachments), np.ascontiguousarray(robot.winches),
                         1e-9, x_b, z_b, m_fx, m_fz)
    w, ea, scratch = robot.cable_weights, robot.stiffnesses, np.empty((6, 6))
    weight, size = robot.platform_weight, robot.platform_size

    def compiled():
        for _ in range(2000):
            margin_scalar(y, w, ea, x_b, z_b, m_fx, m_fz, weight, size, scratch)

    g = pose_geometry(robot, np.repeat(np.asarray(position, dtype=float)[None], 2000, axis=0))
    ys = np.repeat(y[None], 2000, axis=0)
    one, _ = _best(compiled)
    batch, _ = _best(lambda: margins_of(robot, stiffness_of(robot, ys, g.x_b, g.z_b, g.u, g.lever)))
    return one / 2000 * 1e6, batch / 2000 * 1e6


def main() -> None:
    print(f"machine: {machine()}")
    robot = load_robot()
    compiled, batch = _per_pose(robot, (3.0, 8.0, 2.0))
    print(f"{robot.name}: margin of one pose {compiled:.1f} us compiled (one call from Python), "
          f"{batch:.1f} us in numpy (a batch of 2000)")
    print(f"{'case':>18} {'without_s':>9} {'with_s':>8} {'ratio':>6} {'solved':>7} {'out_stab':>8}")
    for alpha in (0.02, 0.01):
        times = []
        for extra in ((), ("stability",)):
            request = SectionRequest(altitude=2.0, alpha=alpha, start=robot.start_xy,
                                     conditions=("tension", "ground") + extra, polygon_tolerance=None, threads=1)
            seconds, section = _best(lambda request=request: cross_section(robot, request))
            times.append(seconds)
        out = int(np.sum(section.condition == "stability"))
        print(f"{f'section {alpha * 100:g} cm':>18} {times[0]:>9.3f} {times[1]:>8.3f} {times[1] / times[0]:>6.2f} "
              f"{section.stats['poses_solved']:>7} {out:>8}")
    positions = np.array([[3.0, 6.0, 2.0], [3.0, 8.0, 2.5], [2.0, 10.0, 2.0]])  # 5.1 m
    times = []
    for extra in ((), ("stability",)):
        request = PathRequest(positions=positions, conditions=("tension", "ground") + extra, step=0.01)
        seconds, result = _best(lambda request=request: check_path(robot, request))
        times.append(seconds)
    print(f"{'path 1 cm steps':>18} {times[0]:>9.3f} {times[1]:>8.3f} {times[1] / times[0]:>6.2f} "
          f"{result.stats['substeps']:>7} {'-':>8}")


if __name__ == "__main__":
    main()
