"""Per-cable properties (the robot file's ``cables`` list): read strictly,
solved with each cable's own weight and stiffness (against an independent
quadrature of each cable's profile and explicit 3-D force and moment sums),
the uniform robot bit for bit when the list repeats the cable block, and
certified with each cable's own properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from cdpr_workspace import solve_ik
from cdpr_workspace.model.robot import ConfigError, robot_from_dict
from cdpr_workspace.report.pipeline import run_section
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.robots import robot_dict

#: Cable 3 five times heavier and twice as thick as the others (kg/m, m).
HEAVY = {"linear_density": 0.4, "diameter": 0.008}


def _robot(cables):
    return robot_from_dict(robot_dict(cables=cables))


def _errors(robot, position, rotation, fx, fz, l0):
    """Largest closure error [m], force error [N] and moment error [N m] of a
    solution, each cable integrated with its own w_i and E_i A_i."""
    w, ea = robot.cable_weights, robot.stiffnesses
    force = np.array([0.0, 0.0, -robot.platform_weight])
    moment = np.zeros(3)
    closure = 0.0
    for i in range(robot.n_cables):
        b = position + rotation @ robot.attachments[i]

        def tension(s, i=i):
            return np.hypot(fx[i], fz[i] + w[i] * (s - l0[i]))

        x, _ = quad(lambda s: fx[i] * (1 / ea[i] + 1 / tension(s)), 0, l0[i], epsabs=1e-12)
        z, _ = quad(lambda s: (fz[i] + w[i] * (s - l0[i])) * (1 / ea[i] + 1 / tension(s)), 0, l0[i], epsabs=1e-12)
        u = (b - robot.winches[i])[:2] / np.linalg.norm((b - robot.winches[i])[:2])
        closure = max(closure, np.abs(robot.winches[i] + [x * u[0], x * u[1], z] - b).max())
        on_platform = np.array([-fx[i] * u[0], -fx[i] * u[1], -fz[i]])  # the cable pulls B towards A
        force += on_platform
        moment += np.cross(b - position, on_platform)
    return closure, np.abs(force).max(), np.abs(moment).max()


def test_the_cables_list_gives_each_cable_its_own_weight_and_stiffness():
    robot = _robot([{}, {}, HEAVY, {}, {}, {}])
    assert not robot.uniform_cables
    np.testing.assert_allclose(robot.cable_weights, [0.079 * 9.81] * 2 + [0.4 * 9.81] + [0.079 * 9.81] * 3)
    assert robot.stiffnesses[2] == pytest.approx(1e11 * math.pi * 0.004**2)
    assert robot.stiffnesses[0] == pytest.approx(1e11 * math.pi * 0.002**2)


def test_a_heavier_cable_solves_its_own_catenary():
    """The IK and the propagation's stored solutions balance with cable 3's own
    weight (closure by quadrature, 3-D sums), and differ from the uniform
    robot's where that weight matters: cable 3's winch tension."""
    robot = _robot([{}, {}, HEAVY, {}, {}, {}])
    uniform = robot_from_dict(robot_dict())
    position = np.array([3.0, 8.0, 2.0])
    (sol,) = solve_ik(robot, position)
    closure, force, moment = _errors(robot, position, np.eye(3), sol.fx, sol.fz, sol.rest_length)
    assert closure < 1e-8 and force < 1e-6 * robot.platform_weight and moment < 1e-6 * robot.platform_weight
    (plain,) = solve_ik(uniform, position)
    # The extra weight of cable 3 hangs at its winch: w3 L0 more vertical force there.
    extra = (0.4 - 0.079) * 9.81 * sol.rest_length[2]
    assert sol.tension_at_winch[2] - plain.tension_at_winch[2] > 0.5 * extra
    section = cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0),
                                                  conditions=("tension", "ground")))
    picked = np.flatnonzero(section.inside & section.own_solution)[::25]
    assert len(picked) >= 5
    for k in picked:
        y = section.solutions[k]
        closure, force, moment = _errors(robot, np.array([section.x[k], section.y[k], 2.0]), np.eye(3),
                                         y[:, 0], y[:, 1], y[:, 2])
        assert closure < 1e-7 and force < 1e-5 * robot.platform_weight, (k, closure, force)


def test_a_cables_list_that_repeats_the_block_is_the_uniform_robot_bit_for_bit():
    same = _robot([{"linear_density": 0.079}, {}, {"diameter": 0.004, "young_modulus": 1e11}, {}, {}, {}])
    plain = robot_from_dict(robot_dict())
    assert same.uniform_cables
    request = SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0), conditions=("tension", "ground"))
    a, b = cross_section(same, request), cross_section(plain, request)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.solutions, b.solutions)
    assert a.polygons.area == b.polygons.area


@pytest.mark.parametrize("cables,needle", [
    ([{}] * 5, "cables: got '5 entries', expected a list of 6 mappings"),
    ({"linear_density": 0.1}, "cables: got {'linear_density': 0.1}, expected a list of 6 mappings"),
    ([{}, {}, 3.0, {}, {}, {}], "cables[2]: got 3.0, expected a mapping"),
    ([{}, {}, {}, {"mass": 1.0}, {}, {}], "cables[3]: an unknown key"),
    ([{}, {}, {}, {}, {"diameter": 0.0}, {}], "cables[4].diameter (m): got 0.0, expected a positive number"),
    ([{}, {}, {}, {}, {}, {"linear_density": 5e3}], "cables[5].linear_density (kg/m): got 5000.0, expected a value "
                                                      "between 1e-06 and 1000"),
])
def test_a_bad_cables_list_is_refused_naming_the_entry(cables, needle):
    with pytest.raises(ConfigError) as error:
        _robot(cables)
    assert needle in str(error.value)


def test_the_certificates_take_each_cables_own_weight_and_stiffness():
    """A heavy cable's solution and a 5 mm cell about it are certified on its
    robot (the residual, with each cable's own w_i and E_i A_i, is at rounding
    level); the same solution read as the uniform robot's is far from a
    solution and refused; a section's border poses are certified."""
    from cdpr_workspace.certify.krawczyk import certify_cell
    from cdpr_workspace.certify.poses import certify

    robot, uniform = _robot([{}, {}, HEAVY, {}, {}, {}]), _robot(None)
    position = np.array([3.0, 8.0, 2.0])
    (solution,) = solve_ik(robot, position)
    c = certify(robot, position, np.eye(3), solution.unknowns)
    assert c.certified and c.r0 < 1e-9
    wrong = certify(uniform, position, np.eye(3), solution.unknowns)
    assert not wrong.certified and wrong.eta > 1e-4
    assert certify_cell(robot, position, np.eye(3), solution.unknowns, 0.005).certified
    run = run_section(robot, SectionRequest(altitude=2.0, alpha=0.25, start=(3.0, 8.0), conditions=("tension",)),
                      certify=True)
    summary = run.certificates.summary
    # (the uniform robot certifies 49 of 84 there: most of this border is near slack)
    assert summary.in_poses_certified >= 0.5 * summary.in_poses
