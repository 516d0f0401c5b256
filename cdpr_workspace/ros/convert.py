"""Conversions between ROS messages and the core's types, at the edge of the node.

Requests are validated here into the core's inputs (SI units); every problem
raises :class:`RequestError` naming the field of the request.
"""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Duration
from cdpr_workspace_msgs.msg import Border, FKSolution, IKSolution, Margins, PathViolation, Polyline
from geometry_msgs.msg import Point, Pose
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ..errors import InputError
from ..model import conditions as cond
from ..model.conditions import Limits
from ..model.pose import PoseError, matrix_to_rpy, quaternion_to_matrix, quaternions_to_matrices, rpy_to_matrix
from ..model.robot import ConfigError
from ..section.border import CrossSection, SectionRequest
from ..section.polygons import TOLERANCE as POLYGON_TOLERANCE

#: Condition codes of the ``condition`` field of the border PointCloud2.
CONDITION_CODES = cond.MESSAGE_CODES
CUSTOM_CODE = 255

#: RGBA of each condition in the marker array: the figures' colours (conditions.py).
COLOURS = {"none": cond.rgba(cond.IN_COLOUR), **{c.name: cond.rgba(c.colour) for c in cond.TABLE}}

#: Layout of one point of the border cloud: float32 x, y, z [m], uint8 status
#: (1 in, 0 out), uint8 condition (CONDITION_CODES), padded to 16 bytes.
CLOUD_DTYPE = np.dtype(
    {"names": ["x", "y", "z", "status", "condition"], "formats": ["<f4", "<f4", "<f4", "u1", "u1"],
     "offsets": [0, 4, 8, 12, 13], "itemsize": 16}
)


class RequestError(InputError):
    """A service request that cannot be served; the message names the field."""


def _finite(value: float, field: str, unit: str) -> float:
    if not math.isfinite(value):
        raise RequestError(f"{field}: got {value!r}, expected a finite number ({unit})")
    return float(value)


def pose_from_msg(pose, field: str = "pose") -> tuple[np.ndarray, np.ndarray]:
    """(position (3,) [m], rotation (3, 3)) of a geometry_msgs/Pose."""
    p, q = pose.position, pose.orientation
    x, y, z = p.x, p.y, p.z
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):  # field names formatted on error only
        for k, v in zip("xyz", (x, y, z)):
            _finite(v, f"{field}.position.{k}", "m")
    return np.array((x, y, z)), rotation_from_msg(q, f"{field}.orientation")


def rotation_from_msg(q, field: str = "orientation") -> np.ndarray:
    try:
        return quaternion_to_matrix([q.x, q.y, q.z, q.w])
    except PoseError as error:
        raise RequestError(str(error).replace("orientation", field, 1)) from None


def ik_solution_msg(solution, rotation, msg: IKSolution | None = None) -> IKSolution:
    """The IKSolution message of a solution (an empty one for None), filled into
    ``msg`` when given (a response's own field: one message fewer to build);
    ``rotation`` (3, 3): the requested orientation, a crane's solution has its own."""
    msg = IKSolution() if msg is None else msg
    if solution is None:
        return msg
    msg.rpy = [float(v) for v in (solution.rpy if solution.rpy is not None else matrix_to_rpy(rotation))]
    # float64[] fields take float64 arrays as they are (lists are checked value by
    # value); copies, so that the message never shares the solution's memory.
    msg.fx = np.array(solution.fx, dtype=np.float64)
    msg.fz = np.array(solution.fz, dtype=np.float64)
    msg.rest_length = np.array(solution.rest_length, dtype=np.float64)
    msg.tension_at_winch = np.array(solution.tension_at_winch, dtype=np.float64)
    msg.tension_at_platform = np.array(solution.tension_at_platform, dtype=np.float64)
    msg.lowest_point_z = np.array(solution.lowest_point_z, dtype=np.float64)
    msg.residual = float(solution.residual)
    msg.condition_number = float(solution.condition_number) if math.isfinite(solution.condition_number) else 1e300
    msg.iterations = int(solution.iterations)
    return msg


