"""Distances between sagging cables and the interference condition's margin
(docs/method.md, section 12).  Pure core: no ROS.

Each cable is an Irvine catenary in its own vertical plane (section 2): the
point of cable i at unstrained arc coordinate s in [0, L0_i] (0 at the winch
A_i, L0_i at the platform point B_i) is

    P_i(s) = A_i + x_i(s) u_i + z_i(s) e_z,

u_i the horizontal unit vector from A_i towards B_i, (x_i(s), z_i(s)) the
closed-form profile of :func:`.cable.profile` (the arc from A to s is a cable
of rest length s with vertical end force V(s) = fz + w (s - L0)), whose
tangent dP/ds comes from the same closure's derivatives (w d/dfz + d/dL0).

The distance between two cables is min |P_i(s) - P_j(t)| over the rectangle
[0, L0_i] x [0, L0_j], found by Gauss-Newton with an active set on the
rectangle's sides (:func:`pair_distance`), started from the closest points of
the two chords and, for each side of the rectangle, from the projection of
that end on the other chord.  A cable's profile is convex (its slope V(s) / fx
grows with s), so it lies within xb w L0 / (4 fx) of its chord
(:func:`sag_bound`): the chords' distance minus both bounds is a lower bound of
the cables' distance, which lets the margin skip the pairs that cannot bind.
The kernels allocate nothing: they run at every solved pose of a section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..compiled.jit import kernel
from . import cable
from .cable import closure_scalar
from .pose import wrench_rows
from .stability import lever_of

#: Gauss-Newton steps of one descent (each halves its step up to HALVINGS times).
MAX_STEPS = 60
HALVINGS = 40
#: Added to the pruning bound: the chords' ends come from the pose geometry,
#: the curves' from the closure, which agree to Newton's tolerance [m].
BOUND_SLACK = 1e-6


@kernel(refcounts=False)
def _at(c, s):
    """Point and tangent dP/ds of cable ``c`` = (ax, ay, az, ux, uy, fx, fz, L0,
    w, EA, xb, zb) at arc coordinate ``s`` [m]: (px, py, pz, tx, ty, tz)."""
    x, z, _, x_fz, x_l, z_fz, z_l = closure_scalar(c[5], c[6] + c[8] * (s - c[7]), s, c[8], c[9])
    dx = c[8] * x_fz + x_l
    dz = c[8] * z_fz + z_l
    return c[0] + x * c[3], c[1] + x * c[4], c[2] + z, dx * c[3], dx * c[4], dz


@kernel(refcounts=False)
def _local(a, b, s, t):
    """Half the squared distance of P_a(s) and P_b(t), its gradient and its
    Gauss-Newton matrix: (f, g_s, g_t, h_ss, h_st, h_tt)."""
    p = _at(a, s)
    q = _at(b, t)
    dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
    return (0.5 * (dx * dx + dy * dy + dz * dz), dx * p[3] + dy * p[4] + dz * p[5],
            -(dx * q[3] + dy * q[4] + dz * q[5]), p[3] * p[3] + p[4] * p[4] + p[5] * p[5],
            -(p[3] * q[3] + p[4] * q[4] + p[5] * q[5]), q[3] * q[3] + q[4] * q[4] + q[5] * q[5])


@kernel(refcounts=False)
def _descend(a, b, s, t, fix_s, fix_t):
    """Gauss-Newton on half the squared distance from (s, t), inside the
    rectangle: a coordinate at a side whose gradient points out (or fixed) is
    held there.  Returns (f, s, t) at the local minimum reached."""
    la, lb = a[7], b[7]
    f, gs, gt, hss, hst, htt = _local(a, b, s, t)
    for _ in range(MAX_STEPS):
        free_s = not fix_s and not ((s <= 0.0 and gs > 0.0) or (s >= la and gs < 0.0))
        free_t = not fix_t and not ((t <= 0.0 and gt > 0.0) or (t >= lb and gt < 0.0))
        ds = 0.0
        dt = 0.0
        if free_s and free_t:
            damp = 1e-12 * (hss + htt)  # (parallel tangents: a line of minima)
            det = (hss + damp) * (htt + damp) - hst * hst
            ds = -((htt + damp) * gs - hst * gt) / det
            dt = -((hss + damp) * gt - hst * gs) / det
        elif free_s:
            ds = -gs / hss
        elif free_t:
            dt = -gt / htt
        else:
            break
        step = 1.0
        accepted = False
        s1, t1 = s, t
        local = (f, gs, gt, hss, hst, htt)
        for _ in range(HALVINGS):
            s1 = min(max(s + step * ds, 0.0), la)
            t1 = min(max(t + step * dt, 0.0), lb)
            local = _local(a, b, s1, t1)
            if local[0] <= f:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        moved = abs(s1 - s) + abs(t1 - t)
        s, t = s1, t1
        f, gs, gt, hss, hst, htt = local
        if moved <= 1e-13 * (la + lb):
            break
    return f, s, t


@kernel(refcounts=False)
def _chords(a, b):
    """Closest points of the chords A_a B_a and A_b B_b (segments): their
    parameters (sigma, tau) in [0, 1] and their distance [m]."""
    bax, bay, baz = a[0] + a[10] * a[3], a[1] + a[10] * a[4], a[2] + a[11]
    bbx, bby, bbz = b[0] + b[10] * b[3], b[1] + b[10] * b[4], b[2] + b[11]
    d1 = (bax - a[0], bay - a[1], baz - a[2])
    d2 = (bbx - b[0], bby - b[1], bbz - b[2])
    r = (a[0] - b[0], a[1] - b[1], a[2] - b[2])
    aa = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    ee = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    ff = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2]
    cc = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2]
    bb = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    denom = aa * ee - bb * bb
    sigma = min(max((bb * ff - cc * ee) / denom, 0.0), 1.0) if denom > 1e-14 * aa * ee else 0.0
    tau = (bb * sigma + ff) / ee
    if tau < 0.0:
        tau = 0.0
        sigma = min(max(-cc / aa, 0.0), 1.0)
    elif tau > 1.0:
        tau = 1.0
        sigma = min(max((bb - cc) / aa, 0.0), 1.0)
    gx = r[0] + sigma * d1[0] - tau * d2[0]
    gy = r[1] + sigma * d1[1] - tau * d2[1]
    gz = r[2] + sigma * d1[2] - tau * d2[2]
    return sigma, tau, math.sqrt(gx * gx + gy * gy + gz * gz)


@kernel(refcounts=False)
def _projection(px, py, pz, c):
    """Parameter in [0, 1] of the point of chord A_c B_c closest to p."""
    dx, dy, dz = c[10] * c[3], c[10] * c[4], c[11]
    along = ((px - c[0]) * dx + (py - c[1]) * dy + (pz - c[2]) * dz) / (dx * dx + dy * dy + dz * dz)
    return min(max(along, 0.0), 1.0)


@kernel(refcounts=False)
def sag_bound(c):
    """Largest distance of cable ``c``'s curve from its chord [m], bounded: the
    curve is convex, between the chord and its end tangents, whose slopes
    k0 = V(0) / fx and k1 = fz / fx bracket the chord's; the triangle's apex is
    at most xb (k1 - k0) / 4 = xb w L0 / (4 fx) below the chord."""
    return c[10] * c[8] * c[7] / (4.0 * c[5])


@kernel(refcounts=False)
def pair_distance(a, b):
    """Distance [m] of cables ``a`` and ``b`` (tuples as :func:`_at` takes) and
    its arc coordinates: (distance, s, t).  Gauss-Newton from the chords'
    closest points, then along each side of the rectangle from the projection
    of that end on the other chord; the smallest local minimum."""
    la, lb = a[7], b[7]
    sigma, tau, _ = _chords(a, b)
    best, bs, bt = _descend(a, b, sigma * la, tau * lb, False, False)
    for side in range(4):
        if side == 0:  # s = 0: the winch A_a against cable b
            s, t = 0.0, _projection(a[0], a[1], a[2], b) * lb
        elif side == 1:  # s = L0_a: the platform point B_a
            s = la
            t = _projection(a[0] + a[10] * a[3], a[1] + a[10] * a[4], a[2] + a[11], b) * lb
        elif side == 2:
            s, t = _projection(b[0], b[1], b[2], a) * la, 0.0
        else:
            s = _projection(b[0] + b[10] * b[3], b[1] + b[10] * b[4], b[2] + b[11], a) * la
            t = lb
        f, s, t = _descend(a, b, s, t, side < 2, side >= 2)
        if f < best:
            best, bs, bt = f, s, t
    return math.sqrt(2.0 * best), bs, bt


@kernel(refcounts=False)
def _cable(y, winches, x_b, z_b, dirs, sign, w, ea, i):
    """Cable i's tuple for :func:`_at`: ``dirs`` (2, n) holds sign * u_i (the
    wrench columns m_fx hold -u_i in their first two rows)."""
    return (winches[i, 0], winches[i, 1], winches[i, 2], sign * dirs[0, i], sign * dirs[1, i], y[i, 0], y[i, 1],
            y[i, 2], w[i], ea[i], x_b[i], z_b[i])


# -- obstacles -------------------------------------------------------------------

#: Obstacle kinds in the kernels' table (Robot.obstacles): an axis-aligned box
#: (x_min, y_min, z_min, x_max, y_max, z_max) and a vertical cylinder
#: (centre x, centre y, radius, z_min, z_max, 0), in metres.
BOX, CYLINDER = 1, 2
#: Samples of a cable's arc that bracket its closest approach to an obstacle,
#: then golden-section steps inside the bracket (0.618^50: 3e-11 of it).
OBSTACLE_SAMPLES = 24
GOLDEN_STEPS = 50
_GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)


@kernel(refcounts=False)
def obstacle_sdf(kind, o, r, px, py, pz):
    """Signed distance [m] of point p to the obstacle of ``kind`` whose six
    numbers are ``o[r:r + 6]``: its distance outside, minus its depth inside."""
    if kind == BOX:
        qx = max(o[r] - px, px - o[r + 3])
        qy = max(o[r + 1] - py, py - o[r + 4])
        qz = max(o[r + 2] - pz, pz - o[r + 5])
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)
    dr = math.hypot(px - o[r], py - o[r + 1]) - o[r + 2]
    dz = max(o[r + 3] - pz, pz - o[r + 4])
    return math.hypot(max(dr, 0.0), max(dz, 0.0)) + min(max(dr, dz), 0.0)


@kernel(refcounts=False)
def obstacle_lower(c, kind, o, r):
    """A lower bound [m] of the distance of cable ``c`` to the obstacle: that of
    the box holding the cable, the bounding box of its chord extended down by
    its sag bound (the curve is convex, below its chord by at most that)."""
    bx, by, bz = c[0] + c[10] * c[3], c[1] + c[10] * c[4], c[2] + c[11]
    lx, hx = min(c[0], bx), max(c[0], bx)
    ly, hy = min(c[1], by), max(c[1], by)
    lz, hz = min(c[2], bz) - sag_bound(c) - BOUND_SLACK, max(c[2], bz)
    if kind == BOX:
        gx = max(o[r] - hx, lx - o[r + 3], 0.0)
        gy = max(o[r + 1] - hy, ly - o[r + 4], 0.0)
        gz = max(o[r + 2] - hz, lz - o[r + 5], 0.0)
        return math.sqrt(gx * gx + gy * gy + gz * gz)
    nx, ny = min(max(o[r], lx), hx), min(max(o[r + 1], ly), hy)
    dr = max(math.hypot(nx - o[r], ny - o[r + 1]) - o[r + 2], 0.0)
    gz = max(o[r + 3] - hz, lz - o[r + 4], 0.0)
    return math.hypot(dr, gz)


@kernel(refcounts=False)
def _obstacle_at(c, kind, o, r, s):
    p = _at(c, s)
    return obstacle_sdf(kind, o, r, p[0], p[1], p[2])


@kernel(refcounts=False)
def obstacle_distance(c, kind, o, r):
    """Signed distance [m] of cable ``c`` to the obstacle (negative: the cable
    goes through it) and the arc coordinate s [m] where it is reached: the
    smallest of OBSTACLE_SAMPLES + 1 points evenly spaced in [0, L0] brackets
    the minimum of sdf(P(s)) between its neighbours, where golden sections
    find it.  Along a straight cable sdf(P(s)) is convex (the distance to a
    convex set along a segment); a sag of a few per cent of the span keeps it
    unimodal within the bracket (docs/method.md, section 12)."""
    length = c[7]
    best, best_k = math.inf, 0
    for k in range(OBSTACLE_SAMPLES + 1):
        d = _obstacle_at(c, kind, o, r, length * k / OBSTACLE_SAMPLES)
        if d < best:
            best, best_k = d, k
    best_s = length * best_k / OBSTACLE_SAMPLES
    lo = length * max(best_k - 1, 0) / OBSTACLE_SAMPLES
    hi = length * min(best_k + 1, OBSTACLE_SAMPLES) / OBSTACLE_SAMPLES
    s1, s2 = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    f1, f2 = _obstacle_at(c, kind, o, r, s1), _obstacle_at(c, kind, o, r, s2)
    for _ in range(GOLDEN_STEPS):
        if f1 < f2:
            hi, s2, f2 = s2, s1, f1
            s1 = hi - _GOLDEN * (hi - lo)
            f1 = _obstacle_at(c, kind, o, r, s1)
        else:
            lo, s1, f1 = s1, s2, f2
            s2 = lo + _GOLDEN * (hi - lo)
            f2 = _obstacle_at(c, kind, o, r, s2)
    if f1 < best:
        best, best_s = f1, s1
    if f2 < best:
        best, best_s = f2, s2
    return best, best_s


#: Where the pair table starts in conditions.limits_vector (after its five
#: limits and the platform's weight and size).
TABLE_START = 7
#: Floats of one row of the obstacle table: cable i, kind, six numbers, clearance.
OBSTACLE_ROW = 9


def pair_table(robot) -> np.ndarray:
    """The checked pairs, obstacles and body as the kernels take them: m, then
    (i, j, clearance [m]) of each pair (Robot.interference_pairs); q, then
    (i, kind, six numbers [m], clearance [m]) of each cable and obstacle
    (Robot.obstacle_rows); then the body's block (Robot.body_table)."""
    pairs, clearances = robot.interference_pairs
    rows = robot.obstacle_rows
    return np.r_[float(len(pairs)), np.c_[pairs.astype(float), clearances].ravel(), float(len(rows)), rows.ravel(),
                 robot.body_table]


