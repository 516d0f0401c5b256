"""The node on an 8-cable robot (interface version 0.2.0: per-cable arrays of the
robot's n values): solve_ik, check_pose with a seed, check_path, solve_fk, a
cross-section and the stream's JointState, each against the core."""

from __future__ import annotations

import numpy as np
import pytest

from test.ros.test_ros_paths import _stream, pose, stamped
from test.support.ros_fixtures import Running

from cdpr_workspace import solve_ik  # noqa: E402
from cdpr_workspace.model.conditions import Limits  # noqa: E402
from cdpr_workspace.model.robot import load_robot, share_file  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402
from cdpr_workspace_msgs.msg import IKSolution  # noqa: E402
from cdpr_workspace_msgs.srv import CheckPath, CheckPose, ComputeCrossSection, SolveFK, SolveIK  # noqa: E402

ROBOT = share_file("config", "cogiro_8.yaml")


@pytest.fixture(scope="module")
def cogiro():
    return load_robot(ROBOT)


@pytest.fixture(scope="module")
def running():
    r = Running({"compute_on_start": False, "robot_file": str(ROBOT)}, name="cdpr_cables")
    yield r
    r.stop()


def test_solve_ik_and_check_pose_carry_eight_cables(running, cogiro):
    response = running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(5.0, 4.0, 2.5)))
    assert response.success and response.robot == "CoGiRo-size-8"
    (sol,) = response.solutions
    core = solve_ik(cogiro, [5.0, 4.0, 2.5])[0]
    assert len(sol.rest_length) == 8
    np.testing.assert_allclose(sol.rest_length, core.rest_length, rtol=1e-12)
    seeded = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(5.05, 4.0, 2.5), use_seed=True,
                                                                      seed=sol))
    assert seeded.reachable and len(seeded.solution.fx) == 8
    six = IKSolution(fx=list(sol.fx[:6]), fz=list(sol.fz[:6]), rest_length=list(sol.rest_length[:6]))
    refused = running.call(CheckPose, "check_pose", CheckPose.Request(pose=pose(5.0, 4.0, 2.5), use_seed=True,
                                                                      seed=six))
    assert refused.condition == "invalid_request" and refused.message.startswith("seed: got 6 fx")
    assert "expected 8 of each" in refused.message


def test_solve_fk_and_check_path_on_eight_cables(running, cogiro):
    core = solve_ik(cogiro, [6.0, 4.0, 2.5])[0]
    response = running.call(SolveFK, "solve_fk", SolveFK.Request(rest_length=core.rest_length.tolist(),
                                                                   use_guess=True, guess=pose(6.2, 4.1, 2.6)))
    assert response.success
    got = response.solutions[0].pose.position
    np.testing.assert_allclose([got.x, got.y, got.z], [6.0, 4.0, 2.5], atol=1e-9)
    assert len(response.solutions[0].fx) == 8
    six = running.call(SolveFK, "solve_fk", SolveFK.Request(rest_length=core.rest_length[:6].tolist()))
    assert not six.success and six.message.startswith("rest_length: got 6 values, expected 8")
    path = running.call(CheckPath, "check_path", CheckPath.Request(poses=[pose(5.0, 4.0, 2.5), pose(8.0, 4.0, 2.5)],
                                                                   conditions=["tension", "ground"]))
    assert path.success and path.reachable
    assert len(path.rest_length) == 8 * 2 and len(path.ground_clearance) == 8 * 2


def test_cross_section_service_matches_the_core(running, cogiro):
    request = ComputeCrossSection.Request(alpha=0.1, conditions=["tension", "min_tension"], min_tension=100.0)
    response = running.call(ComputeCrossSection, "compute_cross_section", request, timeout=120.0)
    assert response.success, response.message
    core = cross_section(cogiro, SectionRequest(altitude=2.5, alpha=0.1, start=(7.5, 5.5),
                                                conditions=("tension", "min_tension"),
                                                limits=Limits(min_tension=100.0)))
    assert response.area == pytest.approx(core.polygons.area, rel=1e-12) and response.area > 50.0
    assert len(response.max_tension_at_winch) == 8


def test_stream_setpoints_name_eight_cables(running, cogiro):
    answers, setpoints = _stream(running, [stamped(5.0 + 0.01 * k, 4.0, 2.5) for k in range(5)])
    assert len(answers) == 5 and all(a.reachable for a in answers)
    assert setpoints and setpoints[0].name == [f"cable_{i}" for i in range(1, 9)]
    assert len(setpoints[-1].position) == 8
