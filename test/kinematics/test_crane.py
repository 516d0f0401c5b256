"""Under-constrained cranes (3 and 4 cables, kinematics/crane.py): the IK with
free angles against independent evidence: the 2n + 6 residuals, and the
orientation a direct minimisation of the potential energy gives; the other
answers refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from cdpr_workspace import solve_ik
from cdpr_workspace.kinematics import ik
from cdpr_workspace.model.config_file import ConfigError
from cdpr_workspace.model.pose import rpy_to_matrix
from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file
from cdpr_workspace.reach.path import PathRequest, check_path
from cdpr_workspace.section.border import SectionRequest, cross_section

CRANES = {3: ("marionet_crane_3.yaml", (0.0, 0.0, 0.0)), 4: ("marionet_crane_4.yaml", (0.0, 0.0, -0.5))}


@pytest.mark.parametrize("n", [3, 4])
@pytest.mark.parametrize("position", [(3.0, 8.0, 2.0), (2.0, 6.0, 4.0)])
def test_the_crane_ik_solves_its_2n_plus_6_equations_with_the_imposed_angles_kept(n, position):
    name, rpy = CRANES[n]
    robot = load_robot(share_file("config", name))
    (sol,) = solve_ik(robot, position, rpy)
    assert sol.free_angles == (("roll", "pitch", "yaw") if n == 3 else ("roll", "pitch"))
    if n == 4:
        assert sol.rpy[2] == pytest.approx(rpy[2], abs=1e-12)  # the imposed yaw
    geometry = ik.pose_geometry(robot, [position], rpy_to_matrix(sol.rpy))
    closure, equilibrium = ik.residual(robot, geometry, sol.unknowns[None])
    assert np.abs(closure).max() < 1e-8 and np.abs(equilibrium).max() < 1e-6 * robot.platform_weight
    assert np.all(sol.fx > 0) and sol.as_dict()["rpy"] == list(sol.rpy)


def _weightless(name):
    data = yaml.safe_load(share_file("config", name).read_text())
    data["cable"].update(linear_density=0.079e-4, young_modulus=1e13)
    return robot_from_dict(data, source=name)


@pytest.mark.parametrize("n", [3, 4])
def test_the_free_orientation_minimises_the_potential_energy(n):
    """Weightless, nearly inextensible cables at the rest lengths the IK gives:
    the platform's potential energy m g z_G is smallest, over every pose whose
    cables are no longer than those lengths (SLSQP over position and rotation
    vector, from a pose 5 cm and 0.05 rad away; scipy's Rotation, not the
    product's rpy), at the IK's pose: the equilibrium found is the stable one
    a hanging load takes."""
    name, rpy = CRANES[n]
    robot = _weightless(name)
    position = np.array([3.0, 8.0, 2.0])
    (sol,) = solve_ik(robot, position, rpy)
    rotation = Rotation.from_euler("ZYX", sol.rpy[::-1])
    lengths = sol.rest_length * (1.0 + sol.tension_at_platform / robot.stiffness)  # stretched, to 1e-9 m

    def cable_lengths(q):
        b = q[:3] + Rotation.from_rotvec(q[3:]).apply(np.array(robot.attachments))
        return np.linalg.norm(b - robot.winches, axis=1)

    start = np.r_[position + 0.05, (Rotation.from_rotvec([0.05, -0.05, 0.05]) * rotation).as_rotvec()]
    found = minimize(lambda q: q[2], start, method="SLSQP",
                     constraints=[{"type": "ineq", "fun": lambda q: lengths - cable_lengths(q)}],
                     options={"ftol": 1e-14, "maxiter": 500})
    assert found.success, found.message
    np.testing.assert_allclose(found.x[:3], position, atol=2e-4)
    angle = (Rotation.from_rotvec(found.x[3:]) * rotation.inv()).magnitude()
    assert angle < 2e-3


def test_other_answers_are_refused_for_a_crane_with_the_reason():
    robot = load_robot(share_file("config", "marionet_crane_3.yaml"))
    with pytest.raises(ConfigError, match="robot: MARIONET-CRANE-3 has 3 cables .*: section is not available yet"):
        cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0)))
    with pytest.raises(ConfigError, match="path is not available yet"):
        check_path(robot, PathRequest(np.array([[3.0, 8.0, 2.0], [2.0, 8.0, 2.0]])))