@kernel(refcounts=False)
def _rotation_entry(mp0, mp1, mp2, limits, inv, q):
    """R[p, q] = sum_k M[p, k] B^-1[k, q], row p of M = [r_a, r_b, r_a x r_b]
    being (mp0, mp1, mp2) and B^-1 row-major at ``limits[inv:]``."""
    return mp0 * limits[inv + q] + mp1 * limits[inv + 3 + q] + mp2 * limits[inv + 6 + q]


@kernel(refcounts=False)
def body_rotation(m_fx, m_fz, limits, start):
    """The platform's rotation R (9 floats, row-major) from two levers:
    R = [r_a, r_b, r_a x r_b] B^-1, with a, b and B^-1 from the body's block
    ``limits[start:]`` (Robot.body_table) and the levers from the wrench
    columns (stability.lever_of)."""
    a, b = int(limits[start + 2]), int(limits[start + 3])
    ax_, ay_, az_ = lever_of(m_fx, m_fz, a)
    bx_, by_, bz_ = lever_of(m_fx, m_fz, b)
    cx_, cy_, cz_ = ay_ * bz_ - az_ * by_, az_ * bx_ - ax_ * bz_, ax_ * by_ - ay_ * bx_
    inv = start + 4
    return (_rotation_entry(ax_, bx_, cx_, limits, inv, 0), _rotation_entry(ax_, bx_, cx_, limits, inv, 1),
            _rotation_entry(ax_, bx_, cx_, limits, inv, 2), _rotation_entry(ay_, by_, cy_, limits, inv, 0),
            _rotation_entry(ay_, by_, cy_, limits, inv, 1), _rotation_entry(ay_, by_, cy_, limits, inv, 2),
            _rotation_entry(az_, bz_, cz_, limits, inv, 0), _rotation_entry(az_, bz_, cz_, limits, inv, 1),
            _rotation_entry(az_, bz_, cz_, limits, inv, 2))


