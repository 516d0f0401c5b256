"""Bounds of the interference condition's margin over a certified cell
(docs/method.md, sections 7 and 12): of every pair's distance, every cable's
signed distance to each obstacle and every cable's departure from the
platform's body, over every pose of the cell and its certified solution.

A certified cell (krawczyk.py) gives, at each pose p = p0 + xi of the cell
(|xi| <= h componentwise), one solution u(xi) = u0 + S xi + v with |v| <= e
(scaled unknowns).  Cable i's point at the fraction sigma of its rest length
is P_i(sigma; xi, v).  Over a piece Sigma of sigma it is enclosed by a
mean-value form in the cell's variables q = (xi, v):

    P_i(Sigma; q) in P_i(Sigma; 0) + dP_i/dq (Sigma, Q) Q,

the first term with the centre's solution (point balls, sigma a ball), the
derivative over the whole cell.  The correlation of the forces with the
pose, which a box of (fx, fz, L0) would lose, is kept by S: the box of a
6.25 mm cell of case 3 is 0.5 to 2.6 % wide in fx, which moves the middle
of a 12 m cable by centimetres, while its points truly move by about the
cell's size.  Each point is enclosed twice, once from the winch (the arc
from A_i to sigma is a cable of rest length sigma L0 with vertical end force
fz + w (sigma - 1) L0) and once from the platform (B_i minus the closure of
the arc of rest length (1 - sigma) L0 from sigma to B_i, whose end force is
fz), and the two enclosures are intersected: each is tight near its own end.

A piece of cable (a fraction 1 / 2**k of its rest length) lies within its
sag bound of its chord (CellCables.sag), so within a capsule about the
segment between its end points' enclosures' centres, and in their hull
widened by that bound (:class:`Piece`).  A pair's distance is bounded below
by a best-first branch and bound over pairs of pieces (:func:`_least`): the
pair of the smallest lower bound (the better of the boxes' gap and the
capsules') is halved until that bound exceeds the clearance, or the pieces
reach 1 / 2**MAX_LEVEL of the cables; a cable's signed distance to an
obstacle in the same way, with the obstacle's signed distance evaluated in
interval arithmetic over a piece's box.  The upper bound (for a cell certified
out) is that of the two points (or the point) at the middle of the pieces
whose lower bound ended the search, enclosed over the cell.  The body's
departure is enclosed by the same mean-value form.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics.ik import Scales
from ..model.robot import Robot
from .balls import Geometry, ends, meet, up
from .formulas import closure_functions
from .kantorovich import cable_balls
from .krawczyk import CellCertificate

#: Smallest piece of a cable the branch and bound over pairs cuts: 1 /
#: 2**MAX_LEVEL of its rest length (2 cm of a 10 m cable); against an obstacle
#: (one cable, a cheaper search) 1 / 2**OBSTACLE_LEVEL (2.4 mm).
MAX_LEVEL = 9
OBSTACLE_LEVEL = 12
#: Most splits of piece pairs (pieces, for an obstacle) one pair (cable and
#: obstacle) may make over a cell before its bound stays what it has reached.
PIECE_BUDGET = 400
#: A point is enclosed from both ends (intersected) for sigma in this range,
#: from its nearer end elsewhere (each enclosure is tight near its own end).
BOTH_SIDES = (0.25, 0.75)
#: Added to every distance bound's safety side [m], with 1e-12 of the bound:
#: the box distances are computed in floats from outward-rounded ends.
SLACK = 1e-9


class CellCables:
    """The enclosures of the cables' points over a certified cell:
    ``at_sigma(i, sigma)`` the (lower, upper) box [m] of cable i's point at the
    fraction sigma of its rest length, and ``piece(i, level, k)`` the
    :class:`Piece` of its points for sigma in [k / 2**level, (k + 1) /
    2**level], at every pose of the cell."""

    def __init__(self, robot: Robot, cert: CellCertificate, rotation: np.ndarray, z_b):
        from flint import arb

        self.robot = robot
        n = robot.n_cables
        _, self.general, self.general_gradients, _, _ = closure_functions(third=True, fast=True)
        _, self.one_sign, self.one_sign_gradients, _, _ = closure_functions(third=True, same_sign=True, fast=True)
        self.w, self.ea = cable_balls(robot)
        scales = Scales.of(robot)
        col = (arb(scales.force), arb(scales.force), arb(scales.length))
        e = cert.enclosure if cert.enclosure is not None else cert.radius
        h = float(cert.half_width)
        self.xi = (arb(0, h), arb(0, h))
        lever = (np.asarray(rotation, dtype=float) @ robot.attachments.T).T
        cx, cy = (float(v) for v in cert.centre)
        self.at = Geometry(robot, lever, arb(cx), arb(cy))
        self.cell = Geometry(robot, lever, arb(cx, h), arb(cy, h))
        self.centre, self.box, self.by_xi, self.by_v = [], [], [], []
        self.winch, self.end = [], []
        for i in range(n):
            rows = range(3 * i, 3 * i + 3)
            centre = [arb(float(cert.u0[m])) * col[m % 3] for m in rows]
            by_xi = [[arb(float(cert.tangent[m, k])) * col[m % 3] for k in range(2)] for m in rows]
            by_v = [arb(0, float(e[m])) * col[m % 3] for m in rows]
            self.centre.append(centre)
            self.by_xi.append(by_xi)
            self.by_v.append(by_v)
            self.box.append([centre[j] + by_xi[j][0] * self.xi[0] + by_xi[j][1] * self.xi[1] + by_v[j]
                             for j in range(3)])
            self.winch.append([arb(float(v)) for v in robot.winches[i]])
            self.end.append([arb(cx) + arb(float(lever[i, 0])), arb(cy) + arb(float(lever[i, 1])),
                             arb(float(robot.winches[i, 2])) + arb(float(z_b[i]))])
        self.pieces: dict = {}
        self.points: dict = {}
        #: Whether some cable's forces over the cell leave the closure's domain
        #: (fx not positive): then no bound holds.
        self.valid = all(self.box[i][0] > 0 for i in range(n))

    def _closure(self, i, fx, fz, l0, gradients: bool):
        """(x, z) and, with ``gradients``, their gradients in (fx, fz, L0) of the
        arc of rest length ``l0`` whose far end has the forces (fx, fz): both
        forms of x intersected where the one-sign form holds (fz and fz - w l0
        of one sign), the general one elsewhere."""
        w, ea = self.w[i], self.ea[i]
        va = fz - w * l0
        forms = [(self.general, self.general_gradients)]
        if (fz > 0 and va > 0) or (fz < 0 and va < 0):
            forms.append((self.one_sign, self.one_sign_gradients))
        values = [f[0](fx, fz, l0, w, ea) for f in forms]
        x = [meet(*(v[r] for v in values)) if len(values) == 2 else values[0][r] for r in range(2)]
        if not gradients:
            return x, None
        grads = [f[1](fx, fz, l0, w, ea) for f in forms]
        g = [[meet(*(d[r][c] for d in grads)) if len(grads) == 2 else grads[0][r][c] for c in range(3)]
             for r in range(2)]
        return x, g

    def _side(self, i, sigma, from_winch: bool):
        """The enclosure (3 balls) of cable i's points at ``sigma`` (a ball in
        [0, 1]) over the cell, from the winch or from the platform."""
        from flint import arb

        one, w = arb(1), self.w[i]
        c, b = self.centre[i], self.box[i]
        if from_winch:  # the arc from A to sigma: rest length sigma L0, end force fz + w (sigma - 1) L0
            def arc(y):
                return y[0], y[1] + w * (sigma - one) * y[2], sigma * y[2]
            chain = (w * (sigma - one), sigma)  # d(end force)/dL0, d(rest length)/dL0
            sign, origin = one, self.winch[i]
        else:  # the arc from sigma to B: rest length (1 - sigma) L0, end force fz
            def arc(y):
                return y[0], y[1], (one - sigma) * y[2]
            chain = (arb(0), one - sigma)
            sign, origin = -one, self.end[i]
        (x0, z0), _ = self._closure(i, *arc(c), gradients=False)
        (x, _), g = self._closure(i, *arc(b), gradients=True)
        # derivatives of (x, z) in the cable's (fx, fz, L0)
        d = [[g[r][0], g[r][1], g[r][1] * chain[0] + g[r][2] * chain[1]] for r in range(2)]
        u0, u, du = self.at.u[i], self.cell.u[i], self.cell.du[i]
        point = [origin[a] + sign * x0 * u0[a] for a in range(2)] + [origin[2] + sign * z0]
        for a in range(3):
            for k in range(2):  # the pose's offset xi_k: through the forces, the direction and (platform) B
                through = sum((d[a // 2][j] * self.by_xi[i][j][k] for j in range(3)), arb(0))
                rate = sign * (through * u[a] + x * du[a][k]) if a < 2 else sign * through
                if a == k and not from_winch:
                    rate = rate + one
                point[a] = point[a] + rate * self.xi[k]
            for j in range(3):  # the Krawczyk enclosure v
                rate = sign * d[a // 2][j] * (u[a] if a < 2 else one)
                point[a] = point[a] + rate * self.by_v[i][j]
        return point

    def at_sigma(self, i, sigma: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) [m] of cable i's points at ``sigma`` in [0, 1] over the
        cell (cached)."""
        from flint import arb

        key = (i, sigma)
        if key not in self.points:
            if BOTH_SIDES[0] < sigma < BOTH_SIDES[1]:
                a, b = self._side(i, arb(sigma), True), self._side(i, arb(sigma), False)
                point = [meet(a[k], b[k]) for k in range(3)]
            else:
                point = self._side(i, arb(sigma), sigma < 0.5)
            pairs = [ends(v) for v in point]
            self.points[key] = (np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
        return self.points[key]

    def piece(self, i, level: int, k: int) -> "Piece":
        """Cable i's piece k of 2**level: sigma in [k / 2**level, (k + 1) /
        2**level] at every pose of the cell (cached)."""
        key = (i, level, k)
        if key not in self.pieces:
            ends_ = (self.at_sigma(i, k / 2 ** level), self.at_sigma(i, (k + 1) / 2 ** level))
            self.pieces[key] = Piece(ends_[0], ends_[1], self.sag(i, 1 / 2 ** level))
        return self.pieces[key]

    def sag(self, i, fraction: float) -> float:
        """An upper bound [m] of the distance from its chord of any piece of
        cable i of ``fraction`` of its rest length, at every pose of the cell:
        the piece is convex in its plane, between its chord and its end
        tangents, whose slopes differ by w l / fx (l its rest length): at most
        x_l w l / (4 fx) from the chord (interference.sag_bound), x_l <= l (1 +
        T / EA) its horizontal extent, T <= |(fx, fz)| + w L0."""
        from flint import arb

        fx, fz, l0 = self.box[i]
        w, ea = self.w[i], self.ea[i]
        length = arb(fraction) * l0
        tension = (fx * fx + fz * fz).sqrt() + w * l0
        bound = up(length * (1 + tension / ea) * w * length / (4 * fx))
        return bound if math.isfinite(bound) else math.inf  # no finite enclosure: a piece bounds nothing

    def middle(self, i, level: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The box of cable i's point at the middle of piece k of 2**level."""
        return self.at_sigma(i, (k + 0.5) / 2 ** level)


class Piece:
    """A piece of a cable over a cell: its end points lie in the boxes ``start``
    and ``end`` ((lower, upper) arrays [m]) and its points within ``sag`` [m]
    of the segment between them.  So it lies in ``box`` and in the capsule of
    radius ``radius`` about the segment between the two boxes' centres."""

    def __init__(self, start, end, sag: float):
        self.box = (np.minimum(start[0], end[0]) - sag, np.maximum(start[1], end[1]) + sag)
        self.a, self.b = (start[0] + start[1]) / 2, (end[0] + end[1]) / 2
        half = max(float(np.linalg.norm(start[1] - start[0])), float(np.linalg.norm(end[1] - end[0]))) / 2
        self.radius = (half + sag) * (1 + 1e-12)


def _segment_gap(p: Piece, q: Piece) -> float:
    """A lower bound [m] of the distance between the segments of two pieces: the
    gap of their projections on the direction between their closest points
    (found approximately; any unit direction gives a valid bound)."""
    d1, d2, r = p.b - p.a, q.b - q.a, p.a - q.a
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if a > 0 and e > 0 and denom > 1e-14 * a * e else 0.0
    t = (b * s + f) / e if e > 0 else 0.0
    if t < 0.0 or t > 1.0:
        t = min(max(t, 0.0), 1.0)
        s = min(max((b * t - c) / a, 0.0), 1.0) if a > 0 else 0.0
    n = (p.a + s * d1) - (q.a + t * d2)
    size = float(np.linalg.norm(n))
    if not size > 0.0:
        return 0.0
    n = n / size
    return min(p.a @ n, p.b @ n) - max(q.a @ n, q.b @ n)


def _piece_distance(p: Piece, q: Piece) -> float:
    """A lower bound [m] of the distance between two pieces: the better of their
    boxes' gap and their capsules'."""
    gap = np.maximum(np.maximum(p.box[0] - q.box[1], q.box[0] - p.box[1]), 0.0)
    return _widen(max(float(np.sqrt(gap @ gap)), _segment_gap(p, q) - p.radius - q.radius), 0.0)[0]


def _box_distance(a, b) -> tuple[float, float]:
    """(lower, upper) bounds [m] of the distance between a point of box ``a``
    and one of box ``b`` ((lower, upper) arrays)."""
    gap = np.maximum(np.maximum(a[0] - b[1], b[0] - a[1]), 0.0)
    far = np.maximum(np.abs(a[1] - b[0]), np.abs(b[1] - a[0]))
    return _widen(float(np.sqrt(gap @ gap)), float(np.sqrt(far @ far)))


def _widen(low: float, high: float) -> tuple[float, float]:
    """(low, high) moved outward by 1e-12 of each and SLACK: the float
    operations after the balls' outward-rounded ends."""
    return low - abs(low) * 1e-12 - SLACK, high + abs(high) * 1e-12 + SLACK


def _split(item):
    """The two halves of a piece (level, k)."""
    level, k = item
    return (level + 1, 2 * k), (level + 1, 2 * k + 1)


def _least(root, low_of, upper_of, split, finest, need: float) -> tuple[float, float]:
    """Best-first branch and bound: (lower, upper) bounds of the smallest of a
    quantity over ``root``, ``low_of(item)`` bounding it below over an item
    and ``upper_of(item)`` above somewhere in it.  The item of the smallest
    lower bound is split until that bound exceeds ``need`` (then it bounds the
    whole, and the upper bound is not needed: inf), or it is ``finest``, or
    PIECE_BUDGET items were split; then its lower bound bounds the whole and
    its ``upper_of`` gives the upper bound."""
    import heapq

    heap, count = [(low_of(root), 0, root)], 1
    for _ in range(PIECE_BUDGET):
        low, _, item = heapq.heappop(heap)
        if low > need:
            return low, math.inf
        if finest(item):
            return low, upper_of(item)
        for child in split(item):
            heapq.heappush(heap, (low_of(child), count, child))
            count += 1
    low, _, item = heapq.heappop(heap)
    return low, (math.inf if low > need else upper_of(item))


def pair_bounds(cables: CellCables, i: int, j: int, clearance: float) -> tuple[float, float]:
    """(lower, upper) bounds [m] of the smallest distance between cables i and j
    over the cell (:func:`_least` over pairs of pieces, the coarser one split),
    the upper bound inf once the lower exceeds ``clearance``."""
    def split(item):
        a, b = item
        return [(half, b) for half in _split(a)] if a[0] <= b[0] else [(a, half) for half in _split(b)]

    return _least(((0, 0), (0, 0)), lambda item: _piece_distance(cables.piece(i, *item[0]), cables.piece(j, *item[1])),
                  lambda item: _box_distance(cables.middle(i, *item[0]), cables.middle(j, *item[1]))[1], split,
                  lambda item: min(item[0][0], item[1][0]) >= MAX_LEVEL, clearance)


def _sdf_bounds(shape: str, numbers, box) -> tuple[float, float]:
    """(lower, upper) bounds [m] of the obstacle's signed distance (section 12)
    over the points of ``box`` ((lower, upper) arrays): its formula in interval
    arithmetic, every operation monotone in each argument."""
    lo, hi = box
    if shape == "box":
        o_lo, o_hi = np.array(numbers[0:3]), np.array(numbers[3:6])
        q = (np.maximum(o_lo - hi, lo - o_hi), np.maximum(o_lo - lo, hi - o_hi))  # (lower, upper) per axis
        outside = [np.sqrt(np.sum(np.maximum(q[e], 0.0) ** 2)) for e in range(2)]
        inside = [min(float(np.max(q[e])), 0.0) for e in range(2)]
    else:
        cx, cy, r, z0, z1 = numbers[:5]
        near = np.array([min(max(cx, lo[0]), hi[0]) - cx, min(max(cy, lo[1]), hi[1]) - cy])
        far = np.maximum(np.abs(lo[:2] - (cx, cy)), np.abs(hi[:2] - (cx, cy)))
        d_r = (math.hypot(*near) - r, math.hypot(*far) - r)
        d_z = (max(z0 - hi[2], lo[2] - z1), max(z0 - lo[2], hi[2] - z1))
        outside = [math.hypot(max(d_r[e], 0.0), max(d_z[e], 0.0)) for e in range(2)]
        inside = [min(max(d_r[e], d_z[e]), 0.0) for e in range(2)]
    return _widen(float(outside[0] + inside[0]), float(outside[1] + inside[1]))


def obstacle_bounds(cables: CellCables, i: int, shape: str, numbers, need: float) -> tuple[float, float]:
    """(lower, upper) bounds [m] of cable i's smallest signed distance to the
    obstacle over the cell (:func:`_least` over its pieces), the upper bound
    inf once the lower exceeds ``need``."""
    return _least((0, 0), lambda item: _sdf_bounds(shape, numbers, cables.piece(i, *item).box)[0],
                  lambda item: _sdf_bounds(shape, numbers, cables.middle(i, *item))[1], _split,
                  lambda item: item[0] >= OBSTACLE_LEVEL, need)


def departure_bounds(cables: CellCables, i: int, rotation: np.ndarray) -> tuple[float, float]:
    """(lower, upper) bounds [m] of cable i's departure from the platform's
    body (interference.body_departure) over the cell: the body's size times the
    largest component, along the outward normals of the faces through its
    attachment point, of its direction d = -(fx u + fz e_z) / T there (T =
    |(fx, fz)|), turned into the platform frame.  d is enclosed by a mean-value
    form in the cell's variables, as the cables' points are (d(0) plus its
    derivatives over the cell times (xi, v)): a box of the forces alone would
    turn d by the forces' spread over the cell (1 to 2 %, times the body's
    size)."""
    from flint import arb

    robot = cables.robot
    fx0, fz0 = cables.centre[i][0], cables.centre[i][1]
    t0 = (fx0 * fx0 + fz0 * fz0).sqrt()
    u0 = cables.at.u[i]
    d = [-(fx0 * u0[0]) / t0, -(fx0 * u0[1]) / t0, -fz0 / t0]
    fx, fz = cables.box[i][0], cables.box[i][1]
    t3 = (fx * fx + fz * fz).sqrt() ** 3
    u, du = cables.cell.u[i], cables.cell.du[i]
    # d d / d(fx, fz) over the cell, per component
    by_force = [[-u[0] * fz * fz / t3, u[0] * fx * fz / t3], [-u[1] * fz * fz / t3, u[1] * fx * fz / t3],
                [fz * fx / t3, -fx * fx / t3]]
    along = fx / (fx * fx + fz * fz).sqrt()
    for a in range(3):
        for k in range(2):
            rate = by_force[a][0] * cables.by_xi[i][0][k] + by_force[a][1] * cables.by_xi[i][1][k]
            if a < 2:
                rate = rate - along * du[a][k]
            d[a] = d[a] + rate * cables.xi[k]
        d[a] = d[a] + by_force[a][0] * cables.by_v[i][0] + by_force[a][1] * cables.by_v[i][1]
    r = np.asarray(rotation, dtype=float)
    local = [sum((arb(float(r[a, b])) * d[a] for a in range(3)), arb(0)) for b in range(3)]  # R^T d
    planes = robot.body.planes
    values = [ends(sum((arb(float(planes[f, c])) * local[c] for c in range(3)), arb(0)))
              for f in robot.body.faces_at(robot.attachments[i])]
    size = robot.body.size
    return _widen(size * max(v[0] for v in values), size * max(v[1] for v in values))


def interference_bounds(robot: Robot, cert: CellCertificate, rotation: np.ndarray, z_b) -> tuple[float, float]:
    """(lower, upper) bounds [m] of the interference margin (section 12:
    the largest of clearance - distance over the pairs, radius + clearance -
    signed distance over the cables and obstacles, radius + clearance -
    departure over the cables on the body; positive: violated) over every pose
    of the certified cell ``cert`` and its solution; (-inf, inf) where the
    forces over the cell leave the closure's domain."""
    cables = CellCables(robot, cert, rotation, z_b)
    if not cables.valid:
        return (-math.inf, math.inf)
    bounds = [(-math.inf, -math.inf)]
    pairs, clearances = robot.interference_pairs
    for (i, j), need in zip(pairs, clearances):
        low, high = pair_bounds(cables, int(i), int(j), float(need))
        bounds.append((need - high, need - low))
    radii = robot.diameters / 2.0 + robot.clearance
    for obstacle in robot.obstacles:
        for i in range(robot.n_cables):
            low, high = obstacle_bounds(cables, i, obstacle.shape, obstacle.numbers, float(radii[i]))
            bounds.append((radii[i] - high, radii[i] - low))
    if robot.body is not None:
        for i in range(robot.n_cables):
            low, high = departure_bounds(cables, i, rotation)
            bounds.append((radii[i] - high, radii[i] - low))
    return (max(b[0] for b in bounds), max(b[1] for b in bounds))
