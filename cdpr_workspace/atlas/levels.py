"""The whole workspace: a 3D atlas of cross-sections over altitude and orientation
(docs/method.md, section 10).

One *level* is a horizontal cross-section at altitude z with a constant platform
orientation.  Every component of every level is wanted, not only the one holding
a start pose:

1. Coarse scan (:func:`scan_seeds`): the nodes of a grid of spacing
   ``scan_spacing`` over the bounding region where rigid massless cables could
   hold the platform (every straight-cable tension positive), IK by batched
   Newton from those tensions; the nodes whose solution is regular and meets the
   conditions are seeds (a component reachable only with a slack cable is found
   from a neighbouring level's seed or not at all).  A component that contains no scan node (narrower than about
   scan_spacing * sqrt(2) everywhere) can be missed by this phase.
2. Components (:func:`compute_level`): a cross-section (border.py) from the first
   seed not yet inside a found component (within alpha of it), then the next,
   until every seed is covered; the components' closed chains become shapely
   polygons (outer rings counter-clockwise, holes clockwise), merged by union,
   holes kept.
3. Neighbour refinement (:func:`refine_level`, after every level is done): a
   point inside each component of the levels just above and below that is not
   inside this level's polygons is tried as a seed, and its component added.
   This is a second round of independent tasks, so no level waits for another
   during phase 1 and the atlas scales with the number of workers.

Over levels: volume by the trapezoidal rule over dz per orientation
(V = sum dz (A_k + A_{k+1}) / 2, the levels' areas A_k), the altitude range with
a workspace, per-cable maxima; with several orientations the *total-orientation*
workspace (poses reachable for every orientation of the set: intersection, level
by level) and the union, with their areas and volumes.  Polygon booleans are
GEOS's (shapely).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..kinematics.crane import solve_crane_ik
from ..kinematics.ik import (
    FAR_BACKTRACKS,
    SINGULAR_CONDITION,
    escape_margin,
    newton,
    pose_geometry,
    rigid_statics,
    straight_guess,
)
from ..model import conditions as cond
from ..model.conditions import Limits, Solutions
from ..model.config_file import short
from ..model.pose import matrix_to_rpy, rpy_to_matrix
from ..model.robot import Robot
from ..section.border import SectionError, SectionRequest, check_request, cross_section, default_region

#: Most levels (altitudes x orientations) of one atlas.
MAX_LEVELS = 2000
#: Default scan spacing [m] (at least 5 alpha).
SCAN_SPACING = 0.25
#: Nodes of one level's scan, at most.
MAX_SCAN_NODES = 200_000


class AtlasError(InputError):
    """A request that cannot be computed; the message names the field."""


class AtlasCanceled(Exception):
    """The caller's cancel stopped the atlas; ``done`` of ``total`` levels were computed."""

    def __init__(self, done: int, total: int):
        super().__init__(f"canceled after {done} of {total} level computations")
        self.done, self.total = done, total


