"""The ground border of a redundant robot's section against an independent search.

A redundant robot's pose is in when some member of its tension distribution
meets every condition (docs/method.md, section 11), but the distribution
maximises the tension margins only: the ground condition is evaluated at that
member alone.  For each border pose of a section that is out for `ground`, the
script searches the family from the section's member with scipy's SLSQP over
the 3n unknowns, the 2n + 6 equations as equality constraints (ik.residual and
ik.jacobian, numpy), maximising the smallest margin (tensions within [floor,
t_max] over t_max, lowest points above the ground in metres).  A positive
optimum is a member the section missed: a false `ground`.
Run: .venv/bin/python scripts/ground_vs_search.py [ROBOT_FILE] [ALPHA] [Z]
(default: config/cogiro_8.yaml, 0.1 m, the file's cross_section altitude).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdpr_workspace.kinematics import ik  # noqa: E402
from cdpr_workspace.model.cable import closure, lowest_point, min_tension  # noqa: E402
from cdpr_workspace.model.robot import load_robot  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402


def margins(robot, geometry, y, ground: bool) -> np.ndarray:
    """The normalised margins of solution ``y`` (n, 3), positive inside: the
    smallest tension above the floor and both end tensions below t_max (each
    over t_max), and with ``ground`` each lowest point's altitude above the
    ground [m]."""
    t_max, floor = ik.distribution_limits(robot)
    fx, fz, l0 = y[:, 0], y[:, 1], y[:, 2]
    w, ea = robot.cable_weights, robot.stiffnesses
    ends = np.r_[np.hypot(fx, fz), np.hypot(fx, fz - w * l0)]
    out = [(min_tension(fx, fz, l0, w) - floor) / t_max, 1.0 - ends / np.r_[t_max, t_max]]
    if ground:
        low = lowest_point(fx, fz, l0, w, ea, closure(fx, fz, l0, w, ea).z) + robot.winches[:, 2]
        out.append(low - robot.ground_altitude)
    return np.concatenate(out)


def best_member(robot, position, y0, ground: bool = True, iterations: int = 200):
    """(t, y): the largest smallest margin SLSQP reaches over the family at
    ``position`` from the member ``y0`` (n, 3), and its member; t > 0 is a
    member that meets every margin."""
    n = robot.n_cables
    geometry = ik.pose_geometry(robot, np.asarray(position, dtype=float)[None])
    scale = np.tile([robot.platform_weight, robot.platform_weight, 1.0], n)

    def unknowns(v):
        return (v[:-1] * scale).reshape(n, 3)

    def equations(v):
        c, eq = ik.residual(robot, geometry, unknowns(v)[None])
        return np.r_[c[0].ravel(), eq[0] / robot.platform_weight]

    def equations_jacobian(v):
        jac = ik.jacobian(robot, geometry, unknowns(v)[None])[0] * scale
        jac[2 * n:] /= robot.platform_weight
        return np.c_[jac, np.zeros(2 * n + 6)]

    def slack(v):
        y = unknowns(v)
        return margins(robot, geometry, y, ground) - v[-1]

    v0 = np.r_[np.asarray(y0, dtype=float).ravel() / scale, 0.0]
    v0[-1] = margins(robot, geometry, unknowns(v0), ground).min()
    lower = np.tile([1e-9, -np.inf, 1e-9], n)
    bounds = [(lo, None) for lo in lower] + [(None, None)]
    result = minimize(lambda v: -v[-1], v0, jac=lambda v: np.r_[np.zeros(3 * n), -1.0], method="SLSQP",
                      bounds=bounds, constraints=[{"type": "eq", "fun": equations, "jac": equations_jacobian},
                                                  {"type": "ineq", "fun": slack}],
                      options={"maxiter": iterations, "ftol": 1e-12})
    y = unknowns(result.x)
    c, eq = ik.residual(robot, geometry, y[None])
    if np.abs(c).max() > 1e-7 or np.abs(eq).max() > 1e-6 * robot.platform_weight:
        return -np.inf, y  # (not on the equations: no member found)
    return float(margins(robot, geometry, y, ground).min()), y


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "config" / "cogiro_8.yaml"
    robot = load_robot(path)
    alpha = float(sys.argv[2]) if len(sys.argv) > 2 else 0.1
    z = float(sys.argv[3]) if len(sys.argv) > 3 else robot.section_altitude
    section = cross_section(robot, SectionRequest(altitude=z, alpha=alpha, start=robot.start_xy,
                                                  conditions=("tension", "ground")))
    ground = [k for k in range(section.x.size) if not section.inside[k] and section.condition[k] == "ground"]
    t0 = time.perf_counter()
    found = []
    for k in ground:
        position = (float(section.x[k]), float(section.y[k]), z)
        t, _ = best_member(robot, position, section.solutions[k])
        if t > 0:
            found.append((position, t))
    print(f"{robot.name}, z = {z:g} m, alpha {alpha * 100:g} cm, tension+ground: {section.x.size} border poses, "
          f"{len(ground)} out for ground; SLSQP finds a member at {len(found)} ({time.perf_counter() - t0:.1f} s)")
    if found:
        print(f"  their smallest margins: {min(t for _, t in found):.3g} to {max(t for _, t in found):.3g}")
    for position, t in found[:10]:
        print(f"    ({position[0]:.2f}, {position[1]:.2f}) m: {t:.3g}")


if __name__ == "__main__":
    main()