def seed_from_msg(msg, n_cables: int, field: str = "seed") -> np.ndarray:
    """(n, 3) unknowns (fx, fz, rest length) of an IKSolution given as a seed
    for a robot of ``n_cables`` cables."""
    counts = (len(msg.fx), len(msg.fz), len(msg.rest_length))
    if counts != (n_cables,) * 3:
        raise RequestError(f"{field}: got {counts[0]} fx, {counts[1]} fz and {counts[2]} rest_length values, "
                           f"expected {n_cables} of each (one per cable of the robot)")
    y = np.array((msg.fx, msg.fz, msg.rest_length), dtype=float)
    fx, fz, rest = y.tolist()  # checked on floats, as pose.as_position checks a position
    if not all(map(math.isfinite, fx + fz + rest)):
        raise RequestError(f"{field}: got non-finite values, expected fx, fz [N] and rest_length [m] of "
                           f"{n_cables} cables")
    if not (min(fx) > 0 and min(rest) > 0):
        raise RequestError(f"{field}: fx and rest_length must be positive (N, m); use_seed false for no seed")
    return y.T.copy()


def condition_names(names, default) -> tuple[str, ...]:
    """Request's condition names, or the node's default when empty; validated."""
    names = [str(n).strip() for n in names if str(n).strip()] or list(default)
    try:
        cond.resolve(names)
    except cond.ConditionError as error:
        raise RequestError(str(error)) from None
    return tuple(names)


def limits_from_msg(req) -> Limits:
    """The request's limits (0: the default), checked by Limits."""
    values = {name: None if getattr(req, name) == 0 else float(getattr(req, name))
              for name in ("max_tension", "min_tension", "min_rest_length", "max_rest_length")}
    try:
        return Limits(**values)
    except cond.ConditionError as error:
        negative = any(v is not None and v < 0 for v in values.values())  # (0 is the way to the default)
        raise RequestError(f"{error}; 0 means the default" if negative else str(error)) from None


def _check_cells(req) -> None:
    """certify_cells and certify_depth (when the message has them)."""
    from ..certify.cells import check_depth

    if not getattr(req, "certify_cells", False):
        return
    if not req.certify:
        raise RequestError("certify_cells: true while certify is false; set certify too")
    if not req.polygons:
        raise RequestError("certify_cells: true while polygons is false; the cells fill the polygonal border")
    check_depth(int(req.certify_depth))


def robot_for(req, robot):
    """The node's robot with the request's escape_bound (0: the robot file's own)."""
    value = float(req.escape_bound)
    if value == 0.0:
        return robot
    try:
        return robot.with_escape_bound(value, "escape_bound")
    except ConfigError as error:
        raise RequestError(str(error)) from None