@dataclass(frozen=True)
class AtlasRequest:
    """Levels z_min, z_min + dz, ... <= z_max [m] for each orientation (roll, pitch,
    yaw [rad]); the other fields as a cross-section's (SectionRequest)."""

    z_min: float
    z_max: float
    dz: float
    alpha: float = 0.02
    orientations: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),)
    conditions: tuple = ()
    limits: Limits = field(default_factory=Limits)
    polygon_tolerance: float = 1e-3
    scan_spacing: float | None = None  # m; None: max(SCAN_SPACING, 5 alpha)
    region: tuple[float, float, float, float] | None = None
    max_poses: int = 500_000  # per cross-section
    refine: bool = True  # phase 3

    def altitude_count(self) -> float:
        """How many altitudes the range holds, counted before anything is
        allocated (a float: inf or nan for a range no array could hold)."""
        with np.errstate(all="ignore"):
            return math.floor((self.z_max - self.z_min) / self.dz + 1e-9) + 1.0 if self.dz > 0 else math.inf

    def altitudes(self) -> np.ndarray:
        count = self.altitude_count()
        if not count <= MAX_LEVELS:  # refused by check(); never allocated
            raise AtlasError(f"dz: the range holds {count:.3g} altitudes, expected at most {MAX_LEVELS}")
        return np.round(self.z_min + self.dz * np.arange(int(count)), 12)

    @property
    def spacing(self) -> float:
        return float(self.scan_spacing) if self.scan_spacing is not None else max(SCAN_SPACING, 5 * self.alpha)

    def check(self, robot: Robot) -> None:

        def number(value, name, unit, positive=False):
            if not isinstance(value, (int, float, np.floating)) or not math.isfinite(value):
                raise AtlasError(f"{name}: got {value!r}, expected a finite number ({unit})")
            if positive and not value > 0:
                raise AtlasError(f"{name}: got {value!r} {unit}, expected > 0")

        number(self.z_min, "z_min", "m")
        number(self.z_max, "z_max", "m")
        number(self.dz, "dz", "m", positive=True)
        number(self.alpha, "alpha", "m", positive=True)
        if self.z_max < self.z_min:
            raise AtlasError(f"z: z_max {self.z_max!r} m is below z_min {self.z_min!r} m (reversed range)")
        if self.z_min < robot.ground_altitude:
            raise AtlasError(f"z_min: got {self.z_min!r} m, below the ground altitude {robot.ground_altitude!r} m")
        if not self.orientations:
            raise AtlasError("orientations: empty, expected at least one (roll, pitch, yaw) in rad")
        for k, rpy in enumerate(self.orientations):
            if len(rpy) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in rpy):
                raise AtlasError(f"orientations[{k}]: got {rpy!r}, expected finite (roll, pitch, yaw) in rad")
        count = (self.z_max - self.z_min) / self.dz
        if not math.isfinite(count):
            raise AtlasError(f"dz: {self.dz!r} m over z {self.z_min!r} to {self.z_max!r} m gives no countable "
                             f"number of altitudes, expected at most {MAX_LEVELS} levels")
        levels = self.altitude_count() * len(self.orientations)
        if levels > MAX_LEVELS:
            raise AtlasError(f"dz: {self.altitude_count():.0f} altitudes x {len(self.orientations)} orientations "
                             f"= {levels:.0f} levels, expected at most {MAX_LEVELS}")
        number(self.spacing, "scan_spacing", "m", positive=True)
        if self.spacing < self.alpha:
            raise AtlasError(f"scan_spacing: got {self.spacing!r} m, expected at least alpha ({self.alpha!r} m)")
        region = self.region or default_region(robot)
        nodes = ((region[1] - region[0]) / self.spacing + 1) * ((region[3] - region[2]) / self.spacing + 1)
        if nodes > MAX_SCAN_NODES:
            raise AtlasError(f"scan_spacing: {self.spacing} m over the region needs {nodes:.3g} scan nodes a level, "
                             f"more than {MAX_SCAN_NODES}")
        try:
            cond.resolve(self.conditions)
        except cond.ConditionError as error:
            raise AtlasError(str(error)) from None
        # Everything a cross-section checks (alpha over the region, tolerance, budgets).
        try:
            centre = ((region[0] + region[1]) / 2, (region[2] + region[3]) / 2)
            check_request(robot, self._section(float(self.z_min), np.eye(3), centre))
        except SectionError as error:
            raise AtlasError(str(error)) from None

    def _section(self, z: float, rotation: np.ndarray, start, start_solution=None) -> SectionRequest:
        return SectionRequest(altitude=z, alpha=self.alpha, start=(float(start[0]), float(start[1])),
                              rotation=rotation, conditions=tuple(self.conditions), limits=self.limits,
                              max_poses=self.max_poses, region=self.region, start_solution=start_solution,
                              polygon_tolerance=self.polygon_tolerance)


@dataclass
class Level:
    """One cross-section of the atlas: every component found at (z, rpy)."""

    z: float
    rpy: tuple[float, float, float]
    polygon: object  # shapely (Multi)Polygon of the in region, holes kept
    perimeter: dict  # condition -> m, over the components' borders
    border_x: np.ndarray
    border_y: np.ndarray
    border_inside: np.ndarray
    border_condition: np.ndarray  # condition names
    max_tension_at_winch: np.ndarray  # (n,) N, over the components' in border poses
    max_rest_length: np.ndarray  # (n,) m
    seeds: int  # scan nodes that were in
    sections: int  # cross-sections computed
    truncated: bool
    seconds: float

    @property
    def area(self) -> float:
        return float(self.polygon.area)

    @property
    def components(self) -> int:
        return 0 if self.polygon.is_empty else len(getattr(self.polygon, "geoms", [self.polygon]))

    @property
    def border_poses(self) -> int:
        return int(self.border_x.size)

    def summary(self) -> dict:
        return {"z": self.z, "rpy": list(self.rpy), "area": self.area, "perimeter": dict(self.perimeter),
                "components": self.components, "border_poses": self.border_poses, "sections": self.sections,
                "truncated": self.truncated, "seconds": self.seconds}


