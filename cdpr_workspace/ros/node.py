"""The ``cdpr_workspace`` node: IK, cross-section and reachability services over
the pure core, the border as PointCloud2 and markers, bags of what it publishes.

Callbacks convert messages and call the core; nothing is computed here.  All
services share a reentrant callback group and the node is spun by a
multi-threaded executor, so a long cross-section does not hold up IK and
reachability calls (the compiled kernels release the GIL).
"""

from __future__ import annotations

import math
import signal
import threading
import time
import traceback
from datetime import datetime
from pathlib import Path

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from cdpr_workspace_msgs.srv import CheckPose, ComputeCrossSection, SolveIK

from .. import conditions as cond
from ..border import SectionError, cross_section
from ..ik import solve_ik
from ..pose import PoseError, matrix_to_rpy
from ..reach import check_pose
from ..robot import ConfigError, load_robot
from . import convert
from .bag import BagError, BagWriter, qos_dict

NODE_NAME = "cdpr_workspace"

#: Latched: a late subscriber gets the latest section.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: (name, default, description) of the node's parameters.
PARAMETERS = (
    ("robot_file", "", "robot YAML file; empty: the built-in MARIONET-CRANE"),
    ("frame_id", "world", "frame of the published border (REP 103: metres, z up)"),
    ("default_alpha", 0.05, "grid step [m] of requests that give alpha = 0"),
    ("default_conditions", ["tension", "ground"],
     "optional outside conditions of requests that name none: " + ", ".join(cond.OPTIONAL)),
    ("max_poses", 500_000, "pose budget of requests that give max_poses = 0"),
    ("time_budget", 0.0, "compute budget [s] of requests that give 0; 0: none"),
    ("record", False, "record every published border to a bag"),
    ("bag_directory", "bags", "directory under which each run's bag is created"),
    ("compute_on_start", False, "compute and publish the robot file's cross-section on start"),
)

# A check_pose seed from the previous answer is used only this close to it [m, rad].
SEED_DISTANCE = 0.25


class NodeSetupError(RuntimeError):
    """The node cannot start (bad robot file, parameter or bag directory)."""


