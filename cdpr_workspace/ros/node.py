"""The ``cdpr_workspace`` node: wires the services, the cross-section action,
the live parameters, the diagnostics, the latched border and its bag.

Nothing is computed here: callbacks (``services.py``, ``actions.py``) convert
messages and call the core.  Cross-sections compute on their own bounded pool
(``long_work.py``), so the executor (single-threaded by default, see
:func:`make_executor`) is free for IK, reachability and parameter requests.

Executables: ``workspace_node`` (``ros2 run cdpr_workspace workspace_node
--ros-args ...``) and ``cdpr-workspace serve [--params F] [--record DIR]
[--ros-args ...]`` both run :func:`serve` (see cli.py).
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import threading
import time
import traceback
from datetime import datetime
from pathlib import Path

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from ..errors import InputError, OperationError
from ..report import documents
from ..report.pipeline import run_section
from ..section.border import PROGRESS_INTERVAL
from . import convert
from .actions import SectionAction
from .atlas_action import AtlasAction
from .bag import BagError, BagWriter, new_bag_directory, qos_dict
from .diagnostics import Diagnostics
from .long_work import LongWork
from .services import Services
from .settings import LIVE, PARAMETERS, Settings, SettingsError, check_parameter_files, cluster_policy, settings_from
from .stream import Stream

NODE_NAME = "cdpr_workspace"

#: Latched: a late subscriber gets the latest section.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

_TYPES = {str: ParameterType.PARAMETER_STRING, float: ParameterType.PARAMETER_DOUBLE,
          int: ParameterType.PARAMETER_INTEGER, bool: ParameterType.PARAMETER_BOOL,
          list: ParameterType.PARAMETER_STRING_ARRAY}


#: Longest wait on shutdown for running sections to stop and answer [s].
SHUTDOWN_WAIT = 1.0


class NodeSetupError(OperationError):
    """The node cannot start (bad robot file, parameter, ROS argument or bag directory)."""


class WorkspaceNode(Node):
    def __init__(self, *, record_directory: str | None = None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        for p in PARAMETERS:
            try:
                self.declare_parameter(p.name, p.default, ParameterDescriptor(
                    name=p.name, type=_TYPES[type(p.default)], read_only=not p.live,
                    description=p.description + ("" if p.live else " (read at start-up only)")))
            except InvalidParameterTypeException as error:
                raise NodeSetupError(f"parameter {p.name}: {error}") from None
        values = {}
        for p in PARAMETERS:
            try:
                values[p.name] = self.get_parameter(p.name).value
            except ParameterUninitializedException:  # an empty list in a params file has no type
                raise NodeSetupError(f"parameter {p.name}: got an empty list, which ROS cannot type; give the "
                                     "names, or [''] for none") from None
        try:
            self.settings: Settings = settings_from(values)
            #: Which Dask clusters atlas goals may use (read-only parameters).
            self.cluster_policy = cluster_policy(values)
        except SettingsError as error:
            raise NodeSetupError(str(error)) from None
        self._settings_lock = threading.Lock()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._counts = {"served": 0, "refused": 0, "internal": 0, "running": 0, "last_section_seconds": 0.0,
                        "stream_dropped": 0, "orphaned": 0}
        self._counts_lock = threading.Lock()
        #: Set on SIGINT/SIGTERM/SIGHUP: running sections stop at their next wave.
        self.shutting_down = threading.Event()
        self.watch_warnings: list[str] = []
        self._robot_file_state = None

        self.long_work = LongWork(self)
        group = ReentrantCallbackGroup()
        self.border_pub = self.create_publisher(PointCloud2, "~/border", LATCHED, callback_group=group)
        self.marker_pub = self.create_publisher(MarkerArray, "~/border_markers", LATCHED, callback_group=group)
        self.service_handlers = Services(self, group)
        self.stream = Stream(self)  # its own node and executor thread (stream.py)
        self.section_action = SectionAction(self, group)
        self.atlas_border_pub = self.create_publisher(PointCloud2, "~/atlas_border", LATCHED,
                                                      callback_group=group)
        self.atlas_marker_pub = self.create_publisher(MarkerArray, "~/atlas_markers", LATCHED,
                                                      callback_group=group)
        self.atlas_action = AtlasAction(self, group)
        self.diagnostics = Diagnostics(self, group)
        self._publish_lock = threading.Lock()
        self.record_asked = bool(values["record"]) or record_directory is not None
        self.bag: BagWriter | None = None
        if self.record_asked:
            self.bag = self._open_bag(Path(record_directory or values["bag_directory"]))
        robot = self.settings.robot
        if values["warm_up"]:
            self._warm_up()
        self.get_logger().info(
            f"serving {robot.name} ({robot.source}); services ~/solve_ik, ~/check_pose, ~/check_path, "
            f"~/solve_fk, ~/compute_cross_section, actions ~/compute_cross_section, ~/compute_atlas; streaming ~/query -> "
            f"~/reachability, ~/cable_setpoints; border on {self.border_pub.topic_name}"
            + (f"; recording to {self.bag.directory}" if self.bag else "")
        )
        if values["compute_on_start"]:
            self._start_timer = self.create_timer(0.0, self._compute_on_start, callback_group=group)

    def _warm_up(self) -> None:
        """Every compiled path once, before the first request (warmup.py); a
        warning when numba had to compile (its cache was not filled)."""
        from ..warmup import warm_up

        settings = self.settings
        self.get_logger().info("warming up the compiled kernels ...")
        done = warm_up(settings.robot, settings.seeds, settings.default_conditions,
                       threads=tuple(sorted({1, settings.section_threads})))
        (self.get_logger().warning if done.compiled else self.get_logger().info)(done.summary())

    # -- live parameters -------------------------------------------------------

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Validate a change as a whole (a new robot file is loaded first); apply it
        only when valid, else the old settings keep serving."""
        with self._settings_lock:
            current = self.settings
            values = {name: getattr(current, name) for name in LIVE if name != "default_conditions"}
            values["default_conditions"] = list(current.default_conditions)
            values["time_budget"] = current.time_budget or 0.0
            for p in parameters:
                if p.name in LIVE:
                    values[p.name] = p.value
            try:
                new = settings_from(values, current, reload_robot=any(p.name == "robot_file" for p in parameters))
            except SettingsError as error:
                self.get_logger().warning(f"parameter change refused: {error}")
                return SetParametersResult(successful=False, reason=str(error))
            self.settings = new
        if new.robot is not current.robot:
            self.stream.reset()
            self._robot_file_state = None  # watched afresh from the file just loaded
            self.get_logger().info(f"robot changed: now serving {new.robot.name} ({new.robot.source}); "
                                   "sections already running finish on the previous robot")
        return SetParametersResult(successful=True)

    # -- watches (run by the diagnostics timer) --------------------------------

    def watch(self) -> None:
        """Robot file changed or deleted on disk; another node of our name."""
        warnings = []
        robot = self.settings.robot
        try:
            info = os.stat(robot.source)
            state = (robot.source, info.st_mtime_ns, info.st_size)
        except OSError:
            state = (robot.source, None, None)
        if self._robot_file_state is None or self._robot_file_state[0] != robot.source:
            self._robot_file_state = state
        elif state != self._robot_file_state:
            what = "was deleted" if state[1] is None else "changed on disk"
            warnings.append(f"robot file {robot.source} {what}; still serving the robot loaded from it (set "
                            "robot_file again to load the new one)")
        name, namespace = self.get_name(), self.get_namespace()
        same = sum(1 for n, ns in self.get_node_names_and_namespaces() if n == name and ns == namespace)
        if same > 1:
            warnings.append(f"{same} nodes named {self.get_fully_qualified_name()} on this ROS domain: calls "
                            "may reach any of them")
        for text in warnings:
            if text not in self.watch_warnings:
                self.get_logger().warning(text)
        self.watch_warnings = warnings

    # -- bookkeeping -----------------------------------------------------------

    def count(self, key: str, delta: int = 1) -> None:
        with self._counts_lock:
            self._counts[key] += delta

    def counters(self) -> dict:
        with self._counts_lock:
            return dict(self._counts)

    def refuse(self, response, error: Exception):
        self.count("refused")
        response.success = False
        response.message = str(error)
        self.get_logger().warning(f"request refused: {error}")
        return response

    def internal_message(self, error: Exception) -> str:
        """Log an unexpected exception with its traceback; the one-line answer."""
        self.count("internal")
        self.get_logger().error("internal error: " + "".join(traceback.format_exception(error)))
        return f"internal error: {type(error).__name__}: {error}"

    def internal(self, response, error: Exception):
        response.success = False
        response.message = self.internal_message(error)
        return response

    # -- cross-sections (service and action) -----------------------------------

    def compute_section(self, request, response, *, progress=None, cancel=None):
        """Fill ``response`` (the service's Response or the action's Result: the same
        fields) from a request or goal; publish the border.  Returns the section,
        None when refused.  Counted in ``running`` from start to answer, so that
        shutdown waits for the answer, not only the computation."""
        self.count("running")
        try:
            return self._compute_section(request, response, progress, cancel)
        finally:
            self.count("running", -1)

    def _compute_section(self, request, response, progress, cancel):
        settings = self.settings
        robot = settings.robot
        if self.shutting_down.is_set():
            self.refuse(response, RuntimeError("the node is shutting down"))
            return None

        def stop() -> bool:
            return self.shutting_down.is_set() or (cancel is not None and cancel())

        computed = {}  # the section, once computed (the certification's feedback counts from it)
        try:
            robot = convert.robot_for(request, robot)
            section_request = convert.section_request_from_msg(
                request, robot, alpha=settings.default_alpha, conditions=settings.default_conditions,
                max_poses=settings.max_poses, time_budget=settings.time_budget, threads=settings.section_threads)
            self.get_logger().info(f"cross-section of {robot.name} at z = {section_request.altitude:g} m, "
                                   f"alpha = {section_request.alpha:g} m: computing")
            # The one pipeline of the command line too; the certifications on this thread (one core).
            run = run_section(
                robot, section_request, certify=bool(getattr(request, "certify", False)),
                cells=bool(getattr(request, "certify_cells", False)), depth=int(getattr(request, "certify_depth", 0)),
                vertices=bool(request.with_json), progress=progress, cancel=stop,
                on_section=lambda section: computed.setdefault("section", section),
                certify_progress=self._certify_progress(computed, progress, "certify"),
                cells_progress=self._certify_progress(computed, progress, "certify_cells"))
        except InputError as error:
            if "section" in computed:
                self.internal(response, error)
                return computed["section"]
            self.refuse(response, error)
            return None
        except Exception as error:  # in the certification, the section is returned all the same
            self.internal(response, error)
            return computed.get("section")
        section, certificates, cells = run.section, run.certificates, run.cells
        if run.canceled and self.shutting_down.is_set():
            # The answer, at once: no border points to convert on the way out.
            response.success = False
            response.message = (f"the node is shutting down: the cross-section was canceled after "
                                f"{section.stats['poses_solved']} poses solved")
            return section
        canceled = run.canceled
        self.count("served")
        with self._counts_lock:
            self._counts["last_section_seconds"] = float(section.stats["seconds"])
        convert.fill_section_response(response, section, certificates, cells)
        if run.cells_skipped:
            response.message += f"; {run.cells_skipped}"
        if request.with_json:
            response.json = documents.dumps(run.document(), compact=True)
        response.robot = robot.name
        response.altitude = section.altitude
        response.alpha = section.alpha
        response.rpy = list(section.rpy)
        response.start_x, response.start_y = section.start
        response.applied_conditions = list(section.conditions)
        if canceled:
            # A canceled section goes to its client only: the latched ~/border keeps
            # the last complete one, and the answer is not held up by publishing.
            self.get_logger().info(f"canceled: {response.message}")
            return section
        try:
            self.publish(section, settings.frame_id)
        except Exception as error:  # the answer is computed: return it all the same
            self.get_logger().error(f"publishing the border failed: {error}")
        self.get_logger().info(response.message)
        return section

    @staticmethod
    def _certify_progress(computed: dict, progress, phase: str):
        """The action's feedback during certification: ``phase``, at most every
        PROGRESS_INTERVAL and at the end, with the counts of ``computed``'s
        section; None without a progress callback."""
        if progress is None:
            return None
        t0 = time.perf_counter()
        last = [-1.0]

        def report(done: int, total: int) -> None:
            now = time.perf_counter()
            if done < total and now - last[0] < PROGRESS_INTERVAL:
                return
            last[0] = now
            stats = computed["section"].stats
            progress({"phase": phase, "poses_solved": stats["poses_solved"],
                      "border_poses": stats["border_poses"], "newton_iterations": stats["newton_iterations"],
                      "seconds": stats["seconds"] + now - t0})
        return report

    def _compute_on_start(self):
        """The start-up section, on the long-work pool like any section: the
        executor stays free for the first requests."""
        self.destroy_timer(self._start_timer)
        self.long_work.submit(self._start_up_section)

    def _start_up_section(self):
        try:
            self._run_start_up_section()
        except Exception as error:  # on the pool: nobody awaits it, so say it here
            self.get_logger().error(self.internal_message(error))

    def _run_start_up_section(self):
        from cdpr_workspace_msgs.srv import ComputeCrossSection

        response = ComputeCrossSection.Response()
        if self.compute_section(ComputeCrossSection.Request(), response) is None:
            self.get_logger().error(f"start-up cross-section failed: {response.message}")
            return
        self.get_logger().info(
            f"start-up cross-section ({', '.join(response.applied_conditions)}): {response.message}; "
            "per cable max tension at winch [N]: "
            + ", ".join(f"{v:.0f}" for v in response.max_tension_at_winch)
            + "; max rest length [m]: " + ", ".join(f"{v:.2f}" for v in response.max_rest_length)
        )

    # -- publishing and recording ----------------------------------------------

    def _open_bag(self, parent: Path) -> BagWriter:
        # After the node's full name, as rosbag2 names a bag after its time:
        # two robots recording into one directory get bags that say whose they are.
        name = self.get_fully_qualified_name().strip("/").replace("/", "_") + datetime.now().strftime(
            "_%Y_%m_%d-%H_%M_%S")
        try:
            bag = BagWriter(new_bag_directory(parent, name))
        except (OSError, BagError) as error:
            raise NodeSetupError(f"parameter bag_directory: cannot create a bag in {str(parent)!r} ({error})") from None
        for pub, type_name in ((self.border_pub, "sensor_msgs/msg/PointCloud2"),
                               (self.marker_pub, "visualization_msgs/msg/MarkerArray"),
                               (self.atlas_border_pub, "sensor_msgs/msg/PointCloud2"),
                               (self.atlas_marker_pub, "visualization_msgs/msg/MarkerArray")):
            bag.add_topic(pub.topic_name, type_name, [qos_dict(LATCHED)])
        return bag

    def publish(self, section, frame_id: str | None = None) -> None:
        """Publish the border cloud and markers, and record them."""
        frame_id = frame_id or self.settings.frame_id
        stamp = self.get_clock().now().to_msg()
        cloud = convert.point_cloud(section, frame_id, stamp)
        marks = convert.markers(section, frame_id, stamp)
        self._publish_and_record(((self.border_pub, cloud), (self.marker_pub, marks)))

    def _publish_and_record(self, messages) -> None:
        with self._publish_lock:
            for publisher, msg in messages:
                publisher.publish(msg)
            if self.bag is not None and not self.bag.closed:
                now = time.time_ns()
                try:
                    for publisher, msg in messages:
                        self.bag.write(publisher.topic_name, serialize_message(msg), now)
                    self.bag.flush()  # on disk at once: a border is worth a chunk of its own
                except BagError as error:  # once: the bag is closed from here on
                    self.get_logger().error(f"{error}; every message before stays readable")

    def publish_atlas(self, done, frame_id: str | None = None) -> None:
        """Publish an atlas's border cloud and envelope mesh, and record them."""
        from ..atlas.levels import envelope_mesh
        from .atlas_action import atlas_cloud_array

        frame_id = frame_id or self.settings.frame_id
        stamp = self.get_clock().now().to_msg()
        cloud = convert.cloud_msg(atlas_cloud_array(done), frame_id, stamp)
        marks = convert.mesh_markers(envelope_mesh(done), frame_id, stamp)
        self._publish_and_record(((self.atlas_border_pub, cloud), (self.atlas_marker_pub, marks)))

    def close(self) -> None:
        """Finalise the bag (idempotent); called on shutdown."""
        if self.bag is not None and not self.bag.closed:
            try:
                self.bag.close()
            except BagError as error:
                self.get_logger().error(str(error))
                return
            self.get_logger().info(f"bag {self.bag.directory} closed, {self.bag.message_count} messages")

    def destroy_node(self):
        self.stream.destroy()
        self.service_handlers.destroy()
        self.long_work.shutdown()
        self.section_action.destroy()
        self.atlas_action.destroy()
        return super().destroy_node()