def _empty():
    from shapely.geometry import Polygon

    return Polygon()


def section_polygon(polygons):
    """Shapely geometry of a cross-section's closed chains: counter-clockwise
    outer rings minus clockwise holes (open chains, cut by the region or a
    budget, enclose nothing and are left out)."""
    from shapely import union_all
    from shapely.geometry import Polygon

    outer, holes = [], []
    for chain in polygons.chains:
        if not chain.closed or len(chain.vertices) < 3:
            continue
        ring = Polygon(chain.vertices).buffer(0)
        (outer if chain.signed_area > 0 else holes).append(ring)
    if not outer:
        return _empty()
    shape = union_all(outer)
    if holes:
        shape = shape.difference(union_all(holes))
    return shape


def scan_seeds(robot: Robot, request: AtlasRequest, z: float, rotation: np.ndarray):
    """In poses of the coarse scan: (xy (k, 2), solutions (k, 6, 3)), in grid order."""
    x0, x1, y0, y1 = request.region or default_region(robot)
    s = request.spacing
    xs = x0 + s * np.arange(int(math.floor((x1 - x0) / s)) + 1)
    ys = y0 + s * np.arange(int(math.floor((y1 - y0) / s)) + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return in_poses(robot, request, np.c_[gx.ravel(), gy.ravel()], z, rotation)


def in_poses(robot: Robot, request: AtlasRequest, xy: np.ndarray, z: float, rotation: np.ndarray):
    """The poses of ``xy`` (n, 2) at altitude z that are in, with their solutions:
    where rigid massless cables could hold the platform (every straight-cable
    tension positive), Newton from those tensions reaches a regular sagging
    solution that meets the request's conditions.  A crane's (3 to 5 cables):
    where its IK (the rigid statics in its free angles, then Newton) does."""
    if robot.free_angles:
        return _crane_in_poses(robot, request, xy, z, rotation)
    positions = np.c_[xy, np.full(len(xy), z)]
    geometry = pose_geometry(robot, positions, rotation)
    tensions, feasible = rigid_statics(robot, geometry)
    idx = np.flatnonzero(feasible & ~geometry.degenerate)
    geometry = geometry.take(idx)
    result = newton(robot, geometry, straight_guess(geometry, tensions[idx]), backtracks=FAR_BACKTRACKS)
    xy, positions = xy[idx], positions[idx]
    regular = result.converged & (result.condition < SINGULAR_CONDITION)
    idx = np.flatnonzero(regular & ~(escape_margin(robot, geometry, result.y) > 0.0))
    if idx.size:
        idx = idx[_meet_conditions(robot, request, Solutions.of(robot, positions[idx], result.y[idx],
                                                                  geometry.take(idx)))]
    return xy[idx], result.y[idx]


def _meet_conditions(robot: Robot, request: AtlasRequest, sols: Solutions) -> np.ndarray:
    """Which of the solutions ``sols`` violate none of the request's optional conditions."""
    inside = np.ones(len(sols.positions), dtype=bool)
    for c in cond.resolve(request.conditions):
        if not c.solver:
            inside &= ~np.asarray(c.violated(robot, request.limits, sols), dtype=bool)
    return inside


def _crane_in_poses(robot: Robot, request: AtlasRequest, xy: np.ndarray, z: float, rotation: np.ndarray):
    """:func:`in_poses` of a crane, one IK per pose (solve_crane_ik)."""
    rpy = matrix_to_rpy(rotation)
    keep, ys = [], []
    for k, (x, y) in enumerate(xy):
        found = solve_crane_ik(robot, (x, y, z), rpy)
        if found and "escaped" not in found[0].flags and found[0].condition_number < SINGULAR_CONDITION:
            keep.append(k)
            ys.append(found[0])
    if not keep:
        return xy[:0], np.empty((0, robot.n_cables, 3))
    positions = np.c_[xy[keep], np.full(len(keep), z)]
    geometry = pose_geometry(robot, positions, np.array([rpy_to_matrix(s.rpy) for s in ys]))
    y = np.array([s.unknowns for s in ys])
    inside = _meet_conditions(robot, request, Solutions.of(robot, positions, y, geometry))
    return xy[keep][inside], y[inside]


def _add_component(robot, request, z, rotation, start, solution, state) -> bool:
    """Cross-section from one seed; its component joins ``state``; False when it
    gave nothing (the seed's section has no closed chain)."""
    if robot.free_angles:
        solution = None  # a crane's section solves its start as the scan did (crane.solve_crane_ik)
    try:
        section = cross_section(robot, request._section(z, rotation, start, solution))
    except SectionError:
        return False  # e.g. a seed whose own propagation start fails
    shape = section_polygon(section.polygons) if section.polygons is not None else _empty()
    state["sections"] += 1
    state["truncated"] |= section.truncated
    if shape.is_empty:
        return False
    before = state["polygon"].area
    state["polygon"] = state["polygon"].union(shape)
    if state["polygon"].area - before > 0.5 * shape.area:  # a new component, not one found again
        for name, length in section.polygons.perimeter.items():
            state["perimeter"][name] = state["perimeter"].get(name, 0.0) + length
        state["x"].append(section.x)
        state["y"].append(section.y)
        state["inside"].append(section.inside)
        state["condition"].append(np.asarray(section.condition))
        state["tension"] = np.maximum(state["tension"], section.max_tension_at_winch)
        state["rest"] = np.maximum(state["rest"], section.max_rest_length)
    return True


def _covered(shape, points: np.ndarray, margin: float) -> np.ndarray:
    import shapely

    if shape.is_empty or len(points) == 0:
        return np.zeros(len(points), dtype=bool)
    return shapely.contains_xy(shape.buffer(margin), points[:, 0], points[:, 1])


def _grow(robot, request, z, rotation, seeds_xy, seeds_y, state) -> None:
    pending = np.ones(len(seeds_xy), dtype=bool)
    while pending.any():
        k = int(np.flatnonzero(pending)[0])
        pending[k] = False
        _add_component(robot, request, z, rotation, seeds_xy[k], seeds_y[k], state)
        pending &= ~_covered(state["polygon"], seeds_xy, request.alpha)


def _new_state(n_cables: int) -> dict:
    return {"polygon": _empty(), "perimeter": {}, "x": [], "y": [], "inside": [], "condition": [], "sections": 0,
            "truncated": False, "tension": np.zeros(n_cables), "rest": np.zeros(n_cables)}


def _level(z, rpy, state, seeds, seconds) -> Level:
    cat = (lambda parts, dtype=float: np.concatenate(parts) if parts else np.zeros(0, dtype=dtype))
    return Level(z=float(z), rpy=tuple(float(v) for v in rpy), polygon=state["polygon"],
                 perimeter=state["perimeter"], border_x=cat(state["x"]), border_y=cat(state["y"]),
                 border_inside=cat(state["inside"], bool),
                 border_condition=np.asarray(cat(state["condition"], object), dtype=str),
                 max_tension_at_winch=state["tension"], max_rest_length=state["rest"], seeds=seeds,
                 sections=state["sections"], truncated=state["truncated"], seconds=seconds)


def compute_level(robot: Robot, request: AtlasRequest, z: float, rpy) -> Level:
    """Phases 1 and 2 at one (z, rpy): a Dask task."""
    t0 = time.perf_counter()
    rotation = rpy_to_matrix(rpy)
    seeds_xy, seeds_y = scan_seeds(robot, request, z, rotation)
    state = _new_state(robot.n_cables)
    _grow(robot, request, z, rotation, seeds_xy, seeds_y, state)
    return _level(z, rpy, state, len(seeds_xy), time.perf_counter() - t0)


def refine_candidates(level: Level, neighbours: Sequence, margin: float) -> np.ndarray:
    """Points (k, 2) inside the neighbouring levels' components that ``level`` does
    not cover (within ``margin``): the seeds phase 3 tries."""
    points = []
    for shape in neighbours:
        for part in getattr(shape, "geoms", [shape]):
            if not part.is_empty:
                p = part.representative_point()
                points.append((p.x, p.y))
    if not points:
        return np.zeros((0, 2))
    points = np.array(points)
    return points[~_covered(level.polygon, points, margin)]


def refine_level(robot: Robot, request: AtlasRequest, level: Level, points: np.ndarray) -> Level:
    """Phase 3: the candidate points (:func:`refine_candidates`) are tried as seeds
    (:func:`in_poses`); their components join the level."""
    if len(points) == 0:
        return level
    t0 = time.perf_counter()
    rotation = rpy_to_matrix(level.rpy)
    seeds_xy, seeds_y = in_poses(robot, request, points, level.z, rotation)
    if len(seeds_xy) == 0:
        return level
    state = {"polygon": level.polygon, "perimeter": dict(level.perimeter), "x": [level.border_x],
             "y": [level.border_y], "inside": [level.border_inside], "condition": [level.border_condition],
             "sections": level.sections, "truncated": level.truncated, "tension": level.max_tension_at_winch.copy(),
             "rest": level.max_rest_length.copy()}
    _grow(robot, request, level.z, rotation, seeds_xy, seeds_y, state)
    return _level(level.z, level.rpy, state, level.seeds, level.seconds + time.perf_counter() - t0)


@dataclass
class Atlas:
    """Levels by orientation (index into ``request.orientations``) and altitude."""

    robot: Robot
    request: AtlasRequest
    levels: list[list[Level]]  # [orientation][altitude]
    stats: dict

    @property
    def altitudes(self) -> np.ndarray:
        return self.request.altitudes()

    def volume(self, k: int = 0) -> float:
        """Trapezoidal volume [m^3] of orientation k's workspace over the levels."""
        return _trapezoid([lv.area for lv in self.levels[k]], self.request.dz)

    def z_range(self, k: int = 0) -> tuple[float, float] | None:
        zs = [lv.z for lv in self.levels[k] if lv.area > 0]
        return (min(zs), max(zs)) if zs else None

    def total_orientation(self) -> tuple[list, list]:
        """(intersection, union) geometry per altitude over the orientations."""
        from shapely import intersection_all, union_all

        inter, union = [], []
        for a in range(len(self.altitudes)):
            shapes = [self.levels[k][a].polygon for k in range(len(self.levels))]
            inter.append(intersection_all(shapes))
            union.append(union_all(shapes))
        return inter, union

    def summary(self) -> dict:
        inter, union = self.total_orientation()
        dz = self.request.dz
        levels = [lv.summary() for row in self.levels for lv in row]
        per_cable_t = np.max([lv.max_tension_at_winch for row in self.levels for lv in row], axis=0)
        per_cable_l = np.max([lv.max_rest_length for row in self.levels for lv in row], axis=0)
        return {
            "robot": self.robot.name,
            "levels": levels,
            "volume": [self.volume(k) for k in range(len(self.levels))],
            "z_range": [self.z_range(k) for k in range(len(self.levels))],
            "total_orientation": {
                "orientations": [list(r) for r in self.request.orientations],
                "intersection_area": [float(s.area) for s in inter],
                "union_area": [float(s.area) for s in union],
                "intersection_volume": _trapezoid([s.area for s in inter], dz),
                "union_volume": _trapezoid([s.area for s in union], dz),
            },
            "max_tension_at_winch": per_cable_t.tolist(),
            "max_rest_length": per_cable_l.tolist(),
            "stats": dict(self.stats),
        }


def _trapezoid(areas, dz: float) -> float:
    a = np.asarray(areas, dtype=float)
    if a.size < 2:
        return 0.0
    return float(dz * (a[:-1] + a[1:]).sum() / 2.0)


Progress = Callable[[int, int], None]


def atlas(robot: Robot, request: AtlasRequest, *, client=None, progress: Progress | None = None,
          cancel: Callable[[], bool] | None = None) -> Atlas:
    """Every level of the request: serially when ``client`` is None, else as tasks
    of that dask.distributed Client.  ``progress(done, total)`` after each level;
    ``cancel()`` is polled after each level (and, serially, before each), and when
    it is true the remaining tasks are cancelled and AtlasCanceled is raised."""
    request.check(robot)
    t0 = time.perf_counter()
    zs = request.altitudes()
    jobs = [(k, a) for k in range(len(request.orientations)) for a in range(len(zs))]
    total = len(jobs) * (2 if request.refine else 1)
    done = 0
    levels: list[list[Level | None]] = [[None] * len(zs) for _ in request.orientations]

    def finished(k, a, level):
        nonlocal done
        levels[k][a] = level
        done += 1
        if progress:
            progress(done, total)
        if cancel is not None and cancel():
            raise AtlasCanceled(done, total)

    if cancel is not None and cancel():
        raise AtlasCanceled(0, total)
    # On a cluster the robot is sent to every worker once, for both phases.
    shared = robot if client is None else client.scatter(robot, broadcast=True, hash=False)
    run_map(client, compute_level, [(shared, request, float(zs[a]), request.orientations[k]) for k, a in jobs],
            jobs, finished)
    if request.refine:
        # Only the levels with a candidate seed go out again (a level's data is
        # the largest payload a task carries).
        args, keys = [], []
        for k, a in jobs:
            neighbours = [levels[k][b].polygon for b in (a - 1, a + 1) if 0 <= b < len(zs)]
            points = refine_candidates(levels[k][a], neighbours, request.alpha)
            if len(points):
                args.append((shared, request, levels[k][a], points))
                keys.append((k, a))
            else:
                finished(k, a, levels[k][a])
        run_map(client, refine_level, args, keys, finished)
    del shared
    stats = {"levels": len(jobs), "seconds": time.perf_counter() - t0,
             "sections": sum(lv.sections for row in levels for lv in row),
             "workers": 0 if client is None else len(client.scheduler_info().get("workers", {}))}
    return Atlas(robot, request, levels, stats)


def run_map(client, function, args, keys, finished) -> None:
    """function(*args[i]) for each i, serially or on the Dask client; finished(*keys[i], result)."""
    if client is None:
        for key, arg in zip(keys, args):
            finished(*key, function(*arg))
        return
    from distributed import as_completed

    futures = {client.submit(function, *arg, pure=False): key for key, arg in zip(keys, args)}
    try:
        for future in as_completed(futures):
            finished(*futures[future], future.result())
    except BaseException:
        client.cancel(list(futures))  # canceled or failed: nothing keeps computing
        raise


#: Largest raster of the envelope mesh (voxels); the resolution is coarsened to fit.
MAX_VOXELS = 20_000_000


def envelope_mesh(result: Atlas, k: int = 0, resolution: float | None = None):
    """Triangle mesh (trimesh.Trimesh, metres) of orientation k's workspace
    envelope: each level's polygons rasterised at ``resolution`` (default alpha,
    coarser when the raster would exceed MAX_VOXELS), stacked over the altitudes,
    closed by empty layers below and above, and contoured by marching cubes
    (scikit-image) at 0.5.  Between levels the surface is interpolated linearly,
    so it is as good as dz is fine; the end caps lie dz / 2 beyond the first and
    last levels (the mesh's volume exceeds the trapezoidal one by about
    dz (A_first + A_last) / 2)."""
    import shapely
    import trimesh
    from skimage.measure import marching_cubes

    shapes = [lv.polygon for lv in result.levels[k]]
    nonempty = [s for s in shapes if not s.is_empty]
    if not nonempty:
        return trimesh.Trimesh()
    x0, y0, x1, y1 = shapely.union_all(nonempty).bounds
    r = float(resolution or result.request.alpha)
    while ((x1 - x0) / r + 3) * ((y1 - y0) / r + 3) * (len(shapes) + 2) > MAX_VOXELS:
        r *= 1.5
    xs = np.arange(x0 - r, x1 + 2 * r, r)
    ys = np.arange(y0 - r, y1 + 2 * r, r)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    volume = np.zeros((len(xs), len(ys), len(shapes) + 2), dtype=np.float32)
    for a, shape in enumerate(shapes):
        if not shape.is_empty:
            volume[:, :, a + 1] = shapely.contains_xy(shape, gx, gy)
    dz = result.request.dz
    vertices, faces, _, _ = marching_cubes(volume, level=0.5, spacing=(r, r, dz))
    vertices += np.array([xs[0], ys[0], result.altitudes[0] - dz])
    # scikit-image orients its triangles for (row, column, plane) axes; ours are
    # (x, y, z), a reflection: reverse each triangle so the normals point out.
    return trimesh.Trimesh(vertices=vertices, faces=faces[:, ::-1], process=True)


#: Schemes of a Dask scheduler address this product connects to.
SCHEDULER_SCHEMES = ("tcp", "tls")


def scheduler_address(address: str, field: str = "scheduler") -> str:
    """``address`` as ``scheme://host:port`` (scheme tcp or tls), the form
    compared against an allowlist; AtlasError naming ``field`` otherwise."""
    from urllib.parse import urlsplit

    text = str(address).strip()
    try:
        parts = urlsplit(text)
        port = parts.port
    except ValueError:
        parts, port = None, None
    if (parts is None or parts.scheme not in SCHEDULER_SCHEMES or not parts.hostname or port is None
            or parts.path not in ("", "/") or parts.query or parts.fragment or parts.username):
        raise AtlasError(f"{field}: got {short(text)}, expected a Dask scheduler address "
                         f"{' or '.join(s + '://host:port' for s in SCHEDULER_SCHEMES)}")
    host = parts.hostname if ":" not in parts.hostname else f"[{parts.hostname}]"
    return f"{parts.scheme}://{host.lower()}:{port}"


@dataclass(frozen=True)
class ClusterPolicy:
    """Which Dask clusters an atlas may use, set by whoever runs the process.

    A Dask client exchanges pickles with its scheduler and workers: connecting
    to a cluster means running the code it sends.  So a request (a ROS goal)
    names a scheduler only from ``allowed``, the operator's list (empty: none),
    and asks for at most ``max_workers`` local processes.  ``tls``: the
    (CA file, certificate, key) of Dask's TLS security, required for every
    connection when given.  ``source``: how the operator sets the allowlist,
    named in refusals."""

    allowed: tuple[str, ...] = ()
    max_workers: int = 1
    tls: tuple[str, str, str] | None = None
    source: str = "the allowlist"

    def __post_init__(self):
        object.__setattr__(self, "allowed", tuple(scheduler_address(a, self.source) for a in self.allowed))

    def check(self, workers: int, scheduler: str | None) -> str | None:
        """The normalised scheduler address (None: a local cluster or serial);
        AtlasError naming the field when the request is not allowed."""
        if not (isinstance(workers, (int, np.integer)) and 0 <= workers <= self.max_workers):
            raise AtlasError(f"workers: got {workers!r}, expected 0 (serial) to {self.max_workers} processes")
        if not scheduler:
            return None
        address = scheduler_address(scheduler)
        if address not in self.allowed:
            listed = ", ".join(self.allowed) if self.allowed else "empty"
            raise AtlasError(f"scheduler: {short(address)} is not in {self.source} ({short(listed)}); a Dask "
                             "cluster runs the code it sends, so only the operator's clusters are used")
        return address

    def security(self):
        """distributed.Security for the TLS files, or None."""
        if self.tls is None:
            return None
        from distributed.security import Security

        ca, cert, key = self.tls
        return Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key, require_encryption=True)


