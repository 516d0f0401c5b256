"""Approximate border of a horizontal cross-section of the workspace (docs/method.md, section 5).

The cross-section fixes the altitude of G and the platform orientation; (x, y) is
free, on a grid of step ``alpha`` through the start pose.  The *alpha set* (heart)
of a pose is its 8 grid neighbours; a pose is an *alpha part of the border* when
it and its alpha set hold both in and out poses.

Initialisation marches from the start pose along +x, -x, +y, -y until the status
flips; both poses of each flip go to the work list L.  Propagation takes the
poses of L, keeps those that are alpha parts of the border, and puts their
unexamined alpha sets into L, until L is empty.  L is processed in *waves*: every
pose whose status a wave needs is solved in one batched Newton call, each seeded
with the IK solution of an adjacent pose.  Only poses next to the border are ever
solved.  With the tension condition, a redundant robot's out border poses are
then polished or, where Newton failed, solved alone, and the propagation goes
on from those that changed (docs/method.md, section 11: where the followed
family ends).

The grid is stored as flat arrays over a bounding region (default: the horizontal
bounding box of the winches, outside which a suspended robot cannot balance),
padded by one ring of cells that count as out with condition ``region``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..compiled import jit, threads
from ..errors import InputError
from ..kinematics.continuation import MAX_ITERATIONS, STALL_AFTER, kernel_model, with_limits
from ..kinematics.crane import kernel_solution, rotations_of, solution_rows, solve_ik
from ..kinematics.crane import newton as crane_newton
from ..kinematics.ik import SINGULAR_CONDITION, condition_number, escape_margin, newton, pose_geometry
from ..model import conditions as cond
from ..model.cable import tension_at_winch
from ..model.conditions import Condition, Limits, Solutions
from ..model.pose import MAX_COORDINATE, PoseError, matrix_to_rpy
from ..model.robot import ESCAPE_FX_FRACTION, ESCAPE_REST_RATIO, Robot
from . import propagation_kernel as K
from .polygons import PolygonalBorder, polygonal_border

UNKNOWN, IN, OUT = K.UNKNOWN, K.IN, K.OUT
#: Largest grid (cells over the bounding region, stored or not) of a request:
#: cell ids and grid coordinates stay exact far below it.  Only the cells the
#: propagation touches are stored.
MAX_CELLS = 1e12
#: ``truncated_reason`` when the border runs into the bounding region.
REGION_REASON = "the border reaches the bounding region"
#: Poses the compiled propagation solves between two looks at the time budget,
#: the cancel and the progress callback (about 3 ms of work).
CHUNK_POSES = 500
#: Sub-steps of the continuation retry from the seed's pose to a pose where plain
#: Newton failed.
RETRY_SUBSTEPS = 4
#: A failed continuation is labelled singular (a fold of the solution branch)
#: when the condition number at its last converged sub-step grew by this factor
#: over the seed's, or the determinant of the reduced Jacobian changed sign.
FOLD_GROWTH = 3.0
#: A progress callback is called at most this often [s] (and once per phase).
PROGRESS_INTERVAL = 0.25
#: ``truncated_reason`` of a propagation stopped by its ``cancel`` callable.
CANCELED = "canceled"
#: With the tension condition, a redundant robot's (n > 6) out border poses
#: are looked at again (docs/method.md, section 11): those with a solution of
#: their own are polished, those where Newton failed from every neighbour are
#: solved alone, as solve_ik starts (the family a section follows can end
#: where another holds the platform), and the propagation goes on from every
#: pose that changed, at most this many times.
ALONE_ROUNDS = 8
#: ... and no more once this many of them were not reached: where the poses
#: that fail are a region's, not a band where a family ends, solving them
#: alone costs milliseconds each for next to nothing.
ALONE_MISSES = 100
#: Newton iterations of a polished pose (a section's: MAX_ITERATIONS, with a
#: stall test): on frame-8-fully-constrained's 1 cm section (tension +
#: ground) 200 made 190 poses in in 15.1 s, ik.MAXIMISER_ITERATIONS (1000)
#: 191 in 22.5 s.
POLISH_ITERATIONS = 200

#: Progress report: {"phase": "start" | "march" | "propagation" | "polygons" | "done",
#: "poses_solved", "border_poses", "newton_iterations", "seconds"}.
Progress = Callable[[dict], None]


class SectionError(InputError):
    """A cross-section request that cannot be computed; the message names the field."""


@dataclass(frozen=True)
class SectionRequest:
    """A horizontal cross-section request, SI units.

    ``region``: (x_min, x_max, y_min, y_max) [m] bounding the poses solved.
    ``max_poses``: largest number of poses solved; ``time_budget`` [s] of compute.
    Exceeding either ends the propagation early with ``truncated`` set.
    """

    altitude: float  # m
    alpha: float  # m
    start: tuple[float, float]  # m
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    conditions: tuple = ()
    limits: Limits = Limits()
    max_poses: int = 500_000
    region: tuple[float, float, float, float] | None = None
    time_budget: float | None = None
    start_solution: np.ndarray | None = None  # (6, 3), else computed
    #: Tolerance [m] of the polygonal border's vertices, at most alpha / 2 in
    #: effect; None: no polygons.
    polygon_tolerance: float | None = 1e-3
    #: Threads that solve the poses of a wave and locate the polygon vertices;
    #: None: threads.default_threads() (numba's number for the calling thread).
    #: The result does not depend on it.
    threads: int | None = None


@dataclass
class CrossSection:
    """Border poses of a cross-section and statistics.

    Arrays over the n border poses: ``x``, ``y`` [m], ``inside`` (bool),
    ``condition`` (primary condition name, "none" for in poses), ``violated``
    (tuple of every condition name that holds), ``solutions`` (n, 6, 3) the IK
    solution each pose keeps (fx, fz [N], rest length [m]; an out pose without a
    solution of its own keeps that of the in neighbour it was solved from).
    """

    robot: str
    altitude: float
    alpha: float
    rpy: tuple[float, float, float]
    start: tuple[float, float]
    conditions: tuple[str, ...]
    x: np.ndarray
    y: np.ndarray
    inside: np.ndarray
    condition: np.ndarray
    violated: list[tuple[str, ...]]
    solutions: np.ndarray
    own_solution: np.ndarray
    solution_xy: np.ndarray
    stats: dict
    max_tension_at_winch: np.ndarray
    max_rest_length: np.ndarray
    #: Polygonal border (docs/method.md, section 6), when the request asked for it.
    polygons: PolygonalBorder | None = None
    #: The escape bound the section was computed with: rest-length ratio
    #: (inf: none) and fx fraction of the platform weight (0: none).
    escape_bound: tuple[float, float] = (ESCAPE_REST_RATIO, ESCAPE_FX_FRACTION)
    #: A crane's (3 to 5 cables) orientation per border pose, (n, 3) (roll,
    #: pitch, yaw) [rad]: that of the solution the pose keeps, its free angles
    #: solved (docs/method.md, section 11); None for every other robot.
    orientation: np.ndarray | None = None
    #: The bounding region (x_min, x_max, y_min, y_max) [m] the poses were
    #: solved in (the request's, else default_region's); the border poses of
    #: condition ``region`` lie one alpha outside it.  None: not recorded.
    region: tuple[float, float, float, float] | None = None

    @property
    def truncated(self) -> bool:
        return bool(self.stats["truncated"])

    def count_by_condition(self) -> dict[str, int]:
        names, counts = np.unique(self.condition, return_counts=True)
        return {str(n): int(c) for n, c in zip(names, counts)}

    def to_dict(self) -> dict:
        """The JSON shape of ``section`` (SI units)."""
        return {
            "robot": self.robot,
            "z": self.altitude,
            "alpha": self.alpha,
            "rpy": list(self.rpy),
            "start": list(self.start),
            "conditions": list(self.conditions),
            "points": [
                {"x": float(x), "y": float(y), "status": "in" if i else "out", "condition": str(c)}
                | ({"rpy": [float(v) for v in self.orientation[k]]} if self.orientation is not None and own else {})
                for k, (x, y, i, c, own) in enumerate(zip(self.x, self.y, self.inside, self.condition,
                                                          self.own_solution))
            ],
            "stats": dict(self.stats),
            "max_tension_at_winch": self.max_tension_at_winch.tolist(),
            "max_rest_length": self.max_rest_length.tolist(),
            "escape_bound": {"rest_length_ratio": self.escape_bound[0] if math.isfinite(self.escape_bound[0]) else None,
                             "fx_fraction": self.escape_bound[1] or None},
            **(self.polygons.as_dict() if self.polygons is not None else {}),
        }


def default_region(robot: Robot) -> tuple[float, float, float, float]:
    """Horizontal bounding box of the winch points, widened by the platform size
    and a metre: a suspended platform cannot balance outside it."""
    margin = robot.platform_size + 1.0
    lo = robot.winches[:, :2].min(axis=0) - margin
    hi = robot.winches[:, :2].max(axis=0) + margin
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def check_request(robot: Robot, request: SectionRequest) -> tuple[float, float, float, float]:
    if robot.free_angles and request.start_solution is not None:
        raise SectionError(f"start_solution: a start solution is not taken for a robot of {robot.n_cables} cables "
                           "(its free angles are solved at the start pose)")
    def finite(value, name, unit):
        if not isinstance(value, (int, float, np.floating)) or not math.isfinite(value):
            raise SectionError(f"{name}: got {value!r}, expected a finite number ({unit})")

    finite(request.altitude, "altitude", "m")
    if request.altitude < robot.ground_altitude:
        raise SectionError(
            f"altitude: got {request.altitude!r} m, expected at or above the ground altitude "
            f"{robot.ground_altitude!r} m (the platform cannot be underground)"
        )
    finite(request.alpha, "alpha", "m")
    if request.alpha <= 0:
        raise SectionError(f"alpha: got {request.alpha!r}, expected a positive grid step (m)")
    if len(request.start) != 2:
        raise SectionError(f"start: got {request.start!r}, expected (x, y) in m")
    for v in request.start:
        finite(v, "start", "m")
    for name, value in (("altitude", request.altitude), ("start", max(map(abs, request.start)))):
        if abs(value) > MAX_COORDINATE:
            raise SectionError(f"{name}: got {value!r} m, expected within {MAX_COORDINATE:g} m")
    if not isinstance(request.max_poses, (int, np.integer)) or request.max_poses < 1:
        raise SectionError(f"max_poses: got {request.max_poses!r}, expected a positive integer")
    if request.time_budget is not None and not (request.time_budget > 0):
        raise SectionError(f"time_budget: got {request.time_budget!r}, expected a positive duration (s)")
    why = threads.check(request.threads)
    if why:
        raise SectionError(f"threads: {why}")
    tol = request.polygon_tolerance
    if tol is not None and not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise SectionError(f"polygon_tolerance: got {tol!r}, expected a positive length (m)")
    region = default_region(robot) if request.region is None else tuple(float(v) for v in request.region)
    if len(region) != 4 or not all(math.isfinite(v) for v in region):
        raise SectionError(f"region: got {request.region!r}, expected finite (x_min, x_max, y_min, y_max) in m")
    floor = polygon_tolerance_floor(request.alpha, region, request.altitude)
    if tol is not None and tol < floor:
        raise SectionError(f"polygon_tolerance: got {tol!r} m, expected at least {floor:.3g} m (1e-9 alpha, and "
                           "far above the precision of the coordinates)")
    x_min, x_max, y_min, y_max = region
    if not (x_min < x_max and y_min < y_max):
        raise SectionError(f"region: got {region!r}, expected x_min < x_max and y_min < y_max (m)")
    sx, sy = request.start
    if not (x_min <= sx <= x_max and y_min <= sy <= y_max):
        raise SectionError(f"start: ({sx}, {sy}) lies outside the region {region} (m)")
    cells = ((x_max - x_min) / request.alpha + 3) * ((y_max - y_min) / request.alpha + 3)
    if cells > MAX_CELLS:
        raise SectionError(
            f"alpha: {request.alpha} m over the region {region} needs a grid of {cells:.3g} cells, "
            f"more than {MAX_CELLS:.3g}; use a larger alpha or a smaller region"
        )
    return region


def polygon_tolerance_floor(alpha: float, region, altitude: float) -> float:
    """The finest polygon tolerance [m] a section locates its vertices to:
    1e-9 of the grid step, and 1000 units in the last place of the largest
    coordinate (a vertex cannot be placed closer than the coordinates resolve)."""
    scale = max(1.0, abs(altitude), *(abs(float(v)) for v in region))
    return max(1e-9 * alpha, 1e3 * np.finfo(float).eps * scale)


def _grown(array: np.ndarray, length: int) -> np.ndarray:
    """``array`` with room for ``length`` rows (at least doubled when it grows), content kept."""
    if len(array) >= length:
        return array
    bigger = np.zeros((max(length, 2 * len(array)),) + array.shape[1:], dtype=array.dtype)
    bigger[: len(array)] = array
    return bigger


def _alpha_offsets(ny: int) -> np.ndarray:
    """Cell-id offsets of a pose's alpha set (its 8 neighbours), the kernels' order."""
    return np.array([ny, -ny, 1, -1, ny + 1, ny - 1, -ny + 1, -ny - 1], dtype=np.int64)


class _Field:
    """Read-only view of one per-cell array of the sparse grid, indexed by cell ids
    (cells never touched read as ``default``)."""

    def __init__(self, grid: "_SparseGrid", name: str, default):
        self.grid, self.name, self.default = grid, name, default

    def __getitem__(self, cells) -> np.ndarray:
        cells = np.asarray(cells, dtype=np.int64)
        slots = self.grid.slots_of(cells)
        values = getattr(self.grid, "_" + self.name)
        out = np.full(cells.shape, self.default, dtype=values.dtype)
        found = slots >= 0
        out[found] = values[slots[found]]
        return out


class _SparseGrid:
    """The cells a propagation touched, over the padded grid of a request.

    A cell's id is (i - i_lo) * ny + (j - j_lo) for the pose start + alpha (i, j);
    only touched cells are stored (propagation_kernel.py), the views ``status``,
    ``primary``, ``mask``, ``solution``, ``own`` look cells up by id.
    """

    def __init__(self, request: SectionRequest, region, n_conditions: int):
        alpha = request.alpha
        sx, sy = request.start
        x_min, x_max, y_min, y_max = region
        # Grid indices relative to the start pose, padded by one ring.
        self.i_lo = math.ceil((x_min - sx) / alpha - 1e-9) - 1
        i_hi = math.floor((x_max - sx) / alpha + 1e-9) + 1
        self.j_lo = math.ceil((y_min - sy) / alpha - 1e-9) - 1
        j_hi = math.floor((y_max - sy) / alpha + 1e-9) + 1
        self.nx, self.ny = i_hi - self.i_lo + 1, j_hi - self.j_lo + 1
        self.alpha, self.sx, self.sy = alpha, sx, sy
        self.frame = K.Frame(float(sx), float(sy), float(alpha), int(self.i_lo), int(self.j_lo), int(self.ny))
        self.shape = np.array([self.nx, self.ny, n_conditions], dtype=np.int64)  # region bit after the request's
        self.counters = np.zeros(K.N_COUNTERS, dtype=np.int64)
        self._allocate(1024)
        # The kernels' work lists and scratch (grown by _Propagation._kernel_arrays).
        self._pending, self._work, self._next, self._border = (np.zeros(0, dtype=np.int64) for _ in range(4))
        self._wave_nb = np.zeros((0, 8), dtype=np.int64)
        self.table_keys = np.full(2048, K.EMPTY, dtype=np.int64)
        self.table_slots = np.full(2048, K.EMPTY, dtype=np.int64)
        self.status = _Field(self, "status", UNKNOWN)
        self.primary = _Field(self, "primary", -1)
        self.mask = _Field(self, "mask", 0)
        self.solution = _Field(self, "kept", -1)
        self.own = _Field(self, "own", False)

    #: The per-slot arrays (``_<name>``) and their dtypes: the kernels' Cells
    #: (named there, in that order), then the slot's cell key.
    FIELDS = {**dict(zip(K.Cells._fields, (np.int8, np.int16, np.int64, np.int64, np.bool_, np.bool_, np.bool_,
                                           np.int64), strict=True)),
              "slot_cell": np.int64}

    def _allocate(self, capacity: int) -> None:
        for name, dtype in self.FIELDS.items():
            setattr(self, "_" + name, _grown(getattr(self, "_" + name, np.zeros(0, dtype=dtype)), capacity))

    def ensure(self, extra: int) -> None:
        """Room for ``extra`` more slots (arrays doubled, hash table kept half empty)."""
        need = int(self.counters[K.N_SLOTS]) + extra
        if need > len(self._status):
            capacity = len(self._status)
            while capacity < need:
                capacity *= 2
            self._allocate(capacity)
        if 2 * need > len(self.table_keys):
            size = len(self.table_keys)
            while size < 2 * need:
                size *= 2
            keys, slots = np.full(size, K.EMPTY, dtype=np.int64), np.full(size, K.EMPTY, dtype=np.int64)
            K.rehash(self.table_keys, self.table_slots, keys, slots)
            self.table_keys, self.table_slots = keys, slots

    @property
    def cells(self) -> K.Cells:
        return K.Cells(*(getattr(self, "_" + name) for name in K.Cells._fields))

    @property
    def table(self) -> K.Table:
        return K.Table(self.table_keys, self.table_slots, self._slot_cell)

    def slots_of(self, cells: np.ndarray) -> np.ndarray:
        flat = np.ascontiguousarray(cells, dtype=np.int64).ravel()
        out = np.empty(flat.size, dtype=np.int64)
        K.lookup_many(self.table_keys, self.table_slots, flat, out)
        return out.reshape(np.shape(cells))

    def slot(self, cell: int) -> int:
        """Slot of ``cell``, created when new."""
        self.ensure(1)
        return int(K.cell_slot(self.shape, self.cells, self.table, self.counters, np.int64(cell)))

    def cell(self, i: int, j: int) -> int:
        return (i - self.i_lo) * self.ny + (j - self.j_lo)

    def xy(self, cells: np.ndarray) -> np.ndarray:
        cells = np.asarray(cells, dtype=np.int64)
        i = cells // self.ny + self.i_lo
        j = cells % self.ny + self.j_lo
        # Rounded to a nanometre so that grid coordinates print as they are meant.
        return np.round(np.stack([self.sx + i * self.alpha, self.sy + j * self.alpha], axis=-1), 9)


class _Solutions:
    """Growable store of the IK solutions poses keep; its count is shared with the
    kernels (``counters[N_SOLUTIONS]``)."""

    def __init__(self, counters: np.ndarray, n_cables: int):
        self.counters = counters
        self.y = np.empty((1024, n_cables, 3))
        self.xy = np.empty((1024, 2))
        self.sign = np.empty(1024)
        self.condition = np.empty(1024)

    @property
    def n(self) -> int:
        return int(self.counters[K.N_SOLUTIONS])

    def ensure(self, extra: int) -> None:
        need = self.n + extra
        if need <= len(self.sign):
            return
        capacity = len(self.sign)
        while capacity < need:
            capacity *= 2
        for name in ("y", "xy", "sign", "condition"):
            old = getattr(self, name)
            new = np.empty((capacity,) + old.shape[1:])
            new[: len(old)] = old
            setattr(self, name, new)

    @property
    def arrays(self) -> K.Store:
        return K.Store(self.y, self.xy, self.sign, self.condition)

    def add(self, y, xy, sign, condition) -> np.ndarray:
        k = len(y)
        self.ensure(k)
        n = self.n
        self.y[n : n + k], self.xy[n : n + k] = y, xy
        self.sign[n : n + k], self.condition[n : n + k] = sign, condition
        self.counters[K.N_SOLUTIONS] += k
        return np.arange(n, n + k)


class _Propagation:
    """One cross-section: the start pose in Python (solve_ik), the march and the
    waves in compiled code (propagation_kernel.py), between whose chunks the time
    budget, the cancel and the progress callback are looked after."""

    def __init__(self, robot: Robot, request: SectionRequest, *, progress: Progress | None = None,
                 cancel: Callable[[], bool] | None = None):
        self.robot = robot
        self.request = request
        self._progress = progress
        self._cancel = cancel
        self._last_report = -math.inf
        region = check_request(robot, request)
        self.region = tuple(float(v) for v in region)
        self.rotation = np.asarray(request.rotation, dtype=float)
        try:
            self.conditions: tuple[Condition, ...] = cond.resolve(request.conditions)
        except cond.ConditionError as error:
            raise SectionError(str(error)) from None
        self.names = tuple(c.name for c in self.conditions) + (cond.REGION.name,)
        self.i_singular = self.names.index("singular")
        self.i_no_solution = self.names.index("no_solution")
        self.i_tension = self.names.index("tension") if "tension" in self.names else -1
        self.i_ground = self.names.index("ground") if "ground" in self.names else -1
        self.optional = [(k, c) for k, c in enumerate(self.conditions) if not c.solver]
        self.grid = _SparseGrid(request, region, len(self.conditions))
        self.store = _Solutions(self.grid.counters, solution_rows(robot))
        self.counters = self.grid.counters
        builtin = {c.name for c in cond.TABLE}
        self.codes = np.array([cond.MARGIN_CODES.get(c.name, 0) if c.name in builtin else 0
                               for c in self.conditions], dtype=np.int64)
        # Evaluated by the caller (PENDING): custom conditions.
        self.custom = [(k, c) for k, c in self.optional if self.codes[k] == 0]
        self.limits = cond.limits_vector(robot, request.limits)
        lever = np.ascontiguousarray(np.einsum("jk,ik->ij", self.rotation, robot.attachments))
        #: The robot as the continuation kernels take it (the polygons' edge
        #: events), the tension distribution within the request's limits.
        self.robot_model = with_limits(kernel_model(robot, MAX_ITERATIONS, STALL_AFTER), robot,
                                       request.limits.max_tension, request.limits.min_tension)
        self.model = K.SectionData(*self.robot_model, float(request.altitude), lever)
        self.labels = K.Labels(int(self.i_singular), int(self.i_no_solution), RETRY_SUBSTEPS, float(FOLD_GROWTH),
                               float(SINGULAR_CONDITION))
        self.threads = threads.default_threads() if request.threads is None else int(request.threads)
        if self.threads > 1:
            jit.materialize()  # numba's pool; on one thread the kernels may come from the AOT module
        self._solved_in_python = 0
        self._iterations_in_python = 0
        #: Out border poses looked at again (run): failed ones solved alone and
        #: those reached (solve_alone), those left as escaping (_escaping),
        #: those polished in (polish); the slots lifted in (lift).
        self.alone = self.reached_alone = self.escaping = self.polished = 0
        self._lifted_slots: set = set()
        self.border_poses = 0
        self.truncated_reason = ""
        self.t0 = time.perf_counter()

    @property
    def solved(self) -> int:
        return self._solved_in_python + int(self.counters[K.SOLVED])

    @property
    def iterations(self) -> int:
        return self._iterations_in_python + int(self.counters[K.ITERATIONS])

    # -- solving (for the start pose and the polygonal border) -----------------

    def _positions(self, xy: np.ndarray) -> np.ndarray:
        return np.c_[xy, np.full(len(xy), self.request.altitude)]

    def solutions_at(self, xy: np.ndarray, y: np.ndarray) -> Solutions:
        """The conditions' view of the kernels' solutions ``y`` at ``xy``."""
        positions = self._positions(xy)
        geometry = pose_geometry(self.robot, positions, rotations_of(self.robot, y, self.rotation))
        return Solutions.of(self.robot, positions, y[:, : self.robot.n_cables], geometry)

    def _condition_mask(self, xy: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, Solutions]:
        """Bit mask of the optional conditions violated by solutions y at xy."""
        sols = self.solutions_at(xy, y)
        mask = np.zeros(len(xy), dtype=np.int64)
        for k, c in self.optional:
            mask |= np.asarray(c.violated(self.robot, self.request.limits, sols), dtype=bool).astype(np.int64) << k
        return mask, sols

    def solve_from(self, xy: np.ndarray, seed_ids: np.ndarray, model: K.SectionData | None = None,
                   ground: int = K.NO_GROUND_PASS):
        """Solve poses ``xy`` (n, 2) from stored solutions ``seed_ids`` as the
        propagation does (propagation_kernel.solve_pose, without the prediction:
        these poses lie on no line of solved poses), with ``model`` (None: the
        section's) and a redundant robot's distribution running the ground's
        pass as ``ground`` says (propagation_kernel.solve_points, :meth:`lift`);
        returns (fine, y, sign, condition, failed_label) over the poses."""
        n = len(xy)
        y = np.empty((n, solution_rows(self.robot), 3))
        fine, sign, condition = np.zeros(n, dtype=np.bool_), np.zeros(n), np.zeros(n)
        label = np.full(n, -1, dtype=np.int64)
        K.solve_points(self.model if model is None else model, self.labels, self.limits, int(ground),
                       np.ascontiguousarray(xy, dtype=float),
                       np.ascontiguousarray(seed_ids, dtype=np.int64), self.store.arrays, y, fine, sign, condition,
                       label, self.counters, self.threads)
        return fine, y, sign, condition, label

    # -- budgets, cancel, progress -----------------------------------------------

    def canceled(self) -> bool:
        """True once the caller's cancel callable said so (it is then not asked again)."""
        if self.truncated_reason == CANCELED:
            return True
        if self._cancel is not None and self._cancel():
            self.truncated_reason = CANCELED
            return True
        return False

    def report(self, phase: str, force: bool = False) -> None:
        """Call the progress callback, at most every PROGRESS_INTERVAL seconds."""
        now = time.perf_counter()
        if self._progress is None or not (force or now - self._last_report >= PROGRESS_INTERVAL):
            return
        self._last_report = now
        self._progress({"phase": phase, "poses_solved": self.solved, "border_poses": self.border_poses,
                        "newton_iterations": self.iterations, "seconds": now - self.t0})

    def _time_left(self) -> bool:
        if self.canceled():
            return False
        budget = self.request.time_budget
        if budget is not None and time.perf_counter() - self.t0 > budget:
            self.truncated_reason = f"time budget of {budget} s reached"
            return False
        return True

    def _budget_reached(self, where: str = "") -> None:
        self.truncated_reason = f"pose budget of {self.request.max_poses} poses reached" + (f" {where}" if where else "")

    def count_solved(self, poses: int, iterations: int) -> None:
        """Poses and Newton iterations solved outside the propagation's counters."""
        self._solved_in_python += poses
        self._iterations_in_python += iterations

    def work_left(self, n_next: int, where: str) -> bool:
        """Whether ``n_next`` more poses fit the pose and time budgets (and no cancel);
        for the polygon phase, which counts against the same budgets."""
        if self.truncated_reason and self.truncated_reason != REGION_REASON:
            return False
        if self.solved + n_next > self.request.max_poses:
            self._budget_reached(where)
            return False
        return self._time_left()

    def _complete_pending(self) -> None:
        """Add the custom conditions' bits to the masks of the poses just solved."""
        g = self.grid
        slots = g._pending[: int(self.counters[K.N_PENDING])]
        xy = g.xy(g._slot_cell[slots])
        sols = self.solutions_at(xy, self.store.y[g._kept[slots]])
        for k, c in self.custom:
            hit = np.asarray(c.violated(self.robot, self.request.limits, sols), dtype=bool)
            g._mask[slots[hit]] |= np.int64(1) << k

    # -- the algorithm ---------------------------------------------------------

    def start(self) -> int:
        """Solve the start pose the way solve_ik does (statics, continuation, then
        the multi-start search), or from the request's start solution."""
        g = self.grid
        c0 = g.cell(0, 0)
        xy = g.xy(np.array([c0]))
        position = self._positions(xy)[0]
        where = f"({xy[0, 0]}, {xy[0, 1]}, {self.request.altitude}) m"
        try:
            solutions = solve_ik(self.robot, position, self.rotation, initial_guess=self.request.start_solution)
        except PoseError as error:
            raise SectionError(f"start: {error}") from None
        self._solved_in_python += 1
        if not solutions:
            raise SectionError(f"start: no IK solution reached at {where}")
        y = kernel_solution(self.robot, solutions[0].unknowns, solutions[0].rpy)[None]
        self._iterations_in_python += solutions[0].iterations
        condition, sign = self._branch(position, y)
        if not condition[0] < SINGULAR_CONDITION:
            raise SectionError(f"start: the pose {where} is singular")
        if "escaped" in solutions[0].flags:
            raise SectionError(f"start: the solution at {where} has escaped ({self.robot.escape_bound_text}): "
                               "no solution of the workspace")
        ids = self.store.add(y, xy, sign, condition)
        mask, _ = self._condition_mask(xy, y)
        slot = g.slot(c0)
        g._mask[slot], g._kept[slot], g._own[slot] = mask[0], ids[0], True
        K.decide_pending(g.cells, np.array([slot], dtype=np.int64), 1)  # status, primary from the mask
        if g._status[slot] != IN:
            names = [n for k, n in enumerate(self.names) if mask[0] >> k & 1]
            raise SectionError(f"start: the pose {where} is out of the workspace ({', '.join(names)})")
        return c0

    def _branch(self, position: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(condition, sign) (1,) of a solution ``y`` (1, rows, 3) at ``position``."""
        if self.robot.free_angles:  # the crane's own Newton, converged: its branch
            _, _, c, s = crane_newton(self.robot, position, y[0], max_iterations=0, backtracks=0)
            return np.array([c]), np.array([s])
        return condition_number(self.robot, pose_geometry(self.robot, position[None], self.rotation), y)

    def _failed(self, slots: np.ndarray) -> np.ndarray:
        """Whether each slot is a failed pose: out, ``no_solution`` or
        ``singular``, with no solution of its own, not padding (bool per slot)."""
        g = self.grid
        return (np.isin(g._primary[slots], (self.i_singular, self.i_no_solution)) & ~g._own[slots]
                & ~g._padding[slots] & (g._status[slots] == OUT))

    @staticmethod
    def _untried(slots: np.ndarray, tried: set) -> np.ndarray:
        """The distinct ``slots`` (sorted) not in ``tried``, which then holds them."""
        fresh = np.array([c for c in np.unique(slots).tolist() if c not in tried], dtype=np.int64)
        tried.update(fresh.tolist())
        return fresh

    def polish(self, border: np.ndarray, tried: set) -> np.ndarray:
        """The border poses of ``border`` out by the tension condition with a
        solution of their own, not in ``tried``: Newton at the pose again from
        that solution, with POLISH_ITERATIONS iterations and no stall test (a
        section's budget can stop the distribution's ascent short of
        its maximiser, or its sharpening on a member that misses a margin:
        docs/method.md, section 11).  A pose whose polished solution meets
        every condition keeps it (its status in); returns those slots."""
        g = self.grid
        over = (g._mask[border] >> self.i_tension) & 1 == 1
        candidates = self._untried(border[over & (g._status[border] == OUT) & g._own[border] & ~g._padding[border]],
                                   tried)
        if not candidates.size or not self.work_left(candidates.size, "while polishing out border poses"):
            return np.empty(0, dtype=np.int64)
        kept = self._keep_if_in(candidates, self._polish_model())
        self.polished += int(kept.size)
        return kept

    def _polish_model(self) -> K.SectionData:
        """The section's model with POLISH_ITERATIONS and no stall test."""
        return self.model._replace(max_iterations=POLISH_ITERATIONS, stall_after=-1)

    def _keep_if_in(self, slots: np.ndarray, model: K.SectionData | None = None,
                    ground: int = K.NO_GROUND_PASS, seeds: np.ndarray | None = None) -> np.ndarray:
        """Newton at ``slots`` again, each from its own solution (or from the
        stored solutions ``seeds``), with ``model`` and ``ground``
        (:meth:`solve_from`); the slots whose new solution meets every
        condition keep it (:meth:`_keep`); returns those slots."""
        g = self.grid
        xy = g.xy(g._slot_cell[slots])
        fine, y, sign, condition, _ = self.solve_from(xy, g._kept[slots] if seeds is None else seeds, model,
                                                      ground=ground)
        fine = np.flatnonzero(fine)
        mask, _ = self._condition_mask(xy[fine], y[fine])
        take = fine[mask == 0]
        if take.size:
            self._keep(slots[take], y[take], sign[take], condition[take])
        return slots[take]

    def solve_alone(self, border: np.ndarray, tried: set) -> np.ndarray:
        """The failed border poses of ``border`` (Newton failed from every
        neighbour: ``no_solution``, ``singular``) not in ``tried``, solved from
        nothing as solve_ik starts (:meth:`_solve_one_alone`), but for those
        where Newton from an in neighbour's solution reaches an escaped one (the
        family followed goes on, beyond the escape bound).  A pose reached gets
        that solution as its own, its conditions and status, and the failed
        poses next to it are solved again from it (:meth:`_flood`).  Returns
        the slots that got a solution, to propagate from.  Budgets, cancel and
        ALONE_MISSES stop it between poses."""
        g = self.grid
        candidates = self._untried(border[self._failed(border)], tried)
        candidates = candidates[~self._escaping(candidates)]
        changed = []
        for slot in candidates.tolist():
            if g._own[slot]:
                continue  # reached from a pose solved before it
            if not self.work_left(1, "while solving failed border poses alone"):
                break
            if self.alone - self.reached_alone >= ALONE_MISSES:
                break
            reached = self._solve_one_alone(slot)
            if reached is not None:
                changed += self._flood(reached)
            self.report("propagation")
        return np.array(sorted(changed), dtype=np.int64)

    def _solve_one_alone(self, slot: int) -> np.ndarray | None:
        """solve_ik at failed ``slot`` without its multi-start search (the
        straight-cable start and the continuation); its first solution that has
        not escaped kept as the slot's own (the slot, as an array), None when
        none is reached or it is singular."""
        g = self.grid
        xy = g.xy(g._slot_cell[[slot]])
        position = self._positions(xy)[0]
        try:
            solutions = solve_ik(self.robot, position, self.rotation, search_seeds=0)
        except PoseError:
            solutions = []
        self.count_solved(1, sum(s.iterations for s in solutions[:1]))
        self.alone += 1
        solutions = [s for s in solutions if "escaped" not in s.flags]
        if not solutions:
            return None
        y = kernel_solution(self.robot, solutions[0].unknowns, solutions[0].rpy)[None]
        condition, sign = self._branch(position, y)
        if not condition[0] < SINGULAR_CONDITION:
            return None
        slots = np.array([slot], dtype=np.int64)
        self._keep(slots, y, sign, condition)
        self.reached_alone += 1
        return slots

    def _keep(self, slots: np.ndarray, y: np.ndarray, sign: np.ndarray, condition: np.ndarray) -> None:
        """Solutions ``y`` become the own solutions of failed ``slots``: their
        conditions' mask, status and primary condition; the waves examine them
        again."""
        g = self.grid
        xy = g.xy(g._slot_cell[slots])
        ids = self.store.add(y, xy, sign, condition)
        g._mask[slots], _ = self._condition_mask(xy, y)
        g._kept[slots], g._own[slots], g._examined[slots] = ids, True, False
        K.decide_pending(g.cells, slots, len(slots))

    def _flood(self, slots: np.ndarray, targets_of=None, tried: set | None = None) -> list:
        """From ``slots``, just given solutions of their own, Newton (as the
        propagation's, from one seed) to their neighbours that ``targets_of``
        picks (None: the failed ones, :meth:`_failed`), and on from those it
        reaches.  With ``tried`` (the ground's, :meth:`lift`) a neighbour is
        solved once, with the ground's pass from the member of the pose that
        reached it, and reached when that meets every condition
        (:meth:`_lift_slots`).  Returns every slot that got a solution."""
        g = self.grid
        lifting = tried is not None
        changed = slots.tolist()
        frontier = slots
        while frontier.size:
            nb = g.slots_of(g._slot_cell[frontier][:, None] + _alpha_offsets(g.ny))
            picked = (nb >= 0) & (targets_of or self._failed)(np.maximum(nb, 0))
            targets: dict[int, int] = {}
            for k, m in zip(*np.nonzero(picked)):  # row by row: a target's seed is its first frontier pose's
                if not lifting or int(nb[k, m]) not in tried:
                    targets.setdefault(int(nb[k, m]), int(g._kept[frontier[k]]))
            where = "while lifting cables off the ground" if lifting else "while solving failed border poses alone"
            if not targets or not self.work_left(len(targets), where):
                break
            order = np.array(sorted(targets), dtype=np.int64)
            seeds = np.array([targets[m] for m in order.tolist()], dtype=np.int64)
            if lifting:
                tried.update(order.tolist())
                frontier = self._lift_slots(order, seeds=seeds)
            else:
                fine, y, sign, condition, _ = self.solve_from(g.xy(g._slot_cell[order]), seeds)
                frontier = order[fine]
                if frontier.size:
                    self._keep(frontier, y[fine], sign[fine], condition[fine])
            changed += frontier.tolist()
        return changed

    def _lift_slots(self, slots: np.ndarray, model: K.SectionData | None = None,
                    seeds: np.ndarray | None = None) -> np.ndarray:
        """:meth:`_keep_if_in` with the ground's pass: from each slot's own
        solution, its tension optimum, or with ``seeds`` (lifted neighbours'
        members) from those alone (propagation_kernel.GROUND_ONLY: a member
        within every margin nearby, from which the pass either stays within
        them or gives up near the largest smallest margin); the slots lifted in
        are counted (``poses_lifted_in``) and their polygon edges bisected with
        the pass (:meth:`lifted_cells`)."""
        ground = K.GROUND_PASS if seeds is None else K.GROUND_ONLY
        kept = self._keep_if_in(slots, model, ground=ground, seeds=seeds)
        self._lifted_slots.update(kept.tolist())
        return kept

    def lifted_cells(self) -> np.ndarray:
        """The cells whose solution the ground's pass lifted (:meth:`lift`)."""
        return self.grid._slot_cell[np.array(sorted(self._lifted_slots), dtype=np.int64)]

    def _grounded(self, slots: np.ndarray) -> np.ndarray:
        """Whether each slot is out by the ground condition with a solution of
        its own, not padding (bool per slot)."""
        g = self.grid
        return (((g._mask[slots] >> self.i_ground) & 1 == 1) & (g._status[slots] == OUT) & g._own[slots]
                & ~g._padding[slots])

    def lift(self, border: np.ndarray, tried: set) -> np.ndarray:
        """The border poses of ``border`` out by the ground condition with a
        solution of their own, not in ``tried``: Newton at the pose from that
        solution with the ground's pass (a redundant robot's distribution with
        the cables' ground margins too, where its tension optimum leaves a
        cable on the ground: docs/method.md, section 11), POLISH_ITERATIONS
        iterations and no stall test; the flood's poses get the pass's own
        budget (ik_kernel.GROUND_ITERATIONS).  A pose whose member
        meets every condition keeps it (its status in), and its neighbours out
        by the ground are lifted from it in turn (:meth:`_flood`).  The waves
        do not run that pass, which fails, at a cost, at every pose beyond a
        border the ground draws.  Returns the slots that got a solution."""
        candidates = self._untried(border[self._grounded(border)], tried)
        if not candidates.size or not self.work_left(candidates.size, "while lifting cables off the ground"):
            return np.empty(0, dtype=np.int64)
        kept = self._lift_slots(candidates, self._polish_model())
        if not kept.size:
            return np.empty(0, dtype=np.int64)
        changed = self._flood(kept, self._grounded, tried)
        self.report("propagation")
        return np.array(sorted(changed), dtype=np.int64)

    def _escaping(self, slots: np.ndarray) -> np.ndarray:
        """Whether Newton from the own solution of each slot's first in
        neighbour converges to an escaped solution (bool per slot)."""
        g = self.grid
        out = np.zeros(len(slots), dtype=bool)
        if not len(slots):
            return out
        nb = g.slots_of(g._slot_cell[slots][:, None] + _alpha_offsets(g.ny))
        seeds = np.full(len(slots), -1)
        for k in range(len(slots)):
            for m in nb[k]:
                if m >= 0 and g._own[m] and g._status[m] == IN:
                    seeds[k] = g._kept[m]
                    break
        has = seeds >= 0
        if not has.any():
            return out
        xy = g.xy(g._slot_cell[slots[has]])
        geometry = pose_geometry(self.robot, self._positions(xy), self.rotation)
        result = newton(self.robot, geometry, self.store.y[seeds[has]])
        self.count_solved(int(has.sum()), int(result.iterations.sum()))
        escaped = result.converged & (escape_margin(self.robot, geometry, result.y) > 0)
        out[np.flatnonzero(has)[escaped]] = True
        self.escaping += int(escaped.sum())
        return out

    def border_now(self, border: np.ndarray) -> np.ndarray:
        """The slots of ``border`` (the kernels' list, with repeats once poses
        were solved alone) that are alpha parts of the border with the statuses
        as they are now, each once, in the order first listed; the padding
        cells listed stay."""
        g = self.grid
        _, first = np.unique(border, return_index=True)
        border = border[np.sort(first)]
        cells = g._slot_cell[border]
        inside = np.c_[g._status[border] == IN, g.status[cells[:, None] + _alpha_offsets(g.ny)] == IN]
        return border[(inside.any(axis=1) & ~inside.all(axis=1)) | g._padding[border]]

    def _kernel_arrays(self, extra: int) -> None:
        g = self.grid
        g.ensure(extra)
        self.store.ensure(extra)
        for name, length in (("_pending", 9 * extra), ("_work", extra), ("_next", extra), ("_border", extra),
                             ("_wave_nb", extra)):
            setattr(g, name, _grown(getattr(g, name), length))

    def march(self, c0: int) -> np.ndarray:
        """March along +x, -x, +y, -y until the status flips; the flip pairs (slots)."""
        g = self.grid
        state = np.zeros(9, dtype=np.int64)
        self._kernel_arrays(64)
        while True:
            code = K.march(self.model, self.labels, self.codes, self.limits, g.frame, g.shape, g.cells, g.table,
                           self.store.arrays, self.counters, np.int64(c0), self.request.max_poses, g._work,
                           g._pending, bool(self.custom), state, self.threads)
            if code == K.GROW:
                self._kernel_arrays(2 * len(g._work))
            elif code == K.PENDING:
                self._complete_pending()
            elif code == K.BUDGET:
                self._budget_reached()
                return np.empty(0, dtype=np.int64)
            else:
                self.report("march")
                return g._work[: int(self.counters[K.N_WORK])].copy()

    def propagate(self, work: np.ndarray) -> np.ndarray:
        """The waves, from the march's flip pairs; returns the border slots."""
        g = self.grid
        self._kernel_arrays(max(1024, 9 * len(work)))
        g._work[: len(work)] = work
        self.counters[K.N_WORK] = len(work)
        while True:
            code = K.run_waves(self.model, self.labels, self.codes, self.limits, g.frame, g.shape, g.cells, g.table,
                               self.store.arrays, self.counters, g._work, g._next, g._border,
                               self.request.max_poses - self._solved_in_python, CHUNK_POSES, g._pending,
                               bool(self.custom), g._wave_nb, self.threads)
            self.border_poses = int(self.counters[K.N_BORDER])
            if code == K.DONE:
                break
            if code == K.GROW:
                self._kernel_arrays(2 * max(len(g._next), 9 * int(self.counters[K.N_WORK])))
            elif code == K.PENDING:
                self._complete_pending()
            elif code == K.BUDGET:
                self._budget_reached()
                break
            self.report("propagation")
            if not self._time_left():
                break
        return g._border[: int(self.counters[K.N_BORDER])].copy()

    def run(self) -> CrossSection:
        self.report("start", force=True)
        c0 = self.start()
        work = self.march(c0)
        if self.truncated_reason or not self._time_left():
            border = np.empty(0, dtype=np.int64)
        else:
            border = self.propagate(work)
            if self.robot.n_cables > 6 and (self.i_tension >= 0 or self.i_ground >= 0):
                tried: set = set()
                polished: set = set()
                lifted: set = set()
                for _ in range(ALONE_ROUNDS):
                    if not self.work_left(0, ""):  # (a budget or a cancel stopped the propagation)
                        break
                    reached = np.empty(0, dtype=np.int64)
                    if self.i_tension >= 0:
                        reached = np.union1d(self.polish(border, polished), self.solve_alone(border, tried))
                    if self.i_ground >= 0:
                        reached = np.union1d(reached, self.lift(border, lifted))
                    if not reached.size:
                        break
                    border = self.propagate(reached)
                if tried or self.polished or self._lifted_slots:
                    border = self.border_now(border)
                    self.border_poses = int(border.size)
        result = self._result(border)
        # A border cut by a budget still gets its chains; its vertices are then
        # not moved onto the crossing (the budget is spent: work_left).
        if self.request.polygon_tolerance is not None and not self.canceled():
            self.report("polygons", force=True)
            t0 = time.perf_counter()
            tolerance = min(self.request.polygon_tolerance, self.request.alpha / 2)
            result.polygons = polygonal_border(self, self.grid._slot_cell[border], tolerance)
            result.stats["polygon_seconds"] = time.perf_counter() - t0
            result.stats["polygon_poses_solved"] = result.polygons.stats["poses_solved"]
            # Totals of the request, as the last progress report; the propagation's apart.
            result.stats["poses_solved"] = self.solved
            result.stats["newton_iterations"] = self.iterations
            result.stats["polygon_vertices"] = result.polygons.stats["vertices"]
            if self.truncated_reason and not result.stats["truncated"]:  # cut while locating the vertices
                result.stats.update(truncated=True, truncated_reason=self.truncated_reason)
        result.stats["seconds"] = time.perf_counter() - self.t0  # the whole request, polygons included
        self.report("done", force=True)
        return result

    def _result(self, border: np.ndarray) -> CrossSection:
        """The result over the border slots."""
        g, store = self.grid, self.store
        xy = g.xy(g._slot_cell[border])
        inside = g._status[border] == IN
        names = np.array(("none",) + self.names, dtype=object)
        condition = names[g._primary[border].astype(int) + 1]
        masks = g._mask[border].tolist()
        named = {m: tuple(n for k, n in enumerate(self.names) if m >> k & 1) for m in set(masks)}  # a few masks
        violated = [named[m] for m in masks]
        kept = g._kept[border]
        has = kept >= 0  # region cells have none
        kept_y = np.full((border.size, solution_rows(self.robot), 3), np.nan)
        kept_y[has] = store.y[kept[has]]
        n = self.robot.n_cables
        solutions = np.ascontiguousarray(kept_y[:, :n])
        orientation = np.ascontiguousarray(kept_y[:, n]) if self.robot.free_angles else None
        solution_xy = np.full((border.size, 2), np.nan)
        solution_xy[has] = store.xy[kept[has]]
        max_t = np.zeros(self.robot.n_cables)
        max_l = np.zeros(self.robot.n_cables)
        if np.any(inside):
            s = solutions[inside]
            w = self.robot.cable_weights
            max_t = tension_at_winch(s[..., 0], s[..., 1], s[..., 2], w).max(axis=0)
            max_l = s[..., 2].max(axis=0)
        # Poses at the bounding region mean the border was cut there.
        hit_region = bool(np.any(condition == cond.REGION.name))
        if hit_region and not self.truncated_reason:
            self.truncated_reason = REGION_REASON
        stats = {
            "poses_solved": self.solved,  # then with the polygons' (compute)
            "propagation_poses_solved": self.solved,
            "newton_iterations": self.iterations,
            "propagation_newton_iterations": self.iterations,
            "seconds": time.perf_counter() - self.t0,
            "propagation_seconds": time.perf_counter() - self.t0,
            "truncated": bool(self.truncated_reason),
            "truncated_reason": self.truncated_reason,
            "border_poses": int(border.size),
            "waves": int(self.counters[K.WAVES]),
            "continuation_retries": int(self.counters[K.RETRIES]),
            "cells_stored": int(self.counters[K.N_SLOTS]),
            "poses_solved_alone": self.alone,
            "poses_reached_alone": self.reached_alone,
            "poses_escaping": self.escaping,
            "poses_polished_in": self.polished,
            "poses_lifted_in": len(self._lifted_slots),
        }
        return CrossSection(
            robot=self.robot.name,
            altitude=float(self.request.altitude),
            alpha=float(self.request.alpha),
            rpy=matrix_to_rpy(self.rotation),
            start=(float(self.request.start[0]), float(self.request.start[1])),
            conditions=tuple(c.name for c in self.conditions),
            x=xy[:, 0],
            y=xy[:, 1],
            inside=inside,
            condition=condition.astype(str),
            violated=violated,
            solutions=solutions,
            own_solution=g._own[border],
            solution_xy=solution_xy,
            stats=stats,
            max_tension_at_winch=max_t,
            max_rest_length=max_l,
            escape_bound=(self.robot.escape_rest_ratio, self.robot.escape_fx_fraction),
            orientation=orientation,
            region=self.region,
        )


def cross_section(robot: Robot, request: SectionRequest, *, progress: Progress | None = None,
                  cancel: Callable[[], bool] | None = None) -> CrossSection:
    """Border of one horizontal cross-section of the workspace (docs/method.md, section 5).

    ``progress`` is called with a report dict (see :data:`Progress`) at most every
    PROGRESS_INTERVAL seconds.  ``cancel`` is polled between waves; once it returns
    True the propagation stops and the result holds what was computed so far,
    ``truncated`` with reason ``"canceled"`` (no polygons are located then).
    """
    return _Propagation(robot, request, progress=progress, cancel=cancel).run()
