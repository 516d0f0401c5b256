"""The rigid, weightless workspace as a linear program, and the grid points of a
section's polygons away from its border: the independent evidence the
redundant robots' sections are checked against (docs/method.md, section 11:
Gouttefarde et al.'s tension distribution problem)."""

from __future__ import annotations

import numpy as np
import shapely
from scipy.optimize import linprog


def rigid_feasible(robot, position, bounds) -> bool:
    """Some tensions tau_i within ``bounds`` [(low, high)] * n [N] of straight,
    massless cables hold the platform at ``position`` [m], identity
    orientation (scipy's HiGHS, feasibility)."""
    b = np.asarray(position, dtype=float) + robot.attachments
    u = robot.winches - b
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    wrench = np.vstack([u.T, np.cross(robot.attachments, u).T])
    weight = np.array([0.0, 0.0, robot.platform_weight, 0.0, 0.0, 0.0])
    lp = linprog(np.zeros(robot.n_cables), A_eq=wrench, b_eq=weight, bounds=list(bounds), method="highs")
    return lp.status == 0


def far_grid_points(section, xs, ys, distance):
    """(x, y, inside) of the grid points xs x ys [m] farther than ``distance``
    [m] from the section's closed chains, inside meaning within them (holes
    subtracted)."""
    chains = [c for c in section.polygons.chains if c.closed and len(c.vertices) >= 3]
    assert chains, "the section has no closed chain"
    shapes = [(shapely.Polygon(c.vertices), 1 if c.signed_area > 0 else -1) for c in chains]
    outline = shapely.MultiLineString([np.vstack([c.vertices, c.vertices[:1]]) for c in chains])
    for x in xs:
        for y in ys:
            point = shapely.Point(x, y)
            if outline.distance(point) <= distance:
                continue
            yield x, y, sum(s for p, s in shapes if p.contains(point)) > 0