@kernel(refcounts=False)
def body_departure(y, m_fx, rotation, limits, start, i):
    """Cable i's departure from the platform's body [m] (docs/method.md,
    section 12): the body's size times the largest component, along the
    outward normals of the faces through its attachment point, of the cable's
    direction there (towards its winch, along its tension -(fx u + fz e_z)).
    Positive: the cable leaves the body outwards.  ``limits[start:]`` is the
    body's block (Robot.body_table), its normals in the platform frame, into
    which the direction is turned by ``rotation`` (:func:`body_rotation`)."""
    faces = int(limits[start])
    fx, fz = y[i, 0], y[i, 1]
    t = math.hypot(fx, fz)
    dx, dy, dz = fx * m_fx[0, i] / t, fx * m_fx[1, i] / t, -fz / t  # -(fx u + fz e_z) / |.|, u = -m_fx[0:2]
    r = rotation  # d in the platform frame: R^T d
    px = r[0] * dx + r[3] * dy + r[6] * dz
    py = r[1] * dx + r[4] * dy + r[7] * dz
    pz = r[2] * dx + r[5] * dy + r[8] * dz
    mask = int(limits[start + 13 + 4 * faces + 2 * i])
    best = -math.inf
    for f in range(faces):
        if (mask >> f) & 1:
            row = start + 13 + 4 * f
            best = max(best, limits[row] * px + limits[row + 1] * py + limits[row + 2] * pz)
    return limits[start + 1] * best


