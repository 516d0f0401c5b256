"""The node as a ROS 2 package: the cross-section action (feedback, cancel,
concurrent goals), live parameters, /diagnostics, and the node executable
started with the arguments a launch file passes.

ROS traffic stays on loopback in this run's own domain (conftest.py).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from test.support.robots import robot_dict
from test.support.ros_fixtures import ActionCall, Running, goal, spin_until_done

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Pose  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import PointCloud2  # noqa: E402

from cdpr_workspace.section.border import CANCELED  # noqa: E402
from cdpr_workspace.ros.qos import CLIENT_QOS, action_services  # noqa: E402
from cdpr_workspace_msgs.action import ComputeCrossSection  # noqa: E402
from cdpr_workspace_msgs.srv import SolveIK  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
NODE_EXE = Path(sys.executable).parent.parent / "lib" / "cdpr_workspace" / "workspace_node"


@pytest.fixture(scope="module")
def running():
    r = Running({"default_alpha": 0.05})
    yield r
    r.stop()


def test_action_gives_feedback_during_a_1cm_section(running, robot):
    call = ActionCall(running, goal(0.01))
    try:
        answer = call.wait()
    finally:
        call.destroy()
    result = answer.result
    assert answer.status == 4 and result.success and not result.truncated  # STATUS_SUCCEEDED
    phases = [f.phase for _, f in call.feedback]
    assert phases[0] == "start" and phases[-1] == "done" and "polygons" in phases
    solved = [f.poses_solved for _, f in call.feedback]
    assert solved == sorted(solved)
    # Feedback counts all the work, as the result does: the propagation's poses
    # when the polygon phase starts, then the polygons' too.
    at_polygons = [f.poses_solved for _, f in call.feedback if f.phase == "polygons"]
    assert 0 < at_polygons[0] < solved[-1] == result.poses_solved
    # The propagation reports every 0.25 s: no silence of more than 0.5 s between
    # feedback messages during the computation (0.5 s margin for a loaded machine).
    times = [t for t, _ in call.feedback]
    assert max(b - a for a, b in zip(times, times[1:])) < 1.0
    assert len(result.border.x) == call.feedback[-1][1].border_poses


def test_action_certify_reports_its_phase(running):
    g = goal(0.05)
    g.certify = True
    call = ActionCall(running, g)
    try:
        answer = call.wait()
    finally:
        call.destroy()
    result = answer.result
    assert answer.status == 4 and result.success
    assert result.poses_certifiable == sum(result.border.inside) and result.poses_certified > 0
    phases = [f.phase for _, f in call.feedback]
    assert "certify" in phases and phases.index("certify") > phases.index("done")


def test_cancel_stops_the_section_and_returns_what_was_computed(running):
    full = 0.002  # m: about a second of work, canceled at the first propagation feedback
    call = ActionCall(running, goal(full))
    try:
        assert call.spin_until(lambda: any(f.phase == "propagation" for _, f in call.feedback))
        t_cancel = time.monotonic()
        cancel = call.handle.cancel_goal_async()
        spin_until_done(running.client_executor, cancel, 10.0)
        answer = call.wait(30.0)
        latency = time.monotonic() - t_cancel
    finally:
        call.destroy()
    result = answer.result
    assert answer.status == 5  # STATUS_CANCELED
    assert result.success and result.truncated and result.truncated_reason == CANCELED
    assert len(result.border.x) > 0 and result.poses_solved > 0
    assert result.seconds < 5.0, "the propagation ran on after the cancel"
    # The requirement is 0.2 s for the propagation to stop (bench/bench_actions.py
    # measures it: 79 ms median).  Here the latency also holds converting the
    # partial border to messages on a loaded CI machine (1.0 s once): a hang guard.
    assert latency < 3.0, latency


def test_a_second_goal_is_served_while_one_runs(running):
    long = ActionCall(running, goal(0.0005))  # several seconds: still running when canceled
    try:
        assert long.spin_until(lambda: len(long.feedback) > 0)
        short = ActionCall(running, goal(0.1))
        try:
            quick = short.wait(60.0)
        finally:
            short.destroy()
        assert quick.status == 4 and quick.result.success and not long.result_future.done()
        spin_until_done(running.client_executor, long.handle.cancel_goal_async(), 10.0)
        assert long.wait(30.0).result.truncated_reason == CANCELED
    finally:
        long.destroy()


def test_service_and_action_give_the_same_border(running):
    from cdpr_workspace_msgs.srv import ComputeCrossSection as Srv

    req = Srv.Request(alpha=0.05, conditions=["tension", "ground"])
    by_service = running.call(Srv, "compute_cross_section", req)
    call = ActionCall(running, goal(0.05))
    try:
        by_action = call.wait().result
    finally:
        call.destroy()
    assert by_service.border == by_action.border
    assert by_service.area == pytest.approx(by_action.area, rel=1e-12)


# -- live parameters ---------------------------------------------------------------


def set_parameters(running, **values):
    msgs = [ParameterMsg(name=k, value=Parameter(k, value=v).get_parameter_value()) for k, v in values.items()]
    response = running.call(SetParameters, "set_parameters", SetParameters.Request(parameters=msgs))
    return response.results


def ik(running, x=3.0, y=8.0, z=2.0):
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    pose.orientation.w = 1.0
    return running.call(SolveIK, "solve_ik", SolveIK.Request(pose=pose))


@pytest.fixture
def live(tmp_path):
    r = Running(name="live_workspace")  # its own name: the module's node must not answer
    yield r, tmp_path
    r.stop()


def test_live_robot_change_and_refused_bad_robot_file(live):
    running, tmp = live
    assert ik(running).robot == "MARIONET-CRANE"
    other = tmp / "other.yaml"
    other.write_text(yaml.safe_dump(robot_dict(name="OTHER-CRANE", platform={"mass": 150.0})))
    [result] = set_parameters(running, robot_file=str(other))
    assert result.successful, result.reason
    heavier = ik(running)
    assert heavier.robot == "OTHER-CRANE" and heavier.success
    # Vertical equilibrium of the 150 kg platform (fz: force on the cable at B, z up).
    assert sum(heavier.solutions[0].fz) == pytest.approx(-150.0 * 9.81, rel=1e-9)

    bad = tmp / "bad.yaml"
    bad.write_text(yaml.safe_dump(robot_dict(cable={"young_modulus": -1.0, "diameter": 0.004,
                                                    "linear_density": 0.079, "max_tension": 13734.0})))
    [result] = set_parameters(running, robot_file=str(bad))
    assert not result.successful and "robot_file" in result.reason and "young_modulus" in result.reason
    [result] = set_parameters(running, robot_file=str(tmp / "missing.yaml"))
    assert not result.successful and "does not exist" in result.reason
    still = ik(running)
    assert still.robot == "OTHER-CRANE" and still.success  # the old robot keeps serving
    assert running.node.get_parameter("robot_file").value == str(other)


def test_live_defaults_apply_and_bad_values_are_refused(live):
    running, _ = live
    results = set_parameters(running, default_alpha=0.1, frame_id="map")
    assert [r.successful for r in results] == [True, True]
    call = ActionCall(running, goal(0.0))  # alpha 0: the node's default_alpha
    try:
        assert call.wait().result.alpha == pytest.approx(0.1)
    finally:
        call.destroy()
    [bad] = set_parameters(running, default_alpha=-1.0)
    assert not bad.successful and "default_alpha" in bad.reason
    [bad] = set_parameters(running, default_conditions=["wind"])
    assert not bad.successful and "wind" in bad.reason
    [read_only] = set_parameters(running, record=True)
    assert not read_only.successful
    assert running.node.settings.default_alpha == pytest.approx(0.1)


def test_section_threads_is_a_live_parameter_checked_against_numba_pool(live):
    """section_threads reaches the cross-sections (same border on 1 thread and on
    every core), 0 means every core, and a count above numba's pool is refused
    by name while the old value keeps serving."""
    import numba

    running, _ = live
    assert running.node.settings.section_threads == 1  # the default: a core left to the fast services
    borders = []
    for value in (1, 0):
        [result] = set_parameters(running, section_threads=value)
        assert result.successful, result.reason
        call = ActionCall(running, goal(0.05))
        try:
            done = call.wait().result
        finally:
            call.destroy()
        assert done.success, done.message
        borders.append(sorted(zip(done.border.x, done.border.y, done.border.inside, done.border.condition)))
    assert running.node.settings.section_threads == numba.config.NUMBA_NUM_THREADS
    assert borders[0] == borders[1]
    [bad] = set_parameters(running, section_threads=numba.config.NUMBA_NUM_THREADS + 1)
    assert not bad.successful and "section_threads" in bad.reason and "numba's pool" in bad.reason
    [bad] = set_parameters(running, section_threads=-1)
    assert not bad.successful and "section_threads: got -1" in bad.reason
    assert running.node.settings.section_threads == numba.config.NUMBA_NUM_THREADS


def test_diagnostics_report_robot_and_requests(running):
    received: list[DiagnosticArray] = []
    sub = running.client_node.create_subscription(DiagnosticArray, "/diagnostics", received.append, 10)
    try:
        ik(running)
        assert running.wait_for(lambda: any(int(_values(m)["requests_served"]) > 0 for m in received), 5.0)
    finally:
        running.client_node.destroy_subscription(sub)
    values = _values(received[-1])
    assert values["robot"] == "MARIONET-CRANE" and values["recording"] == "false"
    assert received[-1].status[0].name == "cdpr_workspace: /cdpr_workspace"


def _values(msg: DiagnosticArray) -> dict:
    return {kv.key: kv.value for kv in msg.status[0].values}


# -- the executable, with the arguments of launch/workspace.launch.py --------------


def test_node_executable_takes_what_launch_passes(tmp_path):
    """launch_ros's Node(namespace=, name=, parameters=[file, dict], arguments=[...])
    runs: exe <arguments> --ros-args -r __node:=NAME -r __ns:=NS --params-file FILE
    --params-file <dict written to a temporary file>."""
    assert NODE_EXE.is_file(), NODE_EXE
    overrides = tmp_path / "launch_params.yaml"
    overrides.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "robot_file": "", "record": True, "bag_directory": str(tmp_path / "bags"), "default_alpha": 0.05}}}))
    command = [str(NODE_EXE), "--ros-args", "--log-level", "debug", "--ros-args", "-r", "__node:=cdpr_workspace",
               "-r", "__ns:=/crane1", "--params-file", str(ROOT / "config" / "cdpr_workspace.yaml"),
               "--params-file", str(overrides), "-p", "frame_id:=map"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    running = Running.client_only()
    try:
        received: list[PointCloud2] = []
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        running.client_node.create_subscription(PointCloud2, "/crane1/cdpr_workspace/border", received.append,
                                                latched)
        response = running.call_raw(SolveIK, "/crane1/cdpr_workspace/solve_ik",
                                    SolveIK.Request(pose=ik_pose()), timeout=60.0)
        assert response.success and response.robot == "MARIONET-CRANE"
        # config/cdpr_workspace.yaml computes the start-up section; -p set the frame.
        assert running.wait_for(lambda: received, 60.0)
        assert received[0].header.frame_id == "map"
    finally:
        running.stop()
        process.terminate()
        out, _ = process.communicate(timeout=30)
    assert process.returncode == 0, out
    assert "[DEBUG]" in out  # --log-level debug reached the node's logger
    bags = list((tmp_path / "bags").glob("*_????_??_??-??_??_??/metadata.yaml"))
    assert len(bags) == 1 and "/crane1/cdpr_workspace/border" in bags[0].read_text()


def test_bad_ros_arguments_are_one_line_and_exit_2():
    done = subprocess.run([str(NODE_EXE), "--ros-args", "-r", "not a rule"], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    # rcl logs one [ERROR] line of its own; ours names the arguments.
    assert done.stderr.strip().splitlines()[-1].startswith("cdpr-workspace: error: --ros-args: cannot parse")


def ik_pose() -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = 3.0, 8.0, 2.0
    pose.orientation.w = 1.0
    return pose


def test_call_section_leaves_unset_options_to_the_node_and_shows_progress():
    from test.support.processes import cli_json

    running = Running({"default_alpha": 0.1, "max_poses": 400, "default_conditions": ["ground"]},
                      name="defaults_workspace")
    try:
        code, out, err = cli_json("call", "section", "--node", "/defaults_workspace", "--polygon-tolerance", "0")
        assert code == 0, err
        assert out["alpha"] == pytest.approx(0.1) and out["conditions"] == ["singular", "no_solution", "ground"]
        assert out["stats"]["truncated"] and "pose budget of 400" in out["stats"]["truncated_reason"]
        assert "cdpr-workspace: start: 0 poses solved" in err  # the action's feedback
        code, out, err = cli_json("call", "section", "--node", "/defaults_workspace", "--alpha", "0.2", "--quiet",
                              "--max-poses", "100000")
        assert code == 0 and out["alpha"] == pytest.approx(0.2) and not out["stats"]["truncated"]
        assert "poses solved," not in err
    finally:
        running.stop()


class _Lines:
    """A process's stderr, read line by line on a thread (the node's log)."""

    def __init__(self, stream):
        self.lines: list[str] = []
        self._thread = threading.Thread(target=lambda: self.lines.extend(stream), daemon=True)
        self._thread.start()

    def wait_for(self, needle: str, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(needle in line for line in self.lines):
                return True
            time.sleep(0.05)
        return False

    def text(self) -> str:
        self._thread.join(timeout=5.0)
        return "".join(self.lines)


def _long_section_under_way(cli, tmp_path, name: str):
    """A node and a client whose 0.1 mm section (7 s offline, longer in the node)
    the node has started computing: it logs so before the first wave."""
    node = subprocess.Popen([*cli, "serve", "--record", str(tmp_path), "--ros-args", "-r", f"__node:={name}"],
                            stderr=subprocess.PIPE, text=True)
    log = _Lines(node.stderr)
    # The client starts once the node is up, so its 10 s of discovery are not
    # spent on the node's start-up (a loaded machine took longer than that).
    if not log.wait_for("]: serving ", 90.0):
        node.kill()
        pytest.fail(f"the node did not start: {log.text()}")
    client = subprocess.Popen([*cli, "call", "section", "--node", f"/{name}", "--alpha", "0.0001",
                               "--max-poses", "6000000", "--quiet", "--polygon-tolerance", "0"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return node, log, client


def test_shutdown_cancels_running_work_and_answers_its_client(tmp_path):
    """SIGTERM while a long cross-section computes: the section stops at its next
    wave, the waiting client is told, the bag closes and the process exits
    cleanly within a second or two (it used to wait for the section's end)."""
    cli = [sys.executable, "-m", "cdpr_workspace.cli"]
    node = client = None
    try:
        node, log, client = _long_section_under_way(cli, tmp_path, "stopping")
        assert log.wait_for("alpha = 0.0001 m: computing", 60.0), log.text()
        time.sleep(1.0)
        t0 = time.monotonic()
        node.send_signal(signal.SIGTERM)
        node.wait(timeout=30)
        took = time.monotonic() - t0
        out, client_err = client.communicate(timeout=30)
    finally:
        for p in (node, client):
            if p is not None and p.poll() is None:
                p.kill()
    err = log.text()
    assert node.returncode == 0, err
    assert "never retrieved" not in err and "Traceback" not in err
    assert took < 3.0, took  # requirement 1 s; margin for a loaded machine
    assert client.returncode == 2 and "shutting down" in client_err, client_err
    (bag,) = tmp_path.glob("*_????_??_??-??_??_??")
    assert (bag / "metadata.yaml").exists()


def test_a_client_whose_node_dies_says_so_instead_of_waiting_for_its_timeout(tmp_path):
    """A node killed (no answer possible) while a section computes: the waiting
    client sees its server leave the graph and ends then, not after its 120 s
    timeout.  A killed process says no goodbye: the graph drops it when its DDS
    lease ends (21.6 s measured here with Fast DDS; a stopped node: at once)."""
    cli = [sys.executable, "-m", "cdpr_workspace.cli"]
    node = client = None
    try:
        node, log, client = _long_section_under_way(cli, tmp_path, "dying")
        assert log.wait_for("alpha = 0.0001 m: computing", 60.0), log.text()
        node.kill()
        t0 = time.monotonic()
        out, client_err = client.communicate(timeout=100)
        took = time.monotonic() - t0
    finally:
        for p in (node, client):
            if p is not None and p.poll() is None:
                p.kill()
    assert client.returncode == 2 and "the node went away before answering" in client_err, client_err
    assert took < 60.0, took  # the lease, GONE_AFTER (1.5 s) and a loaded machine; the timeout is 120 s
    assert "Traceback" not in client_err


@pytest.mark.parametrize("body,needle", [
    ("robot_fle: x.yaml", "robot_fle: unknown parameter in"),
    ("robot_fle: x.yaml", "did you mean 'robot_file'?"),
    ("default_alpha: 1", "expecting type 'DOUBLE'"),
    ("max_poses: 1.0e+20", "expecting type 'INTEGER'"),
    ("default_conditions: []", "got an empty list, which ROS cannot type"),
    ("time_budget: .nan", "time_budget: got nan, expected >= 0"),
    ("time_budget: -5.0", "time_budget: got -5.0, expected >= 0"),
    ("robot_file: /no/such.yaml", "robot_file: robot file: '/no/such.yaml' does not exist"),
])
def test_bad_parameter_files_stop_the_node_with_one_line(tmp_path, body, needle):
    params = tmp_path / "params.yaml"
    params.write_text(f"/**/cdpr_workspace:\n  ros__parameters:\n    {body}\n")
    done = subprocess.run([sys.executable, "-m", "cdpr_workspace.cli", "serve", "--params", str(params)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("cdpr-workspace: error: ") and needle in last, done.stderr


def test_parameter_file_problems_name_the_file(tmp_path):
    for arg, needle in ((str(tmp_path), "is a directory"), ("/dev/null", "not a regular file")):
        done = subprocess.run([sys.executable, "-m", "cdpr_workspace.cli", "serve", "--params", arg],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and needle in done.stderr, done.stderr
    done = subprocess.run([str(NODE_EXE), "--ros-args", "-p", "frame_di:=map"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "frame_di: unknown parameter in -p; did you mean 'frame_id'?" in done.stderr


def test_sections_past_the_queue_are_refused_and_fast_services_stay_fast():
    """2 sections compute and 4 wait (long_work.py); the 7th goal is rejected at
    once and the service answers 'busy'; check_pose is answered meanwhile."""
    from cdpr_workspace.ros.long_work import QUEUE, WORKERS
    from cdpr_workspace_msgs.srv import CheckPose, ComputeCrossSection as Srv

    running = Running(name="busy_workspace")
    try:
        client = ActionClient(running.client_node, ComputeCrossSection, "/busy_workspace/compute_cross_section",
                              **action_services(CLIENT_QOS))
        assert client.wait_for_server(timeout_sec=10.0)
        handles = []
        for _ in range(WORKERS + QUEUE + 1):
            sent = client.send_goal_async(goal(0.002))
            spin_until_done(running.client_executor, sent, 10.0)
            handles.append(sent.result())
        assert [h.accepted for h in handles] == [True] * (WORKERS + QUEUE) + [False]
        busy = running.call(Srv, "compute_cross_section", Srv.Request(alpha=0.05))
        assert not busy.success and busy.message.startswith("busy:")
        results = [h.get_result_async() for h in handles[:-1]]
        t0 = time.monotonic()
        check = running.call(CheckPose, "check_pose", CheckPose.Request(pose=ik_pose()))
        waited = time.monotonic() - t0
        assert check.reachable and not all(r.done() for r in results)
        assert waited < 5.0, waited  # it used to wait for the sections (8.4 s with 6 queued)
        for h in handles[:-1]:
            spin_until_done(running.client_executor, h.cancel_goal_async(), 10.0)
        for r in results:
            spin_until_done(running.client_executor, r, 60.0)
            assert r.done()
        client.destroy()
    finally:
        running.stop()


def test_a_robot_file_changed_on_disk_and_a_second_node_of_the_same_name_are_reported(tmp_path):
    robot_file = tmp_path / "crane.yaml"
    robot_file.write_text(yaml.safe_dump(robot_dict(name="WATCHED")))
    first = Running({"robot_file": str(robot_file)}, name="watched_workspace")
    second = None
    try:
        first.node.watch()
        assert first.node.watch_warnings == []
        robot_file.write_text(yaml.safe_dump(robot_dict(name="EDITED")))
        os.utime(robot_file, ns=(time.time_ns() + 10**9, time.time_ns() + 10**9))
        first.node.watch()
        assert any("changed on disk" in w for w in first.node.watch_warnings)
        assert ik(first).robot == "WATCHED"  # still the robot it loaded
        [result] = set_parameters(first, robot_file=str(robot_file))  # set again: loaded again
        assert result.successful and ik(first).robot == "EDITED"
        first.node.watch()
        assert not any("changed on disk" in w for w in first.node.watch_warnings)
        second = Running(name="watched_workspace")
        assert first.wait_for(lambda: (first.node.watch() or True) and any(
            "2 nodes named /watched_workspace" in w for w in first.node.watch_warnings), 10.0)
    finally:
        if second is not None:
            second.stop()
        first.stop()


def test_a_server_that_stops_without_answering_ends_the_call_within_seconds():
    """The race a stopping node can lose: its server leaves (cleanly) with the
    request unanswered.  The client notices the server gone (client.GONE_AFTER)
    instead of waiting for its timeout.  The server here is the test's own, whose
    callback blocks until the server is destroyed."""
    from cdpr_workspace.ros.client import GONE_AFTER

    import rclpy

    context = Context()
    rclpy.init(context=context)
    server_node = Node("vanishing", context=context)
    entered, release = threading.Event(), threading.Event()

    def never_answers(request, response):
        entered.set()
        release.wait(60.0)
        return response

    server_node.create_service(SolveIK, "/vanishing/solve_ik", never_answers, qos_profile=CLIENT_QOS)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(server_node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    client = subprocess.Popen([sys.executable, "-m", "cdpr_workspace.cli", "call", "ik", "--node", "/vanishing",
                               "--position", "3", "8", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    try:
        assert entered.wait(60.0), "the client's request never arrived"
        server_node.destroy_node()  # the server leaves the graph, the request unanswered
        t0 = time.monotonic()
        _, err = client.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        release.set()
        if client.poll() is None:
            client.kill()
        executor.shutdown(timeout_sec=5.0)
        rclpy.try_shutdown(context=context)
    assert client.returncode == 2 and "the node went away before answering" in err, err
    assert GONE_AFTER <= took < 15.0, took  # the --timeout is 120 s
