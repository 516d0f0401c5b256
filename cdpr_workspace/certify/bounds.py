"""Bounds over a certified cell: of each built-in condition's margin and of the
escape bound, over every solution the cell's certificate encloses, and the
cell's status from them (docs/method.md, section 7)."""

from __future__ import annotations

import math

import numpy as np

from ..model.conditions import INTERFERENCE_CODE, MARGIN_CODES, cable_limits
from ..model.robot import Robot
from .balls import Geometry, down, ends, interval, up
from .clearance import interference_bounds
from .kantorovich import cable_balls
from .krawczyk import CellCertificate

#: Statuses of a cell.
IN, OUT, UNDECIDED = "in", "out", "undecided"


def margin_bounds(robot: Robot, code: int, limits: np.ndarray, box: tuple[np.ndarray, np.ndarray],
                  z_b: np.ndarray) -> tuple[float, float]:
    """(lower, upper) bounds of the built-in condition ``code``'s margin
    (conditions.margin_of: positive where violated) over every solution in
    ``box`` = (lower, upper) (n, 3) fx, fz [N], L0 [m], for cables whose platform
    ends sit ``z_b`` (n,) [m] from their winches; ``limits`` as
    conditions.limits_vector.  (-inf, -inf) for a condition that is off."""
    from flint import arb

    w, ea = cable_balls(robot)  # per cable
    lo, hi = box
    fx = [interval(lo[i, 0], hi[i, 0]) for i in range(robot.n_cables)]
    fz = [interval(lo[i, 1], hi[i, 1]) for i in range(robot.n_cables)]
    l0 = [interval(lo[i, 2], hi[i, 2]) for i in range(robot.n_cables)]

    def tensions(i):  # tensions at the winch and at the platform
        return ((fx[i] ** 2 + (fz[i] - w[i] * l0[i]) ** 2).sqrt(), (fx[i] ** 2 + fz[i] ** 2).sqrt())

    def sags(i):
        """Whether some solution of the box has its zero of V(s) on the cable
        (0 <= fz <= w L0), and the box restricted to that range of fz."""
        top = min(hi[i, 1], up(w[i] * l0[i]))
        if top < max(lo[i, 1], 0.0):
            return None
        return interval(max(lo[i, 1], 0.0), top)

    def hull(values):
        pairs = [ends(v) for v in values]
        return (min(e[0] for e in pairs), max(e[1] for e in pairs))

    def max_of(pairs):
        return (max(p[0] for p in pairs), max(p[1] for p in pairs))

    def min_of(pairs):
        return (min(p[0] for p in pairs), min(p[1] for p in pairs))

    if code == 1:  # largest tension over its cable's limit, as a fraction of that limit
        limit = [arb(float(t)) for t in cable_limits(limits, robot.n_cables)]
        return max_of([hull([t / limit[i] - 1 for t in tensions(i)]) for i in range(robot.n_cables)])
    if code == 2:  # depth of the lowest cable point below the ground [m]
        lowest = []
        for i in range(robot.n_cables):
            values = []
            if lo[i, 1] < 0.0 or hi[i, 1] > down(w[i] * l0[i]):  # some solution does not sag: an end is lowest
                values.append(arb(min(0.0, float(z_b[i]))))
            fz_sag = sags(i)
            if fz_sag is not None:
                va = fz_sag - w[i] * l0[i]
                ta = (fx[i] ** 2 + va ** 2).sqrt()
                s = l0[i] - fz_sag / w[i]
                values.append((fz_sag * s + w[i] * (s * s / 2 - l0[i] * s)) / ea[i] - va * va / (w[i] * (fx[i] + ta)))
            low = hull(values)
            lowest.append((low[0] + float(robot.winches[i, 2]), low[1] + float(robot.winches[i, 2])))
        low = min_of(lowest)
        # margin = ground - lowest, rounded outward
        return (float(np.nextafter(limits[1] - low[1], -math.inf)), float(np.nextafter(limits[1] - low[0], math.inf)))
    if code == 3:  # smallest tension under the minimum, as a fraction of it
        if not limits[2] > 0.0:
            return (-math.inf, -math.inf)
        least = []
        for i in range(robot.n_cables):
            values = list(tensions(i))
            if sags(i) is not None:
                values.append(fx[i])
            least.append(hull(values))
        low = min_of(least)
        minimum = float(limits[2])
        return (down(1 - arb(low[1]) / arb(minimum)), up(1 - arb(low[0]) / arb(minimum)))
    if code == 4:  # largest excursion of a rest length out of its bounds [m]
        pairs = []
        for i in range(robot.n_cables):
            if not math.isnan(limits[3]):
                pairs.append((down(arb(float(limits[3])) - l0[i]), up(arb(float(limits[3])) - l0[i])))
            if not math.isnan(limits[4]):
                pairs.append((down(l0[i] - arb(float(limits[4]))), up(l0[i] - arb(float(limits[4])))))
        return max_of(pairs) if pairs else (-math.inf, -math.inf)
    raise ValueError(f"margin_bounds: unknown condition code {code}")