@kernel(refcounts=False)
def worst_pair(y, winches, w, ea, x_b, z_b, dirs, sign, limits, m_fz):
    """The interference margin of one pose: max over the checked pairs (the
    pair table of conditions.limits_vector, from TABLE_START) of clearance_k -
    distance_k [m] (positive: two cables closer than their clearance), then
    over the obstacle rows after them (clearance - signed distance of the
    cable to the obstacle), then over the cables' departures from the
    platform's body (clearance - :func:`body_departure`), and the item k where
    it is reached (a pair's index, m + an obstacle row's, or m + q + i for
    cable i and the body, q the obstacle rows) with its arc coordinates (s, t)
    (t nan for an obstacle, both nan for the body); (-inf, -1, nan, nan) with
    nothing to check.  ``dirs``, ``sign``: sign * dirs[0:2] are the u_i
    (dirs the wrench columns m_fx, sign -1), ``m_fz`` the other columns.  A pair
    whose chords' distance minus the sag bounds leaves it below the margin
    found so far is skipped (it cannot bind), an obstacle row too by its lower
    bound; the pair most likely to bind is measured first."""
    m = int(limits[TABLE_START])
    first = -1
    upper = -math.inf
    for k in range(m):
        row = TABLE_START + 1 + 3 * k
        a = _cable(y, winches, x_b, z_b, dirs, sign, w, ea, int(limits[row]))
        b = _cable(y, winches, x_b, z_b, dirs, sign, w, ea, int(limits[row + 1]))
        bound = limits[row + 2] - (_chords(a, b)[2] - sag_bound(a) - sag_bound(b) - BOUND_SLACK)
        if bound > upper:
            upper, first = bound, k
    best, where, bs, bt = -math.inf, -1, math.nan, math.nan
    for step in range(m):
        k = first if step == 0 else (step - 1 if step - 1 < first else step)
        if k < 0:
            break
        row = TABLE_START + 1 + 3 * k
        a = _cable(y, winches, x_b, z_b, dirs, sign, w, ea, int(limits[row]))
        b = _cable(y, winches, x_b, z_b, dirs, sign, w, ea, int(limits[row + 1]))
        clearance = limits[row + 2]
        if step > 0 and clearance - (_chords(a, b)[2] - sag_bound(a) - sag_bound(b) - BOUND_SLACK) <= best:
            continue
        d, s, t = pair_distance(a, b)
        if clearance - d > best:
            best, where, bs, bt = clearance - d, k, s, t
    start = TABLE_START + 1 + 3 * m
    rows = int(limits[start])
    for k in range(rows):
        row = start + 1 + OBSTACLE_ROW * k
        a = _cable(y, winches, x_b, z_b, dirs, sign, w, ea, int(limits[row]))
        kind = int(limits[row + 1])
        clearance = limits[row + 8]
        lower = obstacle_lower(a, kind, limits, row + 2)
        if lower > 0.0 and clearance - lower <= best:  # (0: the boxes meet, the cable may go through)
            continue
        d, s = obstacle_distance(a, kind, limits, row + 2)
        if clearance - d > best:
            best, where, bs, bt = clearance - d, m + k, s, math.nan
    start += 1 + OBSTACLE_ROW * rows
    if limits[start] > 0.0:
        rotation = body_rotation(dirs, m_fz, limits, start)  # (once a pose, for every cable)
        for i in range(winches.shape[0]):
            margin = limits[start + 13 + 4 * int(limits[start]) + 2 * i + 1] - body_departure(y, dirs, rotation, limits,
                                                                                              start, i)
            if margin > best:
                best, where, bs, bt = margin, m + rows + i, math.nan, math.nan
    return best, where, bs, bt