def section_request_from_msg(req, robot, *, alpha: float, conditions, max_poses: int,
                             time_budget: float | None, threads: int | None = None) -> SectionRequest:
    """A core request from a ComputeCrossSection request (service or action goal:
    the same fields) and the node's defaults."""
    if req.use_robot_altitude:
        if req.altitude != 0:
            raise RequestError(f"altitude: got {req.altitude!r} m while use_robot_altitude is true (the robot "
                               f"file's {robot.section_altitude:g} m would be used); set use_robot_altitude "
                               "to false to use it")
        altitude = robot.section_altitude
    else:
        altitude = _finite(req.altitude, "altitude", "m")
    if req.use_robot_start:
        for name in ("start_x", "start_y"):
            if getattr(req, name) != 0:
                raise RequestError(f"{name}: got {getattr(req, name)!r} m while use_robot_start is true (the "
                                   f"robot file's start {robot.start_xy} m would be used); set use_robot_start "
                                   "to false to use it")
        start = robot.start_xy
    else:
        start = (_finite(req.start_x, "start_x", "m"), _finite(req.start_y, "start_y", "m"))
    if req.use_robot_orientation:
        q = req.orientation
        if (q.x, q.y, q.z, q.w) != (0.0, 0.0, 0.0, 1.0):
            raise RequestError(f"orientation: got ({q.x!r}, {q.y!r}, {q.z!r}, {q.w!r}) while use_robot_orientation "
                               f"is true (the robot file's rpy {list(robot.section_rpy)} rad would be used); set "
                               "use_robot_orientation to false to use it")
        rotation = rpy_to_matrix(robot.section_rpy)
    else:
        rotation = rotation_from_msg(req.orientation, "orientation")
    step = _finite(req.alpha, "alpha", "m")
    if step < 0:
        raise RequestError(f"alpha: got {step!r}, expected a positive grid step (m; 0 means the default)")
    budget = _finite(req.time_budget, "time_budget", "s")
    if budget < 0:
        raise RequestError(f"time_budget: got {budget!r}, expected >= 0 (s; 0 means the default)")
    tolerance = _finite(req.polygon_tolerance, "polygon_tolerance", "m")
    if tolerance < 0:
        raise RequestError(f"polygon_tolerance: got {tolerance!r}, expected >= 0 (m; 0 means 0.001 m)")
    _check_cells(req)
    return SectionRequest(
        altitude=float(altitude),
        alpha=step if step > 0 else alpha,
        start=(float(start[0]), float(start[1])),
        rotation=rotation,
        conditions=condition_names(req.conditions, conditions),
        limits=limits_from_msg(req),
        max_poses=int(req.max_poses) if req.max_poses > 0 else max_poses,
        time_budget=budget if budget > 0 else time_budget,
        polygon_tolerance=(tolerance or POLYGON_TOLERANCE) if req.polygons else None,
        threads=threads,
    )


def border_msg(section: CrossSection, certificates=None) -> Border:
    """The Border message of a section: one array per field, copied at C speed
    (``certificates``: certify.certify_section's, or None)."""
    msg = Border()
    msg.x, msg.y = _doubles(section.x), _doubles(section.y)
    msg.inside = section.inside.tolist()
    msg.condition = [str(c) for c in section.condition]
    msg.violated = [",".join(v) for v in section.violated]
    if section.orientation is not None:  # a crane: its poses' own orientations
        rpy = np.where(section.own_solution[:, None], section.orientation, np.nan)
        msg.roll, msg.pitch, msg.yaw = (_doubles(rpy[:, k]) for k in range(3))
    if certificates is not None:
        n = len(section.x)
        values = np.full((n, 3), np.nan)
        certified = [False] * n
        for k, c in enumerate(certificates.poses):
            if c is not None:
                certified[k] = bool(c.certified)
                values[k] = c.h, c.r0, c.r1
        msg.certified = certified
        msg.certificate_h, msg.certificate_r0, msg.certificate_r1 = (_doubles(values[:, k]) for k in range(3))
        if certificates.summary.in_poses_certified_stable is not None:
            bounds = np.full((n, 2), np.nan)
            for k, c in enumerate(certificates.poses):
                if c is not None and c.stability is not None:
                    bounds[k] = c.stability
            msg.stability_margin_low, msg.stability_margin_high = (_doubles(bounds[:, k]) for k in range(2))
    return msg


def fill_section_response(response, section: CrossSection, certificates=None, cells=None):
    """``cells``: certify.cells.SectionCells, or None."""
    response.success = True
    response.border = border_msg(section, certificates)
    if certificates:
        response.poses_certified = certificates.summary.in_poses_certified
        response.poses_certifiable = certificates.summary.in_poses
    if cells:
        s = cells.summary
        response.certified_area = float(s.certified_area)
        response.undecided_area = float(s.undecided_area)
        response.certified_out_area = float(s.certified_out_area)
        response.cells_tested = int(s.cells_tested)
        response.steps = int(s.steps)
        response.steps_certified = int(s.steps_certified)
    stats = section.stats
    response.poses_solved = int(stats["poses_solved"])
    response.newton_iterations = int(stats["newton_iterations"])
    response.seconds = float(stats["seconds"])
    response.truncated = bool(stats["truncated"])
    response.truncated_reason = stats["truncated_reason"]
    for what, part in (("certification", certificates), ("cell certification", cells)):
        if part and part.summary.truncated:
            # The border is whole; its certification was cut (by the time budget or a cancel).
            response.truncated = True
            response.truncated_reason = "; ".join(filter(None, [response.truncated_reason,
                                                                f"{what}: {part.summary.truncated_reason}"]))
    response.max_tension_at_winch = section.max_tension_at_winch.tolist()
    response.max_rest_length = section.max_rest_length.tolist()
    if section.polygons is not None:
        response.polylines = [
            Polyline(condition=p.condition, closed=p.closed, x=p.vertices[:, 0].tolist(), y=p.vertices[:, 1].tolist())
            for p in section.polygons.polylines
        ]
        response.area = section.polygons.area
        response.polygon_tolerance_used = section.polygons.tolerance
    response.message = summary(section)
    if response.truncated and not stats["truncated"]:
        response.message += f"; truncated: {response.truncated_reason}"
    return response


