"""Property-based fuzzing of the three services (short run; bench/fuzz_services.py
sends 10 000): whatever the request, the answer is well formed, the node stays up
and answers the next valid request correctly."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings

from test.support.fuzz_strategies import SERVICES, check_answer

from cdpr_workspace_msgs.srv import SolveIK  # noqa: E402

FUZZ_PARAMETERS = {"max_poses": 3000, "time_budget": 1.0, "default_alpha": 0.1}


@pytest.fixture(scope="module")
def running():
    from test.support.ros_fixtures import Running

    r = Running(FUZZ_PARAMETERS)
    yield r
    r.stop()


@pytest.mark.parametrize("service", list(SERVICES))
def test_fuzz_service(running, service):
    from test.support.ros_fixtures import pose

    srv_type, strategy = SERVICES[service]
    client = running.client(srv_type, service)
    valid = running.client(SolveIK, "solve_ik")

    def call(c, request):
        from test.support.ros_fixtures import spin_until_done

        future = c.call_async(request)
        spin_until_done(running.client_executor, future, 60)
        assert future.done(), "no answer within 60 s"
        return future.result()

    # derandomize: CI replays the same examples; bench/fuzz_services.py explores new ones.
    @settings(max_examples=40 if service != "compute_cross_section" else 25, deadline=None, database=None,
              derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(strategy)
    def one(request):
        check_answer(service, call(client, request))
        again = call(valid, SolveIK.Request(pose=pose(3.0, 8.0, 2.0)))
        assert again.success and abs(min(again.solutions[0].rest_length) - 9.2452) < 1e-3

    one()