@kernel
def _worst_many(y, winches, w, ea, x_b, z_b, m_fx, m_fz, limits, out, where, at):
    for p in range(y.shape[0]):
        margin, k, s, t = worst_pair(y[p], winches, w, ea, x_b[p], z_b[p], m_fx[p], -1.0, limits, m_fz[p])
        out[p], where[p], at[p, 0], at[p, 1] = margin, k, s, t


@dataclass(frozen=True)
class Worst:
    """The interference margin of poses: ``margin`` (k,) [m], max over the
    checked pairs, obstacles and the body of clearance - distance (> 0:
    violated; -inf with nothing to check), the pair (k, 2) of cable indices
    where it is reached (-1 without; (i, -1) for cable i against an obstacle
    or the body), the ``obstacle`` (k,) index into Robot.obstacles (-1 for a
    pair, BODY for the platform's body), and the arc coordinates (k, 2) [m]
    from each winch (the second nan for an obstacle, both for the body)."""

    margin: np.ndarray
    pair: np.ndarray
    arc: np.ndarray
    obstacle: np.ndarray


#: Worst.obstacle of a cable leaving the platform's body.
BODY = -2


def worst_pairs(robot, y, x_b, z_b, u, lever) -> Worst:
    """:func:`worst_pair` for poses: ``y`` (k, n, 3) solutions, ``x_b``,
    ``z_b`` (k, n), ``u`` (k, n, 2) and ``lever`` (k, n, 3) their geometry
    (ik.pose_geometry)."""
    pairs, _ = robot.interference_pairs
    limits = np.r_[np.zeros(TABLE_START), pair_table(robot)]
    y = np.ascontiguousarray(y, dtype=float).reshape(-1, robot.n_cables, 3)
    k = len(y)
    out, where, at = np.empty(k), np.empty(k, dtype=np.int64), np.empty((k, 2))
    n = robot.n_cables
    m_fx, m_fz = wrench_rows(np.asarray(u, dtype=float).reshape(k, n, 2),
                             np.asarray(lever, dtype=float).reshape(k, n, 3))
    x_b, z_b = (np.ascontiguousarray(v, dtype=float).reshape(k, n) for v in (x_b, z_b))
    _worst_many(y, np.ascontiguousarray(robot.winches), robot.cable_weights, robot.stiffnesses, x_b, z_b, m_fx, m_fz,
                limits, out, where, at)
    pair = np.full((k, 2), -1, dtype=np.int64)
    obstacle = np.full(k, -1, dtype=np.int64)
    m, q = len(pairs), len(robot.obstacle_rows)
    is_pair = (where >= 0) & (where < m)
    pair[is_pair] = pairs[where[is_pair]]
    on_obstacle = (where >= m) & (where < m + q)
    rows = where[on_obstacle] - m
    pair[on_obstacle, 0] = robot.obstacle_rows[rows, 0].astype(np.int64)
    obstacle[on_obstacle] = rows // max(robot.n_cables, 1)
    on_body = where >= m + q
    pair[on_body, 0] = where[on_body] - m - q
    obstacle[on_body] = BODY
    return Worst(out, pair, at, obstacle)