#: Executors ``serve`` can spin the node with (environment CDPR_EXECUTOR).  Not
#: rclpy.experimental.EventsExecutor: it does not run coroutine callbacks (it
#: sends the coroutine object as the response, a TypeError), and the services
#: that wait for the long-work pool are coroutines.
EXECUTORS = ("single", "multi")


def make_executor(context):
    """The node's executor.  Default ``single``: cross-sections run on their own
    pool (long_work.py), so one thread serves the fast requests, at about half
    the latency of the 4-thread executor and with more calls per second under
    50 clients (bench/bench_latency.py and bench/bench_concurrency.py; the
    measurements are in docs/reliability.md)."""
    kind = os.environ.get("CDPR_EXECUTOR", "single")
    if kind not in EXECUTORS:
        why = (" (rclpy's EventsExecutor cannot run the coroutine callbacks of the services that wait for "
               "long work)") if kind == "events" else ""
        raise NodeSetupError(f"CDPR_EXECUTOR: got {kind!r}, expected one of {', '.join(EXECUTORS)}{why}")
    if kind == "multi":
        return MultiThreadedExecutor(num_threads=4, context=context)
    return SingleThreadedExecutor(context=context)


def _freeze_start_up_objects() -> None:
    """Exempt what start-up built from the cyclic garbage collector.

    numba's compiler, the loaded kernels, rclpy's and the messages' modules and
    the seed table live as long as the node.  Python's full collection walks every
    tracked object with the GIL held: with all of these, 60 ms, which a first
    ``solve_ik`` waited for when the start-up section's markers set one off
    (bench/bench_first_requests.py).  Frozen (``gc.freeze``), a full collection
    walks only the objects made since.
    """
    gc.collect()
    gc.freeze()