def escape_bounds(robot: Robot, centre, half_width: float, rotation: np.ndarray,
                  box: tuple[np.ndarray, np.ndarray], z_b: np.ndarray) -> tuple[float, float]:
    """(lower, upper) bounds, over every solution in ``box`` at every pose of the
    cell (``centre`` (x, y) [m], ``half_width`` [m]), of max over the cables of
    L0 / (ratio chord) - 1 and fraction weight / fx - 1 (the robot's escape
    bound; a criterion switched off counts -inf): a margin with the sign of
    ik_kernel.escape_margin (positive: escaped)."""
    from flint import arb

    lever = (rotation @ robot.attachments.T).T
    geometry = Geometry(robot, lever, arb(float(centre[0]), half_width), arb(float(centre[1]), half_width))
    lo, hi = box
    with_ratio, with_fraction = math.isfinite(robot.escape_rest_ratio), robot.escape_fx_fraction > 0.0
    ratio, fraction = arb(robot.escape_rest_ratio if with_ratio else 1.0), arb(robot.escape_fx_fraction)
    fraction = fraction * arb(robot.platform_weight)
    bounds = [(-math.inf, -math.inf)]
    for i in range(robot.n_cables):
        chord = (geometry.rho[i] ** 2 + arb(float(z_b[i])) ** 2).sqrt()
        if with_ratio:
            bounds.append(ends(interval(lo[i, 2], hi[i, 2]) / (ratio * chord) - 1))
        if with_fraction:
            bounds.append(ends(fraction / interval(lo[i, 0], hi[i, 0]) - 1))  # indeterminate where fx's holds 0
    return (max(b[0] for b in bounds), max(b[1] for b in bounds))


def classify(robot: Robot, codes, custom: bool, limits: np.ndarray, cert: CellCertificate, z_b,
              rotation: np.ndarray) -> tuple[str, str]:
    """in / out / undecided, and why, for a certified cell; the escape bound is
    always on.  A redundant robot's cell (n > 6) is never out: its box holds
    the member of the tension distribution on the cell's slice, and another
    member may meet the margin the slice's violates (undecided, with why).
    The interference margin (certify.clearance), the costliest, is bounded
    last, and not at all for such a cell once it is undecided."""
    names = {code: name for name, code in MARGIN_CODES.items()}
    undecided = []

    def out(name: str) -> tuple[str, str]:
        if robot.n_cables > 6:
            return UNDECIDED, (f"{name} violated by the cell's member of the tension distribution, which does not "
                               "make the poses out (another member may meet it)")
        return OUT, name

    low, high = escape_bounds(robot, cert.centre, cert.half_width, rotation, cert.box, z_b)
    if low > 0.0:
        return out("no_solution")  # every solution of the cell has escaped
    if not high < 0.0:
        undecided.append("the escape bound")
    for code in sorted(codes, key=lambda c: c == INTERFERENCE_CODE):  # interference, the costliest, last
        if code == INTERFERENCE_CODE:
            if undecided and robot.n_cables > 6:
                break  # never out, and undecided already: its bound cannot change the status
            low, high = interference_bounds(robot, cert, rotation, z_b)
        else:
            low, high = margin_bounds(robot, code, limits, cert.box, z_b)
        if low > 0.0:
            return out(names[code])
        if not high < 0.0:
            undecided.append(names[code])
    if custom:
        undecided.append("a custom condition (no enclosure)")
    if undecided:
        return UNDECIDED, "margin of " + ", ".join(undecided) + " of both signs over the cell"
    return IN, ""
