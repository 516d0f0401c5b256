"""Hypothesis strategies of random and malformed service requests, and the checks
every answer must pass.  Shared by test_fuzz.py (a short run) and
bench/fuzz_services.py (10 000 requests)."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from geometry_msgs.msg import Pose

from cdpr_workspace_msgs.srv import CheckPose, ComputeCrossSection, SolveIK

NAMES = ["tension", "ground", "min_tension", "rest_length", "singular", "no_solution", "region"]

nasty = st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-300])
coordinate = st.one_of(st.floats(-30.0, 30.0), nasty, st.floats(allow_nan=True, allow_infinity=True))
unit = st.floats(-1.0, 1.0)
small = st.floats(-0.05, 0.05)
# Weighted towards requests that are valid and do real work (one_of picks a
# branch uniformly): small tilts, positions near the workspace.
quaternion = st.one_of(
    st.just((0.0, 0.0, 0.0, 1.0)),
    st.tuples(small, small, small, st.just(1.0)),
    st.tuples(small, small, small, st.just(1.0)),
    st.tuples(unit, unit, unit, unit),
    st.just((0.0, 0.0, 0.0, 0.0)),
    st.tuples(coordinate, coordinate, coordinate, coordinate),
)
near = st.tuples(st.floats(0.0, 4.0), st.floats(4.0, 12.0), st.floats(0.5, 6.0))
position = st.one_of(near, near, near, st.tuples(coordinate, coordinate, coordinate))
conditions = st.lists(st.one_of(st.sampled_from(NAMES), st.text(max_size=12)), max_size=4)


@st.composite
def pose(draw):
    p = Pose()
    p.position.x, p.position.y, p.position.z = draw(position)
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = draw(quaternion)
    return p


@st.composite
def ik_request(draw):
    return SolveIK.Request(pose=draw(pose()), all_solutions=draw(st.booleans().filter(lambda b: not b) | st.just(True)))


@st.composite
def check_request(draw):
    return CheckPose.Request(pose=draw(pose()), conditions=draw(conditions))


@st.composite
def section_request(draw):
    req = ComputeCrossSection.Request()
    req.use_robot_altitude = draw(st.sampled_from([True, True, False]))
    req.use_robot_start = draw(st.sampled_from([True, True, False]))
    req.altitude = draw(st.one_of(st.floats(-5.0, 8.0), st.floats(1.0, 4.0), nasty))
    req.start_x, req.start_y = draw(st.tuples(st.one_of(st.floats(0.0, 4.0), nasty),
                                              st.one_of(st.floats(4.0, 12.0), nasty)))
    req.use_robot_orientation = draw(st.sampled_from([True, False, False]))
    req.orientation.x, req.orientation.y, req.orientation.z, req.orientation.w = draw(
        st.one_of(st.just((0.0, 0.0, 0.0, 1.0)), st.just((0.0, 0.0, 0.0, 1.0)), quaternion))
    req.alpha = draw(st.one_of(st.sampled_from([0.0, 0.05, 0.1, 0.2, 0.5]), st.sampled_from([0.02, 0.1]),
                               st.floats(-1.0, 1.0), nasty))
    req.conditions = draw(st.one_of(st.just([]), st.just(["tension", "ground"]), conditions))
    for name in ("max_tension", "min_tension", "min_rest_length", "max_rest_length"):
        setattr(req, name, draw(st.one_of(st.just(0.0), st.just(0.0), st.floats(-100.0, 20000.0), nasty)))
    req.max_poses = draw(st.integers(0, 3000))
    req.time_budget = draw(st.one_of(st.just(0.0), st.just(0.0), st.floats(-1.0, 1.0), nasty))
    req.polygons = draw(st.booleans())
    req.polygon_tolerance = draw(st.one_of(st.just(0.0), st.floats(-0.01, 0.01), nasty))
    return req


SERVICES = {"solve_ik": (SolveIK, ik_request()), "check_pose": (CheckPose, check_request()),
            "compute_cross_section": (ComputeCrossSection, section_request())}


def check_answer(service: str, response) -> str:
    """Assert an answer is well formed; returns its outcome ("ok", "refused", ...)."""
    if service == "check_pose":
        assert response.condition in set(NAMES) | {"none", "invalid_request"}, response.condition
        assert "internal error" not in response.message, response.message
        if response.reachable:
            assert response.condition == "none" and min(response.solution.fx) > 0
            return "reachable"
        return "invalid" if response.condition == "invalid_request" else "unreachable"
    assert "internal error" not in response.message, response.message
    if not response.success:
        assert response.message and ": " in response.message and "\n" not in response.message, response.message
        return "refused"
    if service == "solve_ik":
        for s in response.solutions:
            assert s.residual < 1e-8 and min(s.fx) > 0 and min(s.rest_length) > 0
        return "solved" if response.solutions else "no_solution"
    assert response.poses_solved <= 3001  # the fuzzing node's pose budget (+ the start pose)
    assert all(c in set(NAMES) | {"none"} for c in response.border.condition)
    return "truncated" if response.truncated else "computed"
