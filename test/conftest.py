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


@pytest.fixture(scope="session")
def robot():
    return load_robot()


@pytest.fixture(scope="session")
def start_position(robot):
    return np.array([*robot.start_xy, robot.section_altitude])


def robot_dict(**changes):
    """The reference robot as a dict (SI units), with top-level changes applied."""
    data = {
        "name": "test-robot",
        "length_unit": "m",
        "winches": [[-3.259, -0.475, 8.826], [9.421, -3.482, 11.555], [9.538, 3.797, 11.533],
                    [5.57, 20.414, 8.704], [-2.505, 16.81, 8.649], [-3.342, 9.421, 8.788]],
        "attachments": [[-0.1, -0.93, -0.03], [0.1, -0.93, -0.03], [0.27, 0.5, -0.07],
                        [0.27, 0.5, -0.07], [-0.27, 0.5, -0.07], [-0.27, 0.5, -0.07]],
        "cable": {"young_modulus": 1e11, "diameter": 0.004, "linear_density": 0.079,
                  "max_tension": 13734.0},
        "platform": {"mass": 100.0},
        "ground_altitude": 0.0,
        "cross_section": {"altitude": 2.0, "rpy": [0.0, 0.0, 0.0], "start": [3.0, 8.0]},
    }
    data.update(changes)
    return data


@pytest.fixture
def make_robot():
    return lambda **changes: robot_from_dict(robot_dict(**changes))


def legend_texts(draw) -> list[str]:
    """The legend entries of the main axes of every figure saved while ``draw()``
    runs (figures are read as written: what a user sees)."""
    import matplotlib.pyplot as plt

    captured: list[str] = []
    original = plt.Figure.savefig

    def spy(fig, *args, **kwargs):
        captured.extend(t.get_text() for t in fig.axes[0].get_legend().get_texts())
        return original(fig, *args, **kwargs)

    plt.Figure.savefig = spy
    try:
        draw()
    finally:
        plt.Figure.savefig = original
    return captured