def serve(params_file: str | None = None, record_directory: str | None = None,
          ros_arguments: list[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; the bag is closed on the way out.

    ``ros_arguments``: ``--ros-args ...`` as launch passes them (namespace, remaps,
    ``-p``, ``--params-file``, ``--log-level``); ``params_file`` is appended to them.
    """
    try:
        for warning in check_parameter_files(params_file, list(ros_arguments or []), NODE_NAME):
            print(f"cdpr-workspace: warning: {warning}", file=sys.stderr)
    except SettingsError as error:
        raise NodeSetupError(str(error).replace("--params-file", "--params", 1) if params_file and
                             params_file in str(error) else str(error)) from None
    args = ["cdpr_workspace"] + list(ros_arguments or [])
    if params_file is not None:
        args += (["--ros-args"] if len(args) == 1 else []) + ["--params-file", params_file]
    context = rclpy.Context()
    try:
        rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    except Exception:  # rcl logs its own error line just before
        raise NodeSetupError(
            f"--ros-args: cannot parse {' '.join(args[1:])!r}; expected -r FROM:=TO, -p NAME:=VALUE, "
            "--params-file FILE, --log-level LEVEL") from None
    stop = threading.Event()
    # SIGHUP (a closed terminal, a dropped ssh session) ends the node like SIGINT.
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    node = None
    executor = make_executor(context)
    try:
        node = WorkspaceNode(record_directory=record_directory, context=context)
        _freeze_start_up_objects()
        executor.add_node(node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        node.get_logger().info("shutting down")
        # Running sections stop at their next wave; their clients get an answer
        # ("shutting down") before the executor goes.
        node.shutting_down.set()
        end = time.monotonic() + SHUTDOWN_WAIT
        while (node.counters()["running"] or node.long_work.in_flight) and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 0.2  # the answers on their way to the clients
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
    finally:
        if node is not None:
            node.close()
        executor.shutdown(timeout_sec=5.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0