def summary(section: CrossSection) -> str:
    counts = section.count_by_condition()
    out = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()) if k != "none")
    s = section.stats
    text = (
        f"{section.robot} z={section.altitude:g} m alpha={section.alpha:g} m: {s['border_poses']} border poses "
        f"({counts.get('none', 0)} in; out: {out or 'none'}), {s['poses_solved']} poses solved in "
        f"{s['seconds']:.2f} s"
    )
    if section.polygons is not None:
        text += f"; polygonal border area {section.polygons.area:.4f} m^2"
    if s["truncated"]:
        text += f"; truncated: {s['truncated_reason']}"
    return text


def cloud_array(section: CrossSection) -> np.ndarray:
    points = np.zeros(len(section.x), dtype=CLOUD_DTYPE)
    points["x"] = section.x
    points["y"] = section.y
    points["z"] = section.altitude
    points["status"] = section.inside.astype(np.uint8)
    points["condition"] = [CONDITION_CODES.get(str(c), CUSTOM_CODE) for c in section.condition]
    return points


def point_cloud(section: CrossSection, frame_id: str, stamp) -> PointCloud2:
    """The border as a PointCloud2 (REP 103: metres, z up), height 1."""
    return cloud_msg(cloud_array(section), frame_id, stamp)


def cloud_msg(points: np.ndarray, frame_id: str, stamp) -> PointCloud2:
    """A PointCloud2 of CLOUD_DTYPE points."""
    msg = PointCloud2()
    msg.header = Header(frame_id=frame_id, stamp=stamp)
    msg.height = 1
    msg.width = len(points)
    msg.fields = [
        PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
        PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
        PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
        PointField(name="status", offset=12, datatype=PointField.UINT8, count=1),
        PointField(name="condition", offset=13, datatype=PointField.UINT8, count=1),
    ]
    msg.is_bigendian = False
    msg.point_step = CLOUD_DTYPE.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.data = points.tobytes()  # bytes: assigning an array is ~100x slower
    msg.is_dense = True
    return msg


def cloud_to_array(msg: PointCloud2) -> np.ndarray:
    """Inverse of :func:`point_cloud` (for clients and tests)."""
    return np.frombuffer(bytes(msg.data), dtype=CLOUD_DTYPE, count=msg.width)


def markers(section: CrossSection, frame_id: str, stamp) -> MarkerArray:
    """One POINTS marker per condition (namespace = condition name), after a
    DELETEALL that clears the previous section's."""
    array = MarkerArray()
    clear = Marker()
    clear.header = Header(frame_id=frame_id, stamp=stamp)
    clear.action = Marker.DELETEALL
    array.markers.append(clear)
    size = float(max(section.alpha, 0.01))
    for k, name in enumerate(sorted(set(section.condition))):
        picked = section.condition == name
        m = Marker()
        m.header = Header(frame_id=frame_id, stamp=stamp)
        m.ns = "in" if name == "none" else str(name)
        m.id = k
        m.type = Marker.POINTS
        m.action = Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = size
        r, g, b, a = COLOURS.get(str(name), (0.8, 0.8, 0.0, 1.0))
        m.color = ColorRGBA(r=r, g=g, b=b, a=a)
        m.lifetime = Duration()
        m.points = [Point(x=float(x), y=float(y), z=float(section.altitude))
                    for x, y in zip(section.x[picked], section.y[picked])]
        array.markers.append(m)
    if section.polygons is not None:
        for k, line in enumerate(section.polygons.polylines):
            m = Marker()
            m.header = Header(frame_id=frame_id, stamp=stamp)
            m.ns = f"polygon/{line.condition}"
            m.id = k
            m.type = Marker.LINE_STRIP
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = size / 2
            r, g, b, a = COLOURS.get(line.condition, (0.8, 0.8, 0.0, 1.0))
            m.color = ColorRGBA(r=r, g=g, b=b, a=a)
            v = np.vstack([line.vertices, line.vertices[:1]]) if line.closed else line.vertices
            m.points = [Point(x=float(x), y=float(y), z=float(section.altitude)) for x, y in v]
            array.markers.append(m)
    return array


