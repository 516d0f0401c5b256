"""Case 1 (singularity only, z = 2 m, from (3, 8)): where a slack sheet of
solutions overlaps the taut one, the border must not depend on which seed was
handed on (docs/method.md, section 5).  Checked against an independent march:
a flood fill of the whole 5 cm grid with numpy's batched Newton, every pose
tried from the solution of each of its solved neighbours."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from cdpr_workspace.kinematics import ik
from cdpr_workspace.section.border import SectionRequest, cross_section

Z = 2.0
TAUT = ((1.6, 9.04), (1.2, 9.6), (2.4, 8.6), (3.54, 7.2))


def _section(robot, alpha):
    return cross_section(robot, SectionRequest(altitude=Z, alpha=alpha, start=(3.0, 8.0), threads=1))


def _inside(section):
    return [Polygon(c.vertices) for c in section.polygons.chains if c.closed and c.signed_area > 0]


def _flood(robot, alpha):
    """In cells {(i, j): solution} of the grid (3 + i alpha, 8 + j alpha),
    grown from the start: a cell is in when Newton (25 iterations, halvings)
    from some in neighbour's solution, directly or in 8 sub-steps from its
    pose, reaches a regular solution within the escape bound."""
    (start,) = ik.solve_ik(robot, (3.0, 8.0, Z))[:1]
    found = {(0, 0): start.unknowns}
    tried = set(found)
    frontier = [(0, 0)]
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
    while frontier:
        candidates = {(i + a, j + b) for i, j in frontier for a, b in steps} - tried
        tried |= candidates
        frontier = []
        for cell in sorted(candidates):
            seeds = [found[(cell[0] + a, cell[1] + b)] for a, b in steps if (cell[0] + a, cell[1] + b) in found]
            position = np.array([[3.0 + cell[0] * alpha, 8.0 + cell[1] * alpha, Z]] * len(seeds))
            geometry = ik.pose_geometry(robot, position)
            result = ik.newton(robot, geometry, np.array(seeds), max_iterations=25, backtracks=ik.FAR_BACKTRACKS)
            good = (result.converged & (result.condition < ik.SINGULAR_CONDITION)
                    & ~(ik.escape_margin(robot, geometry, result.y) > 0.0))
            if not good.any():  # continuation in 8 sub-steps from each neighbour's pose
                y = np.array(seeds)
                origins = np.array([[3.0 + (cell[0] + a) * alpha, 8.0 + (cell[1] + b) * alpha, Z]
                                    for a, b in steps if (cell[0] + a, cell[1] + b) in found])
                alive = np.ones(len(seeds), dtype=bool)
                for t in np.arange(1, 9) / 8:
                    geometry = ik.pose_geometry(robot, origins + t * (position - origins))
                    result = ik.newton(robot, geometry, y, max_iterations=25, backtracks=ik.FAR_BACKTRACKS)
                    alive &= result.converged & (result.condition < ik.SINGULAR_CONDITION)
                    y = np.where(alive[:, None, None], result.y, y)
                good = alive & ~(ik.escape_margin(robot, geometry, y) > 0.0)
                result = ik.NewtonResult(y, good, result.iterations, result.residual, result.condition,
                                         result.determinant_sign)
            if good.any():
                found[cell] = result.y[int(np.flatnonzero(good)[0])]
                frontier.append(cell)
    return found


def test_case_1_keeps_the_taut_poses_inside_at_every_alpha(robot):
    areas = {}
    for alpha in (0.05, 0.02, 0.01):
        section = _section(robot, alpha)
        shapes = _inside(section)
        assert all(any(s.contains(Point(p)) for s in shapes) for p in TAUT), alpha
        areas[alpha] = section.polygons.area
    assert areas[0.02] == pytest.approx(13.21, rel=0.02)
    assert max(areas.values()) / min(areas.values()) < 1.02


def test_case_1_agrees_with_an_independent_flood_fill(robot):
    alpha = 0.02  # where the slot of the seed-history propagation was widest
    section = _section(robot, alpha)
    shapes = _inside(section)
    border = [s.exterior for s in _inside(section)] + [Polygon(c.vertices).exterior for c in section.polygons.chains]
    found = _flood(robot, alpha)
    agree = total = 0
    for i in range(int(-4.0 / alpha), int(1.5 / alpha)):
        for j in range(int(-4.5 / alpha), int(4.5 / alpha)):
            point = Point(3.0 + i * alpha, 8.0 + j * alpha)
            if min(b.distance(point) for b in border) <= 2 * alpha:
                continue
            total += 1
            agree += ((i, j) in found) == any(s.contains(point) for s in shapes)
    # 120066 of 120084 measured; the seed-history propagation had 117682 and
    # an area of 12.68 m^2 against the fill's 13.22 m^2.
    assert total > 100000 and agree / total >= 0.999, (agree, total)
    assert section.polygons.area == pytest.approx(len(found) * alpha**2, rel=0.01)
