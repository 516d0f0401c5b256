"""Certificates of a redundant robot (n > 6 cables, certify/poses.py): the
2n + 6 equations made square by n - 6 rows fixing the tension distribution.
Each claim is checked against an independent solve: from a reported solution
moved off the family, a numpy Newton on the same slice (scipy's null space of
the scaled Jacobian) finds the true solution, and it lies within the
certificate's r0.  A crane's cells are refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space

from cdpr_workspace.certify.poses import certify
from cdpr_workspace.errors import InputError
from cdpr_workspace.kinematics import ik
from cdpr_workspace.model.robot import load_robot, share_file
from cdpr_workspace.report.pipeline import run_section
from cdpr_workspace.section.border import SectionRequest

Z = 2.5
REQUEST = SectionRequest(altitude=Z, alpha=0.2, start=(7.5, 5.5), conditions=("tension",))


@pytest.fixture(scope="module")
def cogiro():
    return load_robot(share_file("config", "cogiro_8.yaml"))


@pytest.fixture(scope="module")
def certified(cogiro):
    return run_section(cogiro, REQUEST, certify=True, vertices=False)


def _scaled(robot, position, y):
    """(G(u), J(u)) of the 2n + 6 equations in scaled unknowns, numpy."""
    s = ik.Scales.of(robot)
    geometry = ik.pose_geometry(robot, [position], np.eye(3))
    closure, eq = ik.residual(robot, geometry, y[None])
    jac = ik.jacobian(robot, geometry, y[None])[0]
    n = robot.n_cables
    rows = np.r_[np.full(2 * n, s.length), np.full(3, s.force), np.full(3, s.moment)]
    col = np.tile([s.force, s.force, s.length], n)
    g = np.r_[closure[0].ravel(), eq[0]] / rows
    return g, jac * col[None, :] / rows[:, None], col


def test_most_in_border_poses_of_an_8_cable_section_are_certified(certified):
    summary = certified.certificates.summary
    assert summary.in_poses > 50 and summary.in_poses_certified >= 0.9 * summary.in_poses
    assert summary.largest_r0_certified < 1e-9


@pytest.mark.parametrize("offset", [1e-10, 1e-9])
def test_the_certified_radius_holds_the_true_solution_of_the_slice(cogiro, certified, offset):
    """Moved off by ``offset`` (scaled) across the family, a solution is still
    certified (h = beta gamma eta, eta about the offset: beta up to 130 and
    gamma up to 2.3e5 on this section, so h <= 1/2 below about 1.6e-8), and its
    certificate must hold the true solution of its slice within r0."""
    section = certified.section
    rng = np.random.default_rng(7)
    checked = 0
    for k in np.flatnonzero(section.inside & section.own_solution)[::17][:5]:
        position = np.array([section.x[k], section.y[k], Z])
        y = section.solutions[k]
        _, jac, col = _scaled(cogiro, position, y)
        step = rng.standard_normal(jac.shape[1])
        step -= null_space(jac) @ (null_space(jac).T @ step)  # off the family: across it
        u0 = y.ravel() / col + offset * step / np.abs(step).max()
        y0 = (u0 * col).reshape(y.shape)
        c = certify(cogiro, position, np.eye(3), y0)
        assert c.certified, (k, c)
        basis = null_space(_scaled(cogiro, position, y0)[1])
        u = u0.copy()
        for _ in range(20):  # Newton on [G(u); N^T (u - u0)] = 0
            g, j, _ = _scaled(cogiro, position, (u * col).reshape(y.shape))
            u -= np.linalg.solve(np.vstack([j, basis.T]), np.r_[g, basis.T @ (u - u0)])
        g, _, _ = _scaled(cogiro, position, (u * col).reshape(y.shape))
        assert np.abs(g).max() < 1e-12
        distance = np.abs(u - u0).max()
        assert 0.3 * offset < distance <= c.r0 * (1 + 1e-9) + 1e-15, (k, distance, c.r0)
        checked += 1
    assert checked == 5


def test_the_cells_of_a_crane_are_refused_with_the_reason():
    crane = load_robot(share_file("config", "marionet_crane_4.yaml"))
    with pytest.raises(InputError, match="certify_depth: the certified cells are not available yet for 4 cables"):
        run_section(crane, SectionRequest(altitude=2.0, alpha=0.2, start=(3.0, 8.0)), certify=True, cells=True)
