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

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import cable
from .robot import Robot


class ConditionError(ValueError):
    """An unknown condition name or a bad limit; the message names the field."""


@dataclass(frozen=True)
class Limits:
    """Limits of the optional conditions, SI units; None means the robot's value
    (tension) or no limit."""

    max_tension: float | None = None  # N, default: the robot's cable limit
    min_tension: float | None = None  # N
    min_rest_length: float | None = None  # m
    max_rest_length: float | None = None  # m
    ground_altitude: float | None = None  # m, default: the robot's ground


@dataclass(frozen=True)
class Solutions:
    """What a condition may look at, for n poses with a converged IK solution.

    ``positions`` (n, 3) of G [m]; ``y`` (n, 6, 3) fx, fz [N], rest length [m];
    cable quantities (n, 6): tensions [N] at both ends, minimal tension [N],
    lowest point altitude [m].
    """

    positions: np.ndarray
    y: np.ndarray
    tension_at_winch: np.ndarray
    tension_at_platform: np.ndarray
    min_tension: np.ndarray
    lowest_point_z: np.ndarray

    @property
    def rest_length(self) -> np.ndarray:
        return self.y[..., 2]

    @property
    def max_tension(self) -> np.ndarray:
        """Largest tension along each cable (at one of its ends) [N]."""
        return np.maximum(self.tension_at_winch, self.tension_at_platform)

    def take(self, index) -> "Solutions":
        """The same quantities for a subset of the poses."""
        return Solutions(self.positions[index], self.y[index], self.tension_at_winch[index],
                         self.tension_at_platform[index], self.min_tension[index], self.lowest_point_z[index])

    @classmethod
    def of(cls, robot: Robot, positions: np.ndarray, y: np.ndarray, z_b: np.ndarray) -> "Solutions":
        w, ea = robot.cable_weight, robot.stiffness
        fx, fz, l0 = y[..., 0], y[..., 1], y[..., 2]
        return cls(
            positions,
            y,
            cable.tension_at_winch(fx, fz, l0, w),
            cable.tension_at_platform(fx, fz),
            cable.min_tension(fx, fz, l0, w),
            robot.winches[:, 2] + cable.lowest_point(fx, fz, l0, w, ea, z_b),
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
    colour: str = "grey"
    margin: Callable[[Robot, Limits, Solutions], np.ndarray] | None = field(default=None, compare=False)

    @property
    def solver(self) -> bool:
        return self.violated is None


# Margins: positive where violated.  Each condition is "margin > 0", so the
# violated function and the margin cannot disagree.


def _tension_margin(robot: Robot, limits: Limits, s: Solutions) -> np.ndarray:
    """Largest tension over the limit, as a fraction of the limit."""
    limit = robot.max_tension if limits.max_tension is None else limits.max_tension
    return s.max_tension.max(axis=1) / limit - 1.0


def _ground_margin(robot: Robot, limits: Limits, s: Solutions) -> np.ndarray:
    """Depth of the lowest cable point below the ground [m]."""
    ground = robot.ground_altitude if limits.ground_altitude is None else limits.ground_altitude
    return ground - s.lowest_point_z.min(axis=1)


def _min_tension_margin(robot: Robot, limits: Limits, s: Solutions) -> np.ndarray:
    """Smallest tension under the minimum, as a fraction of the minimum."""
    if limits.min_tension is None or limits.min_tension <= 0:
        return np.full(s.y.shape[0], -np.inf)
    return 1.0 - s.min_tension.min(axis=1) / limits.min_tension


def _rest_length_margin(robot: Robot, limits: Limits, s: Solutions) -> np.ndarray:
    """Largest excursion of a rest length out of its bounds [m]."""
    margin = np.full(s.y.shape[0], -np.inf)
    if limits.min_rest_length is not None:
        margin = np.maximum(margin, (limits.min_rest_length - s.rest_length).max(axis=1))
    if limits.max_rest_length is not None:
        margin = np.maximum(margin, (s.rest_length - limits.max_rest_length).max(axis=1))
    return margin


def _positive(margin):
    return lambda robot, limits, s: margin(robot, limits, s) > 0.0


SINGULAR = Condition("singular", "IK Jacobian singular, or the solution branch folds", colour="tab:blue")
NO_SOLUTION = Condition("no_solution", "Newton reached no IK solution from the neighbour", colour="tab:purple")
TENSION = Condition("tension", "a cable tension above the limit (N)", _positive(_tension_margin),
                    colour="black", margin=_tension_margin)
GROUND = Condition("ground", "the lowest point of a cable below the ground (m)", _positive(_ground_margin),
                   colour="tab:red", margin=_ground_margin)
MIN_TENSION = Condition("min_tension", "a cable tension below the minimal tension (N)",
                        _positive(_min_tension_margin), colour="tab:orange", margin=_min_tension_margin)
REST_LENGTH = Condition("rest_length", "a rest length outside its bounds (m)", _positive(_rest_length_margin),
                        colour="tab:brown", margin=_rest_length_margin)
REGION = Condition("region", "outside the bounding region of the request (not solved)", colour="tab:gray")

#: Every built-in condition, in primary-condition order.
TABLE: tuple[Condition, ...] = (SINGULAR, NO_SOLUTION, TENSION, GROUND, MIN_TENSION, REST_LENGTH, REGION)
BY_NAME = {c.name: c for c in TABLE}
ALWAYS_ON = (SINGULAR, NO_SOLUTION)
OPTIONAL = tuple(c.name for c in TABLE if not c.solver)


def resolve(names: Iterable[str | Condition]) -> tuple[Condition, ...]:
    """Conditions of a request: the always-on ones, then those named (or given as
    objects, for custom conditions), without repeats, in table order."""
    chosen: list[Condition] = list(ALWAYS_ON)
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
                f"conditions: unknown condition {name!r}, expected some of {', '.join(OPTIONAL)}"
            )
        if BY_NAME[name] not in chosen:
            chosen.append(BY_NAME[name])
    ordered = [c for c in TABLE if c in chosen]
    if len(ordered) + len(custom) > 30:
        raise ConditionError(f"conditions: {len(ordered) + len(custom)} conditions, expected at most 30")
    return tuple(ordered + custom)


def parse_names(text: str | Sequence[str]) -> list[str]:
    """'tension,ground' or ['tension', 'ground'] -> ['tension', 'ground']."""
    if isinstance(text, str):
        return [t for t in (p.strip() for p in text.split(",")) if t]
    return [str(t).strip() for t in text if str(t).strip()]
