"""Shared fixtures: the reference robot is loaded once per test session."""

import os

import numpy as np
import pytest

# ROS traffic of any test stays on this machine, in a domain of this run's own:
# never the one in the environment (a user's running node, `make run`'s 42),
# reserved for the session with domain_coordinator (ROS's own test helper, a
# port lock per domain) so that parallel runs do not meet either.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
_AVOID = {os.environ.get("ROS_DOMAIN_ID", ""), "42"}


def _reserve_domain():
    # A child process of a run that reserved the domain (multiprocessing spawn)
    # keeps it; a pytest-xdist worker is a run of its own (it inherits the
    # controller's variables: sharing its domain, the workers' nodes met).
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if (os.environ.get("CDPR_TEST_DOMAIN") and os.environ.get("CDPR_TEST_DOMAIN") == os.environ.get("ROS_DOMAIN_ID")
            and os.environ.get("CDPR_TEST_DOMAIN_OWNER", "") == worker):
        return None
    try:
        from domain_coordinator import domain_id
    except ImportError:  # the core's tests run without ROS
        return None
    candidates = iter([d for d in range(1, 101) if str(d) not in _AVOID] * 2)
    reservation = domain_id(selector=lambda: next(candidates))
    os.environ["ROS_DOMAIN_ID"] = os.environ["CDPR_TEST_DOMAIN"] = str(reservation.__enter__())
    os.environ["CDPR_TEST_DOMAIN_OWNER"] = worker
    return reservation


_DOMAIN_RESERVATION = _reserve_domain()

from cdpr_workspace.model.robot import load_robot, robot_from_dict  # noqa: E402

from .support.robots import robot_dict  # noqa: E402


@pytest.fixture(scope="session")
def robot():
    return load_robot()


@pytest.fixture(scope="session")
def start_position(robot):
    return np.array([*robot.start_xy, robot.section_altitude])


@pytest.fixture
def make_robot():
    return lambda **changes: robot_from_dict(robot_dict(**changes))


