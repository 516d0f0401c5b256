"""Certified cells of a redundant robot (n > 6 cables, certify/krawczyk.py): the
parametric Krawczyk test on the square system of the 2n + 6 equations and n - 6
rows fixing the member of the tension distribution over the cell.  Checked
against independent evidence: the slice's solution at sampled poses (MINPACK on
the numpy residual, the slice from scipy's null_space), and, in the weightless
limit, the rigid workspace's linear program (scipy's linprog) at poses drawn in
certified in cells.  No cell of a redundant robot is certified out, and the
steps it calls one branch are followed through the family apart."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space
from scipy.optimize import root

from cdpr_workspace import solve_ik
from cdpr_workspace.certify.bounds import IN, OUT, classify
from cdpr_workspace.certify.cells import certify_section_cells
from cdpr_workspace.certify.krawczyk import certify_cell
from cdpr_workspace.kinematics import ik
from cdpr_workspace.model.conditions import MARGIN_CODES, Limits, limits_vector
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.members import scaled_system as _scaled
from test.support.wrench_lp import rigid_feasible
from test.support.robots import cogiro_with

Z = 2.5
T_MAX = 2000.0  # N: about twice the platform's weight, so that the tension limit binds inside the frame


@pytest.fixture(scope="module")
def cogiro():
    return cogiro_with()


@pytest.mark.parametrize("centre, half_width", [((7.5, 5.5), 0.02), ((3.0, 2.5), 0.01)])
def test_a_certified_cell_encloses_its_slices_solution_at_sampled_poses(cogiro, centre, half_width):
    p0 = np.array([*centre, Z])
    (solution,) = solve_ik(cogiro, p0)
    c = certify_cell(cogiro, p0, np.eye(3), solution.unknowns, half_width)
    assert c.certified and np.all(c.enclosure < c.radius)
    s = ik.Scales.of(cogiro)
    col = np.tile([s.force, s.force, s.length], cogiro.n_cables)
    basis = null_space(_scaled(cogiro, p0, c.u0, col)[1])  # the slice's directions, computed apart
    assert basis.shape == (24, 2) and np.abs(basis.T @ c.tangent).max() < 1e-10  # the tangent runs in the slice
    rng = np.random.default_rng(5)
    offsets = np.r_[rng.uniform(-half_width, half_width, (12, 2)), half_width * np.array([[1, 1], [-1, 1], [1, -1]])]
    worst = 0.0
    for xi in offsets:
        p = p0 + np.r_[xi, 0.0]
        guess = c.u0 + c.tangent @ xi

        def slice_equations(u):
            return np.r_[_scaled(cogiro, p, u, col)[0], basis.T @ (u - guess)]

        found = root(slice_equations, guess, method="hybr", options={"xtol": 1e-14})
        assert np.abs(slice_equations(found.x)).max() < 1e-11
        worst = max(worst, float(np.max(np.abs(found.x - guess) / c.enclosure)))
        y = (found.x * col).reshape(-1, 3)
        assert np.all(y >= c.box[0]) and np.all(y <= c.box[1])
    assert 1e-3 < worst <= 1.0  # inside the enclosure, which is not vacuous


def test_in_cells_of_the_weightless_limit_lie_in_the_linear_programs_workspace():
    """Cables 10^4 times lighter, tensions up to T_MAX: a 1.25 m grid of cells
    (half-width 2 cm) over the frame; every pose drawn in a certified in cell is
    wrench-feasible for straight cables (tensions within T_MAX up to the
    catenary's 1e-3), and some cells are not in (the limit binds)."""
    robot = cogiro_with(linear_density=0.079e-4, max_tension=T_MAX)
    limits = limits_vector(robot, Limits())
    z_b = Z + robot.attachments[:, 2] - robot.winches[:, 2]
    rng = np.random.default_rng(13)
    statuses = []
    for x in np.arange(0.75, 15.0, 1.25):
        for y in np.arange(0.75, 11.0, 1.25):
            solutions = solve_ik(robot, (x, y, Z))
            if not solutions:
                statuses.append("no solution")
                continue
            c = certify_cell(robot, (x, y, Z), np.eye(3), solutions[0].unknowns, 0.02)
            status = classify(robot, (MARGIN_CODES["tension"],), False, limits, c, z_b, np.eye(3))[0] \
                if c.certified else "failed"
            statuses.append(status)
            assert status != OUT
            if status == IN:
                for xi in rng.uniform(-0.02, 0.02, (3, 2)):
                    bounds = [(0.0, T_MAX * (1 + 1e-3))] * robot.n_cables
                    assert rigid_feasible(robot, (x + xi[0], y + xi[1], Z), bounds), (x, y, xi)
    assert statuses.count(IN) >= 30 and len(statuses) - statuses.count(IN) >= 10, statuses


def test_an_8_cable_sections_cells_are_in_or_undecided_and_joined_through_the_family(cogiro):
    """A coarse section of a 3 m square about the frame's middle (50 cm, cells
    of 12.5 cm): cells certified in (12.25 m^2 measured), none out (a member
    violating a limit does not make a pose out), most steps one branch (274 of
    364 measured) and anchors.  Each certified step is then checked apart at
    its side's middle: the left cell's member there (MINPACK on its slice)
    solves the right cell's slice of that offset, and following that offset
    down to 0 in ten MINPACK solves stays inside the right cell's box and ends
    at its own member: the two are joined through the family."""
    from cdpr_workspace.certify.cells import continuous

    section = cross_section(cogiro, SectionRequest(altitude=Z, alpha=0.5, start=(7.5, 5.5), conditions=("tension",),
                                                   region=(6.0, 9.0, 4.0, 7.0)))
    cells = certify_section_cells(cogiro, section, depth=1)
    s = cells.summary
    assert s.certified_area > 5.0 and s.cells_out == 0 and s.certified_out_area == 0.0
    assert {leaf.status for leaf in cells.leaves} <= {IN, "undecided"}
    assert s.steps_certified > 0.5 * s.steps and s.anchors > 10 and s.anchored_area > 5.0
    sc = ik.Scales.of(cogiro)
    col = np.tile([sc.force, sc.force, sc.length], cogiro.n_cables)
    leaves = [leaf for leaf in cells.leaves if leaf.status == IN]
    checked = 0
    for a in leaves:
        for b in leaves:
            c, d = a.certificate, b.certificate
            if checked >= 4 or not (abs(a.x + a.half_width - (b.x - b.half_width)) < 1e-12 and a.y == b.y):
                continue
            ends = [(a.x + a.half_width, a.y - a.half_width), (a.x + a.half_width, a.y + a.half_width)]
            if not continuous(c, d, ends):
                continue
            q = np.array([a.x + a.half_width, a.y])
            assert c.slice_basis is not None and d.slice_basis is not None and d.offset_radius > 0.0

            def solve(cert, offset, start):
                pred = cert.u0 + cert.tangent @ (q - np.array(cert.centre))
                basis = cert.slice_basis
                found = root(lambda u: np.r_[_scaled(cogiro, [*q, Z], u, col)[0], basis.T @ (u - pred) - offset],
                             start, method="hybr", options={"xtol": 1e-14})
                assert np.abs(_scaled(cogiro, [*q, Z], found.x, col)[0]).max() < 1e-11
                return found.x, pred

            u_c, _ = solve(c, np.zeros(2), c.u0 + c.tangent @ (q - np.array(c.centre)))
            pred_d = d.u0 + d.tangent @ (q - np.array(d.centre))
            t = d.slice_basis.T @ (u_c - pred_d)
            assert np.all(np.abs(t) < d.offset_radius)
            u = u_c
            for fraction in np.linspace(1.0, 0.0, 11):
                u, _ = solve(d, fraction * t, u)
                assert np.all(np.abs(u - pred_d) < d.unique_radius * 2.0)  # inside the patch's box
            u_d, _ = solve(d, np.zeros(2), pred_d)
            assert np.abs(u - u_d).max() < 1e-9
            checked += 1
    assert checked == 4
