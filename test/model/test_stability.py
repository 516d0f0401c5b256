"""The platform's stiffness at fixed rest lengths (model/stability.py, the
stability condition; docs/method.md, section 13) against independent evidence:
central differences of the wrench with each cable's forces re-solved from its
two closure equations at its rest length, the symmetry of K at an equilibrium
(the forces are conservative), and a release: a pose perturbed by 1 mm and let
go under its own wrench (an implicit gradient flow whose Jacobian is a finite
difference) comes back when K says stable, and runs away to another
equilibrium when K says unstable."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cdpr_workspace import solve_ik
from cdpr_workspace.kinematics.crane import solve_ik as solve_crane_ik
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.model.stability import scaled_stiffness, stability_margin, stiffness

from test.support.stiffness import moved as _moved
from test.support.stiffness import tripod as _tripod
from test.support.stiffness import resolved_forces as _forces
from test.support.stiffness import stiffness_by_differences as _difference
from test.support.stiffness import wrench as _wrench


@pytest.mark.parametrize("position,rpy", [((3.0, 8.0, 2.0), (0.0, 0.0, 0.0)), ((1.5, 10.0, 2.5), (0.0, 0.0, 0.0)),
                                          ((2.5, 9.0, 1.5), (0.05, -0.03, 0.2))])
def test_the_stiffness_is_the_derivative_of_the_wrench(robot, position, rpy):
    """K equals the central difference of the wrench at fixed rest lengths to
    1e-6 of its largest entry, and is symmetric (to 1e-12) at the equilibrium."""
    position, rotation = np.array(position), rpy_to_matrix(rpy)
    (sol, *_) = solve_ik(robot, position, rotation)
    k = stiffness(robot, position, rotation, sol.unknowns)
    scale = np.abs(k).max()
    np.testing.assert_allclose(k, _difference(robot, position, rotation, sol.unknowns), atol=1e-6 * scale)
    np.testing.assert_allclose(k, k.T, atol=1e-12 * scale)
    assert stability_margin(robot, position, rotation, sol.unknowns) < 0  # MARIONET-CRANE hangs stably there


def _release(robot, position, rotation, y, push, steps=400):
    """Let the pose moved by ``push`` (6,) go: implicit gradient-flow steps
    (K_fd + mu I) dX = D^2 W in the scaled coordinates (rotations times the
    platform's size), K_fd by central differences, mu twice the largest
    negative eigenvalue (or 1 N/m), each step at most 1 cm, until the wrench
    vanishes.  Returns the
    pose reached, the forces and the wrench's size [N]."""
    d = np.r_[np.ones(3), np.full(3, 1.0 / robot.platform_size)]
    position, rotation = _moved(position, rotation, push)
    y = _forces(robot, position, rotation, y)
    for _ in range(steps):
        w = _wrench(robot, position, rotation, y)
        if np.abs(d * w).max() < 1e-9 * robot.platform_weight:
            break
        ks = d[:, None] * _difference(robot, position, rotation, y) * d[None, :]
        ks = 0.5 * (ks + ks.T)
        mu = max(1.0, -2.0 * np.linalg.eigvalsh(ks)[0])
        step = np.linalg.solve(ks + mu * np.eye(6), d * w)
        step = d * step * min(1.0, 0.01 / np.abs(step).max())  # at most 1 cm (scaled) a step
        position, rotation = _moved(position, rotation, step)
        y = _forces(robot, position, rotation, y)
    return position, rotation, y, float(np.abs(d * _wrench(robot, position, rotation, y)).max())


@pytest.mark.parametrize("attachment_z,stable", [(0.8, True), (-0.8, False)])
def test_a_released_pose_returns_exactly_when_it_is_stable(attachment_z, stable):
    """A tripod crane hangs at its symmetric equilibrium under the centre; K
    says stable with the attachment points above G and unstable below.
    Pushed 1 mm along K's softest direction and released, the stable one comes
    back within 1e-6 m, the unstable one leaves for another equilibrium more
    than 10 cm away (where K says stable)."""
    robot = _tripod(attachment_z)
    position = np.array([0.0, 0.0, 5.0])
    (sol,) = solve_crane_ik(robot, position, (0.0, 0.0, 0.0))
    rotation = rpy_to_matrix(sol.rpy)
    margin = stability_margin(robot, position, rotation, sol.unknowns)
    assert (margin < 0) == stable
    ks = scaled_stiffness(robot, stiffness(robot, position, rotation, sol.unknowns))
    softest = np.linalg.eigh(0.5 * (ks + ks.T))[1][:, 0]
    push = 1e-3 * softest / np.abs(softest).max() * np.r_[np.ones(3), np.full(3, 1.0 / robot.platform_size)]
    end, turned, y, wrench = _release(robot, position, rotation, sol.unknowns, push)
    assert wrench < 1e-6 * robot.platform_weight  # an equilibrium
    moved = np.linalg.norm(end - position) + robot.platform_size * Rotation.from_matrix(
        turned @ rotation.T).magnitude()
    if stable:
        assert moved < 1e-6
    else:
        assert moved > 0.1
        assert stability_margin(robot, end, turned, y) < 0


def test_the_stability_condition_in_check_pose_and_its_refusals(robot):
    """check_pose with stability: the unstable tripod is out by stability,
    its message giving the eigenvalue; the stable one and MARIONET-CRANE's
    start are reachable with a positive smallest eigenvalue.  The certified
    cells refuse the condition, naming it."""
    from cdpr_workspace.errors import InputError
    from cdpr_workspace.reach.pose_check import check_pose
    from cdpr_workspace.report.pipeline import run_section
    from cdpr_workspace.section.border import SectionRequest

    unstable = check_pose(_tripod(-0.8), (0.0, 0.0, 5.0), None, ["stability"])
    assert not unstable.reachable and unstable.violated == ("stability",)
    assert unstable.stability["smallest_eigenvalue"] == pytest.approx(-91.04, abs=0.05)
    assert "smallest stiffness eigenvalue -91.04 N/m" in unstable.message
    for r, position in ((_tripod(0.8), (0.0, 0.0, 5.0)), (robot, (3.0, 8.0, 2.0))):
        c = check_pose(r, position, None, ["tension", "stability"])
        assert c.reachable and c.stability["smallest_eigenvalue"] > 0 and c.stability["margin"] < 0
    request = SectionRequest(altitude=2.0, alpha=0.2, start=(3.0, 8.0), conditions=("stability",))
    with pytest.raises(InputError, match="no enclosure of the stability condition"):
        run_section(robot, request, certify=True, cells=True)


def test_a_section_bounded_by_stability():
    """The tripod with its attachment points 0.2 m below G is stable on an
    island about its centre (0.40 m^2 at 2 cm, measured) and unstable around
    it: the section from the centre is bounded by stability alone.  At the
    polygon's vertices the finite-difference stiffness (forces re-solved, not
    the formula) of the crane's IK solution there has its smallest scaled
    eigenvalue within 1e-4 m g / l of 0, and at the out border poses it is
    negative."""
    from cdpr_workspace.section.border import SectionRequest, cross_section

    tripod = _tripod(-0.2)
    z = 5.0
    section = cross_section(tripod, SectionRequest(altitude=z, alpha=0.02, start=(0.0, 0.0),
                                                   conditions=("stability",)))
    assert set(section.polygons.perimeter) == {"stability"} and 0.2 < section.polygons.area < 0.6
    scale = tripod.platform_weight / tripod.platform_size
    d = np.r_[np.ones(3), np.full(3, 1.0 / tripod.platform_size)]

    def smallest(x, y):
        (sol,) = solve_crane_ik(tripod, (x, y, z), (0.0, 0.0, 0.0))
        ks = d[:, None] * _difference(tripod, np.array([x, y, z]), rpy_to_matrix(sol.rpy), sol.unknowns) * d[None, :]
        return np.linalg.eigvalsh(0.5 * (ks + ks.T))[0] / scale

    vertices = np.concatenate([chain.vertices for chain in section.polygons.chains])
    for k in np.linspace(0, len(vertices) - 1, 12).astype(int):
        assert abs(smallest(*vertices[k])) < 1e-4
    out = np.flatnonzero(section.condition == "stability")
    assert len(out) > 50
    for k in out[:: len(out) // 8]:
        assert smallest(section.x[k], section.y[k]) < 0


def _geometry(robot, position, rotation):
    """x_b, z_b and the wrench columns of a pose, as the compiled kernels take them."""
    from cdpr_workspace.kinematics.ik_kernel import pose_geometry_scalar

    n = robot.n_cables
    x_b, z_b, m_fx, m_fz = np.empty(n), np.empty(n), np.empty((6, n)), np.empty((6, n))
    pose_geometry_scalar(*(float(v) for v in position), np.ascontiguousarray(robot.attachments @ rotation.T),
                         np.ascontiguousarray(robot.winches), 1e-9, x_b, z_b, m_fx, m_fz)
    return x_b, z_b, m_fx, m_fz


def test_the_compiled_margin_is_the_numpy_one(robot):
    """stability.margin_scalar (the kernels' margin, code 6) equals margins_of
    to 1e-10 of its size: MARIONET-CRANE at three poses (one turned), the
    8-cable CoGiRo-size-8, and the tripod crane stable and unstable; and its
    Jacobi eigenvalue equals LAPACK's (numpy's eigvalsh) on random symmetric
    matrices of entries from 1e-3 to 1e6."""
    from cdpr_workspace.model.robot import load_robot, share_file
    from cdpr_workspace.model.stability import smallest_eigenvalue

    rng = np.random.default_rng(27)
    for _ in range(20):
        a = rng.normal(size=(6, 6)) * 10.0 ** rng.uniform(-3, 6)
        a = a + a.T
        expected = np.linalg.eigvalsh(a)[0]
        assert smallest_eigenvalue(a.copy()) == pytest.approx(expected, abs=1e-13 * np.abs(a).max())
    cogiro = load_robot(share_file("config", "cogiro_8.yaml"))
    cases = [(robot, (3.0, 8.0, 2.0), (0.0, 0.0, 0.0)), (robot, (1.5, 10.0, 2.5), (0.0, 0.0, 0.0)),
             (robot, (2.5, 9.0, 1.5), (0.05, -0.03, 0.2)), (cogiro, (5.0, 4.0, 2.5), (0.0, 0.0, 0.0))]
    for r, position, rpy in cases:
        (sol, *_) = solve_ik(r, np.array(position), rpy_to_matrix(rpy))
        cases_of = (r, position, rpy_to_matrix(rpy), sol.unknowns)
        _compare(*cases_of)
    for z in (0.8, -0.8):
        tripod = _tripod(z)
        (sol,) = solve_crane_ik(tripod, (0.2, -0.1, 5.0), (0.0, 0.0, 0.0))
        _compare(tripod, (0.2, -0.1, 5.0), rpy_to_matrix(sol.rpy), sol.unknowns)


def _compare(robot, position, rotation, y):
    from cdpr_workspace.model.stability import margin_scalar

    y = np.ascontiguousarray(y[: robot.n_cables])
    expected = stability_margin(robot, position, rotation, y)
    got = margin_scalar(y, robot.cable_weights, robot.stiffnesses, *_geometry(robot, position, rotation),
                        robot.platform_weight, robot.platform_size, np.empty((6, 6)))
    assert got == pytest.approx(expected, rel=1e-10, abs=1e-12), (robot.name, position)


def test_a_path_leaves_the_stable_island_where_the_stiffness_vanishes():
    """check_path from the centre of the tripod's stable island (attachment
    points 0.2 m below G) outwards: its first violation is stability, located
    to 1 mm (check_pose: in at the located pose, out by stability 2 mm
    further), and each waypoint's smallest_stiffness is check_pose's smallest
    eigenvalue there."""
    from cdpr_workspace.reach.path import PathRequest, check_path
    from cdpr_workspace.reach.pose_check import check_pose

    tripod = _tripod(-0.2)
    positions = np.array([[0.0, 0.0, 5.0], [0.3, 0.1, 5.0], [0.9, 0.3, 5.0]])
    result = check_path(tripod, PathRequest(positions=positions, conditions=("stability",)))
    first = result.first_violation
    assert first is not None and first.condition == "stability"
    direction = (positions[2] - positions[1]) / np.linalg.norm(positions[2] - positions[1])
    assert check_pose(tripod, first.position, None, ["stability"]).reachable
    ahead = check_pose(tripod, first.position + 0.002 * direction, None, ["stability"])
    assert not ahead.reachable and ahead.condition == "stability"
    for k in (0, 1):
        c = check_pose(tripod, positions[k], None, ["stability"])
        # (each solves the crane's free angles to its own Newton tolerance)
        assert result.margins["smallest_stiffness"][k] == pytest.approx(c.stability["smallest_eigenvalue"],
                                                                         rel=1e-6)
    assert np.isnan(result.margins["smallest_stiffness"][2]) or not result.reachable[2]