# -- curves for plots and tests ------------------------------------------------


@dataclass(frozen=True)
class CableCurve:
    """One cable's curve: winch A [m], horizontal unit direction u towards its
    platform point, its forces fx, fz at B [N], rest length L0 [m], weight per
    metre w [N/m] and stiffness EA [N]."""

    winch: np.ndarray
    direction: np.ndarray
    fx: float
    fz: float
    rest_length: float
    w: float
    ea: float

    def at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(points (k, 3), tangents dP/ds (k, 3)) at unstrained arc coordinates
        ``s`` (k,) [m], from one closure evaluation (module docstring)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        c = cable.closure(self.fx, self.fz + self.w * (s - self.rest_length), s, self.w, self.ea)
        u = np.array([self.direction[0], self.direction[1], 0.0])
        up = np.array([0.0, 0.0, 1.0])
        points = self.winch + np.outer(c.x, u) + np.outer(c.z, up)
        tangents = np.outer(self.w * c.x_fz + c.x_l, u) + np.outer(self.w * c.z_fz + c.z_l, up)
        return points, tangents

    def points(self, s) -> np.ndarray:
        """(k, 3) points at unstrained arc coordinates ``s`` (k,) [m]."""
        return self.at(s)[0]

    def tangents(self, s) -> np.ndarray:
        """(k, 3) dP/ds at ``s`` (k,)."""
        return self.at(s)[1]

    def as_tuple(self) -> tuple:
        """The kernels' tuple of this cable (its chord's end from its own closure)."""
        end = cable.closure(self.fx, self.fz, self.rest_length, self.w, self.ea)
        return (*(float(v) for v in self.winch), float(self.direction[0]), float(self.direction[1]), self.fx,
                self.fz, self.rest_length, self.w, self.ea, float(end.x), float(end.z))


