"""Certificates of a crane (3 and 4 cables, certify/crane.py): Kantorovich's
theorem on the square system whose unknowns include the free angles.  Each part
is checked against independent evidence, the numpy residual of the 2n + 6
equations (ik.residual at pose.rpy_to_matrix's rotation): J(u0) against its
central differences, the Lipschitz bound against the Jacobian's change between
points of its ball, and the true solution (scipy's hybrid Powell from a moved
solution) within the certified r0.  A wrong orientation is refused, and a
crane's section certifies its border poses (cells are refused with the
reason)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import root

from cdpr_workspace.certify.crane import crane_system, unknown_scales
from cdpr_workspace.certify.kantorovich import kantorovich
from cdpr_workspace.certify.poses import certify
from cdpr_workspace.errors import InputError
from cdpr_workspace.kinematics import ik
from cdpr_workspace.kinematics.crane import solve_crane_ik
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.model.robot import load_robot, share_file
from cdpr_workspace.report.pipeline import run_section
from cdpr_workspace.section.border import SectionRequest

FILES = ("marionet_crane_3.yaml", "marionet_crane_4.yaml")


@pytest.fixture(scope="module", params=FILES)
def crane(request):
    """(robot, position, y0 (n + 1, 3)) at the robot file's start pose."""
    robot = load_robot(share_file("config", request.param))
    position = np.array([*robot.start_xy, robot.section_altitude])
    (s,) = solve_crane_ik(robot, position, robot.section_rpy)
    return robot, position, np.vstack([np.c_[s.fx, s.fz, s.rest_length], s.rpy])


def _unpack(robot, y0, u):
    """(cables (n, 3), rpy) of the scaled unknowns ``u`` (crane.unknown_scales)."""
    n = robot.n_cables
    v = u * unknown_scales(robot, y0)
    rpy = y0[n].copy()
    rpy[list(robot.free_angles)] = v[3 * n:]
    return v[:3 * n].reshape(n, 3), rpy


def _residual(robot, position, y0, u):
    """The scaled 2n + 6 residuals at ``u``, numpy."""
    s = ik.Scales.of(robot)
    cables, rpy = _unpack(robot, y0, u)
    geometry = ik.pose_geometry(robot, [position], rpy_to_matrix(rpy))
    closure, eq = ik.residual(robot, geometry, cables[None])
    return np.r_[closure[0].ravel() / s.length, eq[0, :3] / s.force, eq[0, 3:] / s.moment]


def _u0(robot, y0):
    n = robot.n_cables
    return np.r_[y0[:n].ravel(), y0[n, list(robot.free_angles)]] / unknown_scales(robot, y0)


def _jacobian(robot, position, y0, u, step=1e-7):
    """Central differences of :func:`_residual`."""
    cols = []
    for j in range(len(u)):
        e = np.zeros(len(u))
        e[j] = step
        cols.append((_residual(robot, position, y0, u + e) - _residual(robot, position, y0, u - e)) / (2 * step))
    return np.array(cols).T


def _mid(matrix) -> np.ndarray:
    return np.array([[float(matrix[r, c].mid()) for c in range(matrix.ncols())] for r in range(matrix.nrows())])


def test_the_system_is_the_residual_and_its_central_differences(crane):
    robot, position, y0 = crane
    jac, g, _ = crane_system(robot, position, y0)
    u0 = _u0(robot, y0)
    np.testing.assert_allclose(_mid(g)[:, 0], _residual(robot, position, y0, u0), atol=1e-12)
    fd = _jacobian(robot, position, y0, u0)
    scale = np.abs(fd).max(axis=0)
    assert np.abs(_mid(jac) - fd).max(axis=0) / scale == pytest.approx(0.0, abs=1e-6)
    assert np.abs(fd[:, 3 * robot.n_cables:]).max() > 1e-2  # the angle columns carry weight


def test_the_lipschitz_bound_holds_between_points_of_its_ball(crane):
    robot, position, y0 = crane
    _, _, lipschitz = crane_system(robot, position, y0)
    radius = 1e-3
    gamma = lipschitz(radius)
    assert np.isfinite(gamma)
    u0 = _u0(robot, y0)
    rng = np.random.default_rng(3)
    ratios = []
    for _ in range(6):
        a, b = (u0 + radius * rng.uniform(-1, 1, len(u0)) for _ in range(2))
        change = np.abs(_jacobian(robot, position, y0, a, 1e-6) - _jacobian(robot, position, y0, b, 1e-6))
        ratios.append(change.sum(axis=1).max() / np.abs(a - b).max())
    assert max(ratios) <= gamma and max(ratios) > 1e-3 * gamma  # a bound, and not a vacuous one


@pytest.mark.parametrize("offset", [1e-10, 1e-9])
def test_the_certified_radius_holds_the_true_solution(crane, offset):
    robot, position, y0 = crane
    n = robot.n_cables
    u = _u0(robot, y0)
    step = np.random.default_rng(11).standard_normal(len(u))
    moved = u + offset * step / np.abs(step).max()
    cables, rpy = _unpack(robot, y0, moved)
    y1 = np.vstack([cables, rpy])
    c = certify(robot, position, None, y1)
    assert c.certified and c.r0 < 1e-8, c
    found = root(lambda v: _residual(robot, position, y1, v), _u0(robot, y1), method="hybr",
                 options={"xtol": 1e-15})
    assert np.abs(_residual(robot, position, y1, found.x)).max() < 1e-12
    distance = np.abs(found.x - _u0(robot, y1)).max()
    assert 0.1 * offset < distance <= c.r0 * (1 + 1e-9) + 1e-15, (distance, c.r0)
    assert y1.shape == (n + 1, 3)


def test_a_wrong_orientation_is_refused_or_certified_with_the_true_solution_inside(crane):
    """A free angle 1e-4 rad off: the true solution is 1e-4 away (the other
    unknowns are exact), so the certificate must have r0 >= 1e-4 (measured:
    1.2e-4 on 4 cables); 0.05 rad off must be refused."""
    robot, position, y0 = crane
    for offset in (1e-4, 5e-2):
        wrong = y0.copy()
        wrong[robot.n_cables, robot.free_angles[0]] += offset
        c = kantorovich(*crane_system(robot, position, wrong))
        assert c.eta > 0.1 * offset
        assert (c.certified and c.r0 >= offset * (1 - 1e-6) and c.r1 > offset) if offset < 1e-2 else not c.certified


def test_a_crane_section_certifies_its_border_poses_and_refuses_cells():
    robot = load_robot(share_file("config", "marionet_crane_4.yaml"))
    request = SectionRequest(altitude=robot.section_altitude, alpha=0.25, start=robot.start_xy,
                             rotation=rpy_to_matrix(robot.section_rpy))
    run = run_section(robot, request, certify=True)
    summary = run.certificates.summary
    assert summary.in_poses > 100 and summary.in_poses_certified == summary.in_poses
    assert summary.largest_r0_certified < 1e-8
    # A vertex left uncertified is an end of a fold's segment: there J is singular.
    ends, start = [], 0
    for chain in run.section.polygons.chains:
        count = len(chain.vertices)
        for k in range(count):
            before = chain.labels[k - 1] if chain.closed or k > 0 else None
            after = chain.labels[k] if k < len(chain.labels) else None
            ends.append("singular" in (before, after))
        start += count
    refused = [end for end, c in zip(ends, run.certificates.vertices) if not c.certified]
    assert summary.vertices_certified > 0.5 * summary.vertices and all(refused)
    with pytest.raises(InputError, match="certify_depth: the certified cells are not available yet for 4 cables"):
        run_section(robot, request, certify=True, cells=True)