# -- paths, forward kinematics, streaming ---------------------------------------------


def pose_msg(position, rotation) -> Pose:
    """geometry_msgs/Pose of G [m] and a rotation matrix."""
    from scipy.spatial.transform import Rotation

    msg = Pose()
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in position)
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = float(x), float(y), float(z), float(w)
    return msg


def path_request_from_msg(req, default_conditions, n_cables: int):
    """PathRequest of a CheckPath request: its poses, or its nav_msgs/Path's."""
    from ..reach.path import ANGLE_STEP, MAX_WAYPOINTS, STEP, PathRequest

    field = "poses" if len(req.poses) else "path.poses"
    count = len(req.poses) or len(req.path.poses)
    if count > MAX_WAYPOINTS:  # counted before any is converted
        raise RequestError(f"{field}: got {count} waypoints, expected at most {MAX_WAYPOINTS}")
    poses = list(req.poses) or [stamped.pose for stamped in req.path.poses]
    if not poses:
        raise RequestError("poses: empty, and path.poses too: expected at least one waypoint")
    values = np.array([(p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                        p.orientation.z, p.orientation.w) for p in poses], dtype=float)
    rotations = _rotations_of(values[:, 3:])
    if rotations is None or not np.all(np.isfinite(values[:, :3])):
        for k, pose in enumerate(poses):  # name the first bad one
            pose_from_msg(pose, f"{field}[{k}]")
    step = _finite(req.step, "step", "m")
    angle_step = _finite(req.angle_step, "angle_step", "rad")
    start = seed_from_msg(req.start_solution, n_cables, "start_solution") if req.use_start_solution else None
    return PathRequest(values[:, :3].copy(), rotations, condition_names(req.conditions, default_conditions),
                       limits_from_msg(req), step if step != 0 else STEP, angle_step if angle_step != 0 else ANGLE_STEP,
                       start)


def _rotations_of(q: np.ndarray) -> np.ndarray | None:
    """(n, 3, 3) of quaternions (n, 4) (x, y, z, w), normalised as
    quaternion_to_matrix does; None when one is not finite or nearly zero."""
    norm = np.sqrt((q * q).sum(axis=1))
    if not (np.all(np.isfinite(q)) and np.all(norm >= 1e-9)):
        return None
    return quaternions_to_matrices(q / norm[:, None])