class WorkspaceNode(Node):
    def __init__(self, *, record_directory: str | None = None, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        types = {str: ParameterType.PARAMETER_STRING, float: ParameterType.PARAMETER_DOUBLE,
                 int: ParameterType.PARAMETER_INTEGER, bool: ParameterType.PARAMETER_BOOL,
                 list: ParameterType.PARAMETER_STRING_ARRAY}
        for name, default, description in PARAMETERS:
            self.declare_parameter(name, default, ParameterDescriptor(
                name=name, type=types[type(default)], description=description, read_only=True))
        p = {name: self.get_parameter(name).value for name, _, _ in PARAMETERS}
        if record_directory is not None:
            p["record"], p["bag_directory"] = True, record_directory
        try:
            self.robot = load_robot(p["robot_file"] or None)
        except ConfigError as error:
            raise NodeSetupError(f"parameter robot_file: {error}") from None
        self.frame_id = p["frame_id"]
        self.default_alpha = float(p["default_alpha"])
        self.max_poses = int(p["max_poses"])
        self.time_budget = float(p["time_budget"]) or None
        if not (self.default_alpha > 0 and math.isfinite(self.default_alpha)):
            raise NodeSetupError(f"parameter default_alpha: got {self.default_alpha!r}, expected a positive step (m)")
        if self.max_poses < 1:
            raise NodeSetupError(f"parameter max_poses: got {self.max_poses!r}, expected a positive integer")
        try:
            self.default_conditions = convert.condition_names(p["default_conditions"], ())
        except convert.RequestError as error:
            raise NodeSetupError(f"parameter default_conditions: {error}") from None

        group = ReentrantCallbackGroup()
        self.border_pub = self.create_publisher(PointCloud2, "~/border", LATCHED, callback_group=group)
        self.marker_pub = self.create_publisher(MarkerArray, "~/border_markers", LATCHED, callback_group=group)
        self.create_service(SolveIK, "~/solve_ik", self._solve_ik, callback_group=group)
        self.create_service(CheckPose, "~/check_pose", self._check_pose, callback_group=group)
        self.create_service(ComputeCrossSection, "~/compute_cross_section", self._compute_cross_section,
                            callback_group=group)
        self._seed_lock = threading.Lock()
        self._seed: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._publish_lock = threading.Lock()
        self.bag: BagWriter | None = None
        if p["record"]:
            self.bag = self._open_bag(Path(p["bag_directory"]))
        self.get_logger().info(
            f"serving {self.robot.name} ({self.robot.source}); services ~/solve_ik, ~/check_pose, "
            f"~/compute_cross_section; border on {self.border_pub.topic_name}"
            + (f"; recording to {self.bag.directory}" if self.bag else "")
        )
        if p["compute_on_start"]:
            self._start_timer = self.create_timer(0.0, self._compute_on_start, callback_group=group)

    # -- recording -------------------------------------------------------------

    def _open_bag(self, parent: Path) -> BagWriter:
        name = datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        directory, k = parent / name, 1
        while directory.exists():
            directory, k = parent / f"{name}_{k}", k + 1
        try:
            bag = BagWriter(directory)
        except (OSError, BagError) as error:
            raise NodeSetupError(f"parameter bag_directory: cannot create a bag in {str(parent)!r} ({error})") from None
        for pub, type_name in ((self.border_pub, "sensor_msgs/msg/PointCloud2"),
                               (self.marker_pub, "visualization_msgs/msg/MarkerArray")):
            bag.add_topic(pub.topic_name, type_name, [qos_dict(LATCHED)])
        return bag

    def close(self) -> None:
        """Finalise the bag (idempotent); called on shutdown."""
        if self.bag is not None and not self.bag.closed:
            self.bag.close()
            self.get_logger().info(f"bag {self.bag.directory} closed, {self.bag.message_count} messages")

    # -- services --------------------------------------------------------------

    def _refuse(self, response, error: Exception):
        response.success = False
        response.message = str(error)
        self.get_logger().warning(f"request refused: {error}")
        return response

    def _internal_message(self, error: Exception) -> str:
        """Log an unexpected exception with its traceback; the one-line answer."""
        self.get_logger().error("internal error: " + "".join(traceback.format_exception(error)))
        return f"internal error: {type(error).__name__}: {error}"

    def _internal(self, response, error: Exception):
        response.success = False
        response.message = self._internal_message(error)
        return response

    def _solve_ik(self, request, response):
        response.robot = self.robot.name
        try:
            position, rotation = convert.pose_from_msg(request.pose)
            solutions = solve_ik(self.robot, position, rotation, all_solutions=request.all_solutions)
        except (convert.RequestError, PoseError) as error:
            return self._refuse(response, error)
        except Exception as error:  # never let a request take the node down
            return self._internal(response, error)
        response.success = True
        response.solutions = [convert.ik_solution_msg(s) for s in solutions]
        response.flags = [",".join(s.flags) for s in solutions]
        response.message = f"{len(solutions)} solution(s)" if solutions else "no IK solution reached"
        return response

    def _check_pose(self, request, response):
        try:
            position, rotation = convert.pose_from_msg(request.pose)
            names = convert.condition_names(request.conditions, self.default_conditions)
            seed = self._nearby_seed(position, rotation)
            result = check_pose(self.robot, position, rotation, names, seed=seed)
        except (convert.RequestError, PoseError) as error:
            response.reachable = False
            response.condition = "invalid_request"
            response.message = str(error)
            return response
        except Exception as error:
            response.reachable, response.condition = False, "invalid_request"
            response.message = self._internal_message(error)
            return response
        if result.solution is not None:
            with self._seed_lock:
                self._seed = (position, rotation, result.solution.unknowns)
        response.reachable = result.reachable
        response.condition = result.condition
        response.message = "reachable" if result.reachable else "out: " + ", ".join(result.violated)
        response.solution = convert.ik_solution_msg(result.solution)
        return response

    def _nearby_seed(self, position, rotation):
        with self._seed_lock:
            if self._seed is None:
                return None
            p, r, y = self._seed
        if np.linalg.norm(p - position) < SEED_DISTANCE and np.abs(r - rotation).max() < SEED_DISTANCE:
            return y
        return None

    def _compute_cross_section(self, request, response):
        try:
            section_request = convert.section_request_from_msg(
                request, self.robot, alpha=self.default_alpha, conditions=self.default_conditions,
                max_poses=self.max_poses, time_budget=self.time_budget)
            section = cross_section(self.robot, section_request)
        except (convert.RequestError, SectionError, PoseError) as error:
            return self._refuse(response, error)
        except Exception as error:
            return self._internal(response, error)
        convert.fill_section_response(response, section)
        response.robot = self.robot.name
        response.altitude = section.altitude
        response.alpha = section.alpha
        response.rpy = list(section.rpy)
        response.start_x, response.start_y = section.start
        response.applied_conditions = list(section.conditions)
        try:
            self.publish(section)
        except Exception as error:  # the answer is computed: return it all the same
            self.get_logger().error(f"publishing the border failed: {error}")
        self.get_logger().info(response.message)
        return response

    def _compute_on_start(self):
        self.destroy_timer(self._start_timer)
        request = ComputeCrossSection.Request()
        response = self._compute_cross_section(request, ComputeCrossSection.Response())
        if not response.success:
            self.get_logger().error(f"start-up cross-section failed: {response.message}")
            return
        self.get_logger().info(
            f"start-up cross-section ({', '.join(response.applied_conditions)}): {response.message}; "
            "per cable max tension at winch [N]: "
            + ", ".join(f"{v:.0f}" for v in response.max_tension_at_winch)
            + "; max rest length [m]: " + ", ".join(f"{v:.2f}" for v in response.max_rest_length)
        )

    # -- publishing ------------------------------------------------------------

    def publish(self, section) -> None:
        """Publish the border cloud and markers, and record them."""
        stamp = self.get_clock().now().to_msg()
        cloud = convert.point_cloud(section, self.frame_id, stamp)
        marks = convert.markers(section, self.frame_id, stamp)
        with self._publish_lock:
            self.border_pub.publish(cloud)
            self.marker_pub.publish(marks)
            if self.bag is not None and not self.bag.closed:
                now = time.time_ns()
                self.bag.write(self.border_pub.topic_name, serialize_message(cloud), now)
                self.bag.write(self.marker_pub.topic_name, serialize_message(marks), now)


def ros_args(params_file: str | None) -> list[str] | None:
    return ["--ros-args", "--params-file", params_file] if params_file else None


def serve(params_file: str | None = None, record_directory: str | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; the bag is closed on the way out."""
    if params_file is not None and not Path(params_file).is_file():
        raise NodeSetupError(f"--params: {params_file!r} does not exist")
    rclpy.init(args=ros_args(params_file), signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        node = WorkspaceNode(record_directory=record_directory)
        executor.add_node(node)
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        node.get_logger().info("shutting down")
    finally:
        if node is not None:
            node.close()
        executor.shutdown(timeout_sec=5.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0
