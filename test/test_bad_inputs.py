"""Every bad input of the matrix (bad_inputs.py): a one-line error naming the
field and the reason, exit code 2 on the command line, success false from the
service; never a traceback, a hang or a dead node."""

from __future__ import annotations

import pytest

from cdpr_workspace.cli import main

from test.support.bad_inputs import ALL, SERVICE_NAMES, cli_argv, refusal, service_request

CLI = [e for e in ALL if e.cli is not None]
SERVICE = [e for e in ALL if e.service is not None]


def test_the_matrix_is_large_enough():
    assert len({e.name for e in ALL}) == len(ALL) >= 30


@pytest.mark.parametrize("entry", CLI, ids=[e.name for e in CLI])
def test_command_line(entry, tmp_path, capsys):
    code = main(cli_argv(entry, tmp_path))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    if entry.truncates:
        assert code == 0 and entry.needle in err  # summary line names the truncation
        return
    assert code == 2, err
    assert out == "" and err.count("\n") == 1 and err.startswith("cdpr-workspace: error: ")
    assert entry.needle in err


@pytest.fixture(scope="module")
def running():
    from test.support.ros_fixtures import Running

    r = Running({"default_alpha": 0.05})
    yield r
    r.stop()


@pytest.mark.parametrize("entry", SERVICE, ids=[e.name for e in SERVICE])
def test_service(entry, running):
    srv_type, request = service_request(entry)
    response = running.call(srv_type, SERVICE_NAMES[entry.service], request)
    ok, message = refusal(entry, response)
    assert ok, message
    assert entry.needle in message and "internal error" not in message and "\n" not in message
    # The node still answers a valid request correctly.
    from cdpr_workspace_msgs.srv import SolveIK

    from test.support.ros_fixtures import pose

    again = running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose(3.0, 8.0, 2.0)))
    assert again.success and 9.0 < min(again.solutions[0].rest_length) < 10.0
