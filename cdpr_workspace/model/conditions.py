"""Outside conditions of the workspace (docs/method.md, section 4): one object per condition,
all in one table.

A pose is *out* when at least one outside condition holds.  ``singular`` and
``no_solution`` are decided by the solver and are always on; the others are
evaluated on a converged IK solution and are switched on per request.  When
several hold, all are recorded and the *primary* one is the first in
:data:`TABLE` order (solver conditions first, then tension, ground, minimal
tension, rest length, then custom conditions in the order given).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..compiled.jit import kernel
from ..errors import InputError
from . import cable
from .cable import lowest_point_scalar, max_tension_scalar, min_tension_scalar
from .interference import pair_table, worst_pair, worst_pairs
from .stability import margin_scalar, margins_of, stiffness_of
from .config_file import short
from .robot import Robot


class ConditionError(InputError):
    """An unknown condition name or a bad limit; the message names the field."""


#: The limits of :class:`Limits` and their units.
LIMIT_UNITS = {"max_tension": "N", "min_tension": "N", "min_rest_length": "m", "max_rest_length": "m",
               "ground_altitude": "m"}


@dataclass(frozen=True)
class Limits:
    """Limits of the optional conditions, SI units; None means the robot's value
    (tension) or no limit."""

    max_tension: float | None = None  # N, every cable's; default: each cable's own
    min_tension: float | None = None  # N
    min_rest_length: float | None = None  # m
    max_rest_length: float | None = None  # m
    ground_altitude: float | None = None  # m, default: the robot's ground

    def __post_init__(self) -> None:
        """Every front end's limits are checked here, once: ConditionError, naming
        the field, for a value that is not a finite number (a negative one, but
        for the ground's altitude) or limits no pose can meet."""
        for name, unit in LIMIT_UNITS.items():
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ConditionError(f"{name}: got {value!r}, expected a finite number ({unit}) or none")
            if value < 0 and name != "ground_altitude":
                raise ConditionError(f"{name}: got {value!r}, expected a non-negative number ({unit})")
        pairs = (("min_rest_length", "max_rest_length", "m"), ("min_tension", "max_tension", "N"))
        for lo, hi, unit in pairs:
            a, b = getattr(self, lo), getattr(self, hi)
            if a is not None and b is not None and a > b:
                raise ConditionError(f"{lo}: got {a!r} {unit}, more than {hi} {b!r} {unit}: no pose can meet both")


@dataclass(frozen=True)
class Solutions:
    """What a condition may look at, for n poses with a converged IK solution.

    ``positions`` (n, 3) of G [m]; ``y`` (n, 6, 3) fx, fz [N], rest length [m];
    cable quantities (n, 6): tensions [N] at both ends, minimal tension [N],
    lowest point altitude [m]; the poses' geometry (ik.pose_geometry): each
    platform point's horizontal distance ``x_b`` and height ``z_b`` from its
    winch [m] (n, 6), the horizontal unit vectors ``directions`` (n, 6, 2)
    from the winches towards them and the ``levers`` R b_i (n, 6, 3) [m] (None
    when the caller has no geometry: interference and stability then cannot
    be evaluated).
    """

    positions: np.ndarray
    y: np.ndarray
    tension_at_winch: np.ndarray
    tension_at_platform: np.ndarray
    min_tension: np.ndarray
    lowest_point_z: np.ndarray
    x_b: np.ndarray | None = None
    z_b: np.ndarray | None = None
    directions: np.ndarray | None = None
    levers: np.ndarray | None = None  # (n, 6, 3) R b_i [m]

    @property
    def rest_length(self) -> np.ndarray:
        return self.y[..., 2]

    @property
    def max_tension(self) -> np.ndarray:
        """Largest tension along each cable (at one of its ends) [N]."""
        return np.maximum(self.tension_at_winch, self.tension_at_platform)

    def take(self, index) -> "Solutions":
        """The same quantities for a subset of the poses."""
        return Solutions(*(None if getattr(self, f.name) is None else getattr(self, f.name)[index]
                           for f in dataclasses.fields(self)))

    @classmethod
    def of(cls, robot: Robot, positions: np.ndarray, y: np.ndarray, geometry) -> "Solutions":
        """The quantities of solutions ``y`` (n, 6, 3) at ``positions`` (n, 3),
        whose ``geometry`` is ik.pose_geometry's."""
        w, ea = robot.cable_weights, robot.stiffnesses
        fx, fz, l0 = y[..., 0], y[..., 1], y[..., 2]
        return cls(
            positions,
            y,
            cable.tension_at_winch(fx, fz, l0, w),
            cable.tension_at_platform(fx, fz),
            cable.min_tension(fx, fz, l0, w),
            robot.winches[:, 2] + cable.lowest_point(fx, fz, l0, w, ea, geometry.z_b),
            geometry.x_b,
            geometry.z_b,
            geometry.u,
            geometry.lever,
        )


@dataclass(frozen=True)
class Condition:
    """One outside condition: ``violated(robot, limits, solutions)`` -> (n,) bool.

    ``solver`` conditions (singular, no_solution) are decided by Newton itself and
    have no ``violated`` function.  ``margin(robot, limits, solutions)`` -> (n,),
    when given, is continuous in the pose, positive exactly where the condition
    is violated, in metres or as a fraction of the limit; the polygonal border
    uses it to put a vertex on the crossing (regula falsi) rather than bisect.
    """

    name: str
    description: str
    violated: Callable[[Robot, Limits, Solutions], np.ndarray] | None = field(default=None, compare=False)
    #: Figure colour: the Okabe-Ito palette (colour-blind safe), keeping the
    #: paper's singular blue, tension black and ground red.
    colour: str = "#F0E442"
    margin: Callable[[Robot, Limits, Solutions], np.ndarray] | None = field(default=None, compare=False)

    @property
    def solver(self) -> bool:
        return self.violated is None


# Margins: positive where violated.  Each condition is "margin > 0", so the
# violated function and the margin cannot disagree.  The formulas are written
# once, compiled (margin_of), for one pose: the compiled propagation calls them
# directly and the functions below batch them over poses.

#: Codes of the built-in optional conditions in the compiled kernels.
MARGIN_CODES = {"tension": 1, "ground": 2, "min_tension": 3, "rest_length": 4, "interference": 5, "stability": 6}
#: The codes whose margin needs the pose's geometry (violated_bits computes it;
#: margin_of, which has no geometry, answers nan).
INTERFERENCE_CODE = 5
STABILITY_CODE = 6
#: The ground's code, which a redundant robot's tension distribution also
#: reads (continuation_kernel.request_workspace), and where the ground
#: altitude [m] sits in limits_vector.
GROUND_CODE, GROUND_AT = 2, 1
#: Where the platform's weight m g [N] and size l [m] sit in limits_vector
#: (the stability margin's scale), after the five limits.
WEIGHT_AT, SIZE_AT = 5, 6


@kernel(refcounts=False)
def cable_limit(limits, n, i):
    """Cable i's max tension [N] in a :func:`limits_vector` of n cables (its last
    n entries; :func:`cable_limits` in Python, continuation_kernel.request_workspace
    for the kernels' tension distribution)."""
    return limits[limits.shape[0] - n + i]


@kernel(refcounts=False)
def margin_of(code, y, lowest_z, w, limits):
    """Margin of built-in condition ``code`` at one pose: ``y`` (n, 3) unknowns
    (a crane's orientation row below them is not read),
    ``lowest_z`` (n,) world altitude of each cable's lowest point [m], ``w`` [N/m],
    ``limits`` (7,) = (the largest cable's max tension [N], ground altitude [m],
    min tension [N] or nan, min rest length [m] or nan, max rest length [m] or
    nan, the platform's weight [N] and size [m]) (:func:`limits_vector`, whose
    tables follow, then the n cables' max tensions [N], last).  Each cable's
    tension is divided by its own limit: with one limit for all, the largest
    quotient is the largest tension's, bit for bit (division is monotone)."""
    if code == 1:  # largest tension over its cable's limit, as a fraction of that limit
        worst = 0.0
        n = lowest_z.shape[0]
        for i in range(n):
            worst = max(worst, max_tension_scalar(y[i, 0], y[i, 1], y[i, 2], w[i]) / cable_limit(limits, n, i))
        return worst - 1.0
    if code == 2:  # depth of the lowest cable point below the ground [m]
        lowest = math.inf
        for i in range(lowest_z.shape[0]):
            lowest = min(lowest, lowest_z[i])
        return limits[1] - lowest
    if code == 3:  # smallest tension under the minimum, as a fraction of it
        if not limits[2] > 0.0:
            return -math.inf
        least = math.inf
        for i in range(lowest_z.shape[0]):
            least = min(least, min_tension_scalar(y[i, 0], y[i, 1], y[i, 2], w[i]))
        return 1.0 - least / limits[2]
    if code == 4:  # largest excursion of a rest length out of its bounds [m]
        margin = -math.inf
        for i in range(lowest_z.shape[0]):
            if not math.isnan(limits[3]):
                margin = max(margin, limits[3] - y[i, 2])
            if not math.isnan(limits[4]):
                margin = max(margin, y[i, 2] - limits[4])
        return margin
    return math.nan


@kernel(refcounts=False)
def violated_bits(codes, limits, y, winches, w, ea, x_b, z_b, m_fx, m_fz, scratch):
    """Bit mask of the built-in optional conditions violated by ``y`` (n, 3) at a
    pose with the cables' x_b, z_b (n,) and wrench columns m_fx, m_fz (6, n)
    (m_fx's rows 0 and 1 hold -u_i): bit k set when ``codes[k]`` > 0 and its
    margin is positive (``codes[k]`` = 0: not a built-in).  The ground's margin
    is :func:`margin_of`'s, from the lowest of the cables' lowest points,
    computed only when the ground is a condition (and without an array: this
    runs at every solved pose); the interference margin is
    interference.worst_pair's over the pairs and obstacles that ``limits``
    lists after its seven numbers (:func:`limits_vector`); the stability
    margin stability.margin_scalar's, in ``scratch`` (6, 6)."""
    mask = np.int64(0)
    for k in range(codes.size):
        if codes[k] == INTERFERENCE_CODE:
            margin = worst_pair(y, winches, w, ea, x_b, z_b, m_fx, -1.0, limits, m_fz)[0]
        elif codes[k] == STABILITY_CODE:
            margin = margin_scalar(y, w, ea, x_b, z_b, m_fx, m_fz, limits[WEIGHT_AT], limits[SIZE_AT], scratch)
        elif codes[k] == 2:
            lowest = math.inf
            for i in range(winches.shape[0]):
                lowest = min(lowest, winches[i, 2] + lowest_point_scalar(y[i, 0], y[i, 1], y[i, 2], w[i], ea[i],
                                                                         z_b[i]))
            margin = limits[1] - lowest
        else:  # (margin_of reads lowest_z for the ground alone)
            margin = margin_of(codes[k], y, z_b, w, limits) if codes[k] > 0 else -math.inf
        if margin > 0.0:
            mask |= np.int64(1) << k
    return mask


@kernel
def _margins_many(code, y, lowest_z, w, limits, out):
    for p in range(y.shape[0]):
        out[p] = margin_of(code, y[p], lowest_z[p], w, limits)


@kernel
def lowest_set_bit(mask):
    """Index of the lowest set bit of a violated-conditions mask (its primary
    condition), -1 for none."""
    for k in range(63):
        if mask & (np.int64(1) << k):
            return k
    return -1


def lowest_bit(mask: np.ndarray) -> np.ndarray:
    """:func:`lowest_set_bit` of each mask of an array, as int16 (-1 for none)."""
    mask = np.asarray(mask, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        bit = np.log2((mask & -mask).astype(float))
    return np.where(mask > 0, bit, -1).astype(np.int16)


def tension_limits(robot: Robot, limits: Limits) -> np.ndarray:
    """(n,) each cable's max tension [N] under these limits: a request's
    ``max_tension`` is every cable's; without one, each cable's own
    (Robot.max_tensions)."""
    if limits.max_tension is None:
        return robot.max_tensions
    return np.full(robot.n_cables, float(limits.max_tension))


def limits_vector(robot: Robot, limits: Limits) -> np.ndarray:
    """The limits the kernels take: the (7,) of :func:`margin_of`, the robot's
    values filled in, then the interference condition's tables
    (interference.pair_table: m, then i, j, clearance [m] of each checked
    pair; the obstacle rows), then the n cables' max tensions [N]
    (:func:`tension_limits`; the kernels read them from the end,
    :func:`cable_limits`).  The tables ride in this array rather than in
    RobotData: two more arrays in that tuple, passed to every kernel, slowed a
    six-cable section by 13 %."""
    nan = math.nan
    per_cable = tension_limits(robot, limits)
    return np.concatenate([[
        float(per_cable.max()),
        robot.ground_altitude if limits.ground_altitude is None else limits.ground_altitude,
        nan if limits.min_tension is None else limits.min_tension,
        nan if limits.min_rest_length is None else limits.min_rest_length,
        nan if limits.max_rest_length is None else limits.max_rest_length,
        robot.platform_weight,
        robot.platform_size,
    ], pair_table(robot), per_cable])


def cable_limits(limits: np.ndarray, n: int) -> np.ndarray:
    """The n cables' max tensions [N] at the end of a :func:`limits_vector`
    (:func:`cable_limit` in the kernels)."""
    return limits[len(limits) - n:]


def _margin(name: str):
    code = MARGIN_CODES[name]

    def margin(robot: Robot, limits: Limits, s: Solutions) -> np.ndarray:
        y = np.ascontiguousarray(s.y, dtype=float).reshape(-1, robot.n_cables, 3)
        out = np.empty(len(y))
        _margins_many(code, y, np.ascontiguousarray(s.lowest_point_z, dtype=float).reshape(-1, robot.n_cables),
                      robot.cable_weights, limits_vector(robot, limits), out)
        return out

    margin.__name__ = f"_{name}_margin"
    return margin


def _interference_margin(robot: Robot, limits: Limits, s: Solutions) -> np.ndarray:
    """Largest clearance - distance over the checked pairs of cables [m]."""
    if s.directions is None:
        raise ValueError("the interference condition needs the poses' geometry (Solutions.of)")
    return worst_pairs(robot, s.y, s.x_b, s.z_b, s.directions, s.levers).margin


def _stability_margin(robot: Robot, limits: Limits, s: Solutions) -> np.ndarray:
    """Minus the smallest eigenvalue of the scaled stiffness at fixed rest
    lengths, over m g / l (stability.margins_of; positive: unstable)."""
    if s.levers is None:
        raise ValueError("the stability condition needs the poses' geometry (Solutions.of)")
    n = len(s.positions)
    k = stiffness_of(robot, np.reshape(s.y, (n, robot.n_cables, 3)), np.reshape(s.x_b, (n, -1)),
                     np.reshape(s.z_b, (n, -1)), np.reshape(s.directions, (n, -1, 2)),
                     np.reshape(s.levers, (n, -1, 3)))
    return margins_of(robot, k)


_tension_margin = _margin("tension")
_ground_margin = _margin("ground")
_min_tension_margin = _margin("min_tension")
_rest_length_margin = _margin("rest_length")


def _positive(margin):
    return lambda robot, limits, s: margin(robot, limits, s) > 0.0


SINGULAR = Condition("singular", "IK Jacobian singular, or the solution branch folds", colour="#0072B2")
NO_SOLUTION = Condition("no_solution", "Newton reached no IK solution from the neighbour", colour="#E69F00")
TENSION = Condition("tension", "a cable tension above the limit (N)", _positive(_tension_margin),
                    colour="#000000", margin=_tension_margin)
GROUND = Condition("ground", "the lowest point of a cable below the ground (m)", _positive(_ground_margin),
                   colour="#D55E00", margin=_ground_margin)
MIN_TENSION = Condition("min_tension", "a cable tension below the minimal tension (N)",
                        _positive(_min_tension_margin), colour="#CC79A7", margin=_min_tension_margin)
REST_LENGTH = Condition("rest_length", "a rest length outside its bounds (m)", _positive(_rest_length_margin),
                        colour="#56B4E9", margin=_rest_length_margin)
#: Paul Tol's wine (colour-blind safe; the Okabe-Ito palette is used up).
INTERFERENCE = Condition("interference", "two cables closer than their radii plus the robot's clearance (m)",
                         _positive(_interference_margin), colour="#882255", margin=_interference_margin)
#: Paul Tol's indigo.  Evaluated in numpy, not in the kernels (no margin code).
STABILITY = Condition("stability", "the equilibrium is unstable at fixed rest lengths (its stiffness is not "
                      "positive definite)", _positive(_stability_margin), colour="#332288", margin=_stability_margin)
REGION = Condition("region", "outside the bounding region of the request (not solved)", colour="#999999")

#: Every built-in condition, in primary-condition order (interference and
#: stability came after region, whose message code they keep).
TABLE: tuple[Condition, ...] = (SINGULAR, NO_SOLUTION, TENSION, GROUND, MIN_TENSION, REST_LENGTH, REGION,
                                INTERFERENCE, STABILITY)
#: Each condition's code in messages and bags (uint8, BorderPoint.msg, the
#: point clouds): 0 for none, then the table's order.
MESSAGE_CODES = {"none": 0, **{c.name: k + 1 for k, c in enumerate(TABLE)}}
#: Figure and marker colour of the in poses (Okabe-Ito bluish green).
IN_COLOUR = "#009E73"


def rgba(colour: str) -> tuple[float, float, float, float]:
    """'#RRGGBB' -> (r, g, b, 1.0) in [0, 1]."""
    return tuple(int(colour[k:k + 2], 16) / 255.0 for k in (1, 3, 5)) + (1.0,)
BY_NAME = {c.name: c for c in TABLE}
ALWAYS_ON = (SINGULAR, NO_SOLUTION)
OPTIONAL = tuple(c.name for c in TABLE if not c.solver)


def resolve(names: Iterable[str | Condition]) -> tuple[Condition, ...]:
    """Conditions of a request: the always-on ones, then those named (or given as
    objects, for custom conditions), without repeats, in table order."""
    chosen = {c.name for c in ALWAYS_ON}  # built-in names (comparing the dataclasses was slow)
    custom: list[Condition] = []
    for item in names:
        if isinstance(item, Condition):
            if item.solver:
                raise ConditionError(f"conditions: custom condition {item.name!r} needs a violated function")
            if item.name in BY_NAME:
                raise ConditionError(f"conditions: custom condition name {item.name!r} is a built-in name")
            if item not in custom:
                custom.append(item)
            continue
        name = str(item).strip()
        if not name or name in ("singular", "no_solution"):
            continue  # always on
        if name not in BY_NAME or BY_NAME[name] is REGION:
            raise ConditionError(
                f"conditions: unknown condition {short(name)}, expected some of {', '.join(OPTIONAL)}"
            )
        chosen.add(name)
    ordered = [c for c in TABLE if c.name in chosen]
    if len(ordered) + len(custom) > 30:
        raise ConditionError(f"conditions: {len(ordered) + len(custom)} conditions, expected at most 30")
    return tuple(ordered + custom)


def parse_names(text: str | Sequence[str]) -> list[str]:
    """'tension,ground' or ['tension', 'ground'] -> ['tension', 'ground']."""
    if isinstance(text, str):
        return [t for t in (p.strip() for p in text.split(",")) if t]
    return [str(t).strip() for t in text if str(t).strip()]