def _doubles(values) -> array.array:
    """A float64[] field's value, copied at C speed."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def margins_msg(result, k: int) -> Margins:
    """Margins of waypoint k of a PathResult (NaN where they do not apply)."""
    msg = Margins()
    n_cables = result.y.shape[1]
    if not result.reached[k]:
        nan = math.nan
        msg.tension = msg.min_tension = msg.condition_number = msg.distance_to_border = msg.cable_clearance = nan
        msg.smallest_stiffness = nan
        msg.ground_clearance = [nan] * n_cables
        msg.rest_length = [nan] * n_cables
        return msg
    m = result.margins
    msg.tension = float(m["tension"][k])
    msg.min_tension = float(m["min_tension"][k]) if "min_tension" in m else math.nan
    msg.ground_clearance = m["ground_clearance"][k].tolist()
    msg.rest_length = m["rest_length"][k].tolist() if "rest_length" in m else [math.nan] * n_cables
    msg.condition_number = float(m["condition_number"][k])
    msg.distance_to_border = float(m["distance_to_border"][k])
    msg.cable_clearance = float(m["cable_clearance"][k]) if "cable_clearance" in m else math.nan
    msg.smallest_stiffness = float(m["smallest_stiffness"][k]) if "smallest_stiffness" in m else math.nan
    return msg


def fill_path_response(response, result):
    n = len(result.positions)
    nan_cables = np.full((n, result.y.shape[1]), np.nan)
    m = result.margins
    response.success = True
    response.reachable = result.ok
    response.waypoint_reachable = result.reachable.tolist()
    response.waypoint_condition = list(result.condition)
    terms = result.terms
    for name, values in (("fx", result.y[..., 0]), ("fz", result.y[..., 1]), ("rest_length", result.y[..., 2]),
                         ("tension_at_winch", terms[:, 0]), ("tension_at_platform", terms[:, 1]),
                         ("lowest_point_z", terms[:, 3]), ("residual", terms[:, 4, 0]),
                         ("condition_number", m["condition_number"]), ("tension_margin", m["tension"]),
                         ("min_tension_margin", m.get("min_tension", np.full(n, np.nan))),
                         ("ground_clearance", m["ground_clearance"]),
                         ("rest_length_margin", m.get("rest_length", nan_cables)),
                         ("distance_to_border", m["distance_to_border"]),
                         ("cable_clearance", m.get("cable_clearance", np.full(n, np.nan))),
                         ("smallest_stiffness", m.get("smallest_stiffness", np.full(n, np.nan)))):
        setattr(response, name, _doubles(values))
    if result.robot.free_angles:  # a crane: the orientations its waypoints' solutions stand at
        rpy = np.full((n, 3), np.nan)
        for k in np.flatnonzero(result.reached):
            rpy[k] = matrix_to_rpy(result.rotations[k])
        response.roll, response.pitch, response.yaw = (_doubles(rpy[:, k]) for k in range(3))
    first = result.first_violation
    response.has_violation = first is not None
    if first is not None:
        response.first_violation = PathViolation(index=first.index, pose=pose_msg(first.position, first.rotation),
                                                 condition=first.condition, arc_length=first.arc_length)
    response.substeps = result.stats["substeps"]
    response.arc_length = result.stats["arc_length"]
    response.seconds = result.stats["seconds"]
    response.message = "the whole path is reachable" if first is None else (
        f"first violation: {first.condition} at {first.arc_length:.4f} m on segment {first.index}")
    return response


def fk_solution_msg(solution) -> FKSolution:
    msg = FKSolution()
    msg.pose = pose_msg(solution.position, solution.rotation)
    msg.rpy = list(solution.rpy)
    msg.fx = solution.fx.tolist()
    msg.fz = solution.fz.tolist()
    msg.tension_at_winch = solution.tension_at_winch.tolist()
    msg.residual = float(solution.residual)
    msg.condition_number = float(solution.condition_number) if math.isfinite(solution.condition_number) else 1e300
    msg.flags = list(solution.flags)
    return msg


def mesh_markers(mesh, frame_id: str, stamp) -> MarkerArray:
    """A DELETEALL, then the mesh (trimesh) as one TRIANGLE_LIST marker [m]."""
    array = MarkerArray()
    clear = Marker()
    clear.header = Header(frame_id=frame_id, stamp=stamp)
    clear.action = Marker.DELETEALL
    array.markers.append(clear)
    m = Marker()
    m.header = Header(frame_id=frame_id, stamp=stamp)
    m.ns = "atlas/envelope"
    m.id = 0
    m.type = Marker.TRIANGLE_LIST
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color = ColorRGBA(r=0.2, g=0.7, b=0.3, a=0.6)
    m.lifetime = Duration()
    corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces).reshape(-1)] if len(mesh.faces) else np.zeros((0, 3))
    m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in corners]
    array.markers.append(m)
    return array