def make_client(workers: int, scheduler: str | None = None, timeout: float = 10.0,
                policy: ClusterPolicy | None = None):
    """A dask.distributed Client: of the cluster at ``scheduler`` (tcp:// or
    tls://host:port), or of an embedded LocalCluster of ``workers`` processes
    (one thread each, and numba's thread pool of one in each: the levels, not
    the poses of a wave, share the cores; the kernels release the GIL, and
    numba's on-disk cache, shared by every process of this installation, spares
    the workers any compiling).  None for workers 0.  ``policy`` (default: the
    caller's own scheduler allowed, up to 256 workers) is checked first."""
    import logging

    from distributed import Client, LocalCluster

    if policy is None:
        policy = ClusterPolicy(allowed=(scheduler,) if scheduler else (), max_workers=256,
                               source="--scheduler")
    address = policy.check(workers, scheduler)
    if address:
        try:
            return Client(address, timeout=timeout, security=policy.security())
        except (OSError, TimeoutError, ValueError, TypeError) as error:
            raise AtlasError(f"scheduler: cannot reach {short(address)} within {timeout:g} s "
                             f"({type(error).__name__}: {short(str(error))})") from None
    if workers <= 0:
        return None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR, env={"NUMBA_NUM_THREADS": "1"})
    return Client(cluster)


def close_client(client) -> None:
    if client is None:
        return
    cluster = getattr(client, "cluster", None)
    client.close()
    if cluster is not None:
        cluster.close()