def cable_curves(robot, position, rotation, y) -> list[CableCurve]:
    """The curves of a pose's cables: G at ``position`` [m], ``rotation`` (3, 3),
    ``y`` (n, 3) the IK solution (fx, fz, L0 per cable)."""
    b = np.asarray(position, dtype=float) + robot.attachments @ np.asarray(rotation, dtype=float).T  # (n, 3)
    w, ea = robot.cable_weights, robot.stiffnesses
    curves = []
    for i in range(robot.n_cables):
        horizontal = (b[i] - robot.winches[i])[:2]
        u = horizontal / np.linalg.norm(horizontal)
        curves.append(CableCurve(robot.winches[i].copy(), u, float(y[i, 0]), float(y[i, 1]), float(y[i, 2]),
                                 float(w[i]), float(ea[i])))
    return curves


@dataclass(frozen=True)
class Closest:
    """The closest points of two cables: their ``distance`` [m], the arc
    coordinates ``s``, ``t`` [m] (from each winch) and the points themselves."""

    distance: float
    s: float
    t: float
    point_a: np.ndarray
    point_b: np.ndarray


def closest_points(a: CableCurve, b: CableCurve) -> Closest:
    """The closest points of cables ``a`` and ``b`` (:func:`pair_distance`)."""
    distance, s, t = pair_distance(a.as_tuple(), b.as_tuple())
    return Closest(float(distance), float(s), float(t), a.points(s)[0], b.points(t)[0])
