"""Compiled branch following along a path of poses (docs/method.md, section 9).

The algorithm, as :func:`follow` implements it:

1. The path is a list of waypoints (position, rotation).  Segment k runs from
   waypoint k to k + 1: the position moves on the straight line, the rotation
   turns about the fixed body axis ``turns[k]`` (R(t) = R_k exp(t [w_k])), for t
   in [0, 1].
2. The IK solution of waypoint 0 (given) is followed by continuation: Newton
   from the last accepted solution at t + h, the nominal step h making at most
   ``step`` metres and ``angle_step`` radians.  A trial is accepted when Newton
   converges on the same branch (same sign of the determinant of the reduced
   Jacobian) to a regular solution (condition number below the singular limit).
   A rejected trial halves h; when h is below the segment's ``h_min`` (1 mm and
   1 mrad by default) the branch ends there.  An accepted trial doubles h, up to
   the nominal step.
3. The end of the branch is labelled ``singular`` (a fold: the reduced
   Jacobian's determinant vanishes) when the trial converged to the other sign
   of the determinant or to a singular solution, or when 1/condition², which
   vanishes at a fold, extrapolated linearly from the last two accepted
   solutions, reaches zero within FOLD_REACH times the failing step; otherwise
   ``no_solution``.
4. At every accepted solution the built-in optional conditions are evaluated
   (:func:`conditions.margin_of`, one formula per condition).  The first time
   one turns on, the crossing is located by bisection on its sub-step, to h_min,
   each trial continued from the inside end; the first *event* (a crossing or
   the end of the branch) is reported with its inside solution.  A crossing does
   not stop the following: the solution still exists, and the margins of every
   later waypoint are wanted.
5. With ``first_event_only`` the following stops at the first crossing: how
   :mod:`..reach.path` locates the next exit after a waypoint (its distance to the
   border along the path) and how the polygons locate an edge's event.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..compiled.jit import claim, kernel, prange
from ..model.cable import lowest_point_scalar, min_tension_scalar
from ..model.conditions import (GROUND_AT, GROUND_CODE, INTERFERENCE_CODE, SIZE_AT, STABILITY_CODE, WEIGHT_AT,
                                lowest_set_bit, margin_of, violated_bits)
from ..model.interference import worst_pair
from ..model.stability import margin_scalar
from .crane_kernel import crane_geometry, impose_angles, newton_crane
from .ik_kernel import STIFFNESS, escape_margin, ground_into, newton_pose, pose_geometry_scalar, workspace

#: Labels of the end of a branch (condition bits >= 0 are optional conditions).
SINGULAR, NO_SOLUTION = -1, -2
#: Event kinds.
NO_EVENT, BRANCH_END, CROSSING = 0, 1, 2
#: A fold is predicted when the extrapolated zero of 1/condition² lies within
#: this many failing steps beyond the last accepted solution.
FOLD_REACH = 4.0
#: Near a fold where no condition holds yet, the smallest step is divided by
#: this before the end of the branch is decided: a cable going slack at a fold
#: sweeps its lowest point through metres within a millimetre, so the ground is
#: often met within the last step before the fold (docs/method.md, section 9).
FOLD_REFINE = 1e-4
#: Smallest step in a segment's parameter t (0 to 1): a few units in the last
#: place of t = 1, so that t + h > t and every loop of :func:`follow` and
#: :func:`_locate` progresses however small the requested precision.
T_RESOLUTION = 1e-15
#: A crossing is located when its margin at the inside end is within this of 0
#: (metres, or a fraction of a limit).
MARGIN_TOLERANCE = 1e-7
#: :func:`_refine` stops when the bracket is this fraction of h_min wide for
#: n > 6 cables, 1e-6 for the others.  A redundant robot's margin can jump
#: across the crossing (the member the tension distribution reports changes
#: there, by far more than MARGIN_TOLERANCE), so that its regula falsi ends on
#: the bracket: a micrometre for a millimetre's h_min is what the polygons need.
REDUNDANT_WIDTH = 1e-3
#: Counters: sub-steps tried, Newton iterations.
N_TRIED, N_ITERATIONS = 0, 1


class Route(NamedTuple):
    """A path as the kernels follow it (n waypoints, n - 1 segments)."""

    positions: np.ndarray  # (n, 3) [m]
    rotations: np.ndarray  # (n, 3, 3)
    turns: np.ndarray  # (n - 1, 3): R(t) = R_k exp(t [turns[k]]) on segment k
    substeps: np.ndarray  # (n - 1,) int64: nominal sub-steps of each segment
    h_min: np.ndarray  # (n - 1,): smallest step of each segment, in t


class Rules(NamedTuple):
    """What ends a branch and what is crossed along it."""

    singular_condition: float  # condition number from which a solution is singular
    codes: np.ndarray  # int64 margin codes of the optional conditions, by bit
    limits: np.ndarray  # conditions.limits_vector
    #: A redundant robot's distribution runs the ground's pass (the ground
    #: among ``codes``: :func:`wants_ground`); a section's polygons do not
    #: (polygons.locate_events).
    ground: bool


class Waypoints(NamedTuple):
    """What :func:`follow` fills per waypoint."""

    y: np.ndarray  # (n, rows, 3) the solution on the followed branch (a crane: its orientation row last)
    reached: np.ndarray  # (n,) bool
    condition: np.ndarray  # (n,) condition number
    mask: np.ndarray  # (n,) int64 bits of the violated conditions
    terms: np.ndarray  # (n, 5, cables) cable_terms


class Scratch(NamedTuple):
    """The work arrays a following shares with its helpers."""

    geo: tuple  # geometry_at's (x_b, z_b, m_fx, m_fz)
    lever: np.ndarray  # (6, 3)
    ws: tuple  # ik_kernel.workspace()
    counters: np.ndarray  # int64 (N_TRIED, N_ITERATIONS), accumulated
    position: np.ndarray  # (3,) the pose being tried
    rotation: np.ndarray  # (3, 3)


@kernel(refcounts=False)
def rotation_at(r0, turn, t, out):
    """out = r0 exp(t [turn]x) (Rodrigues); ``turn`` is a rotation vector [rad]."""
    theta = t * math.sqrt(turn[0] ** 2 + turn[1] ** 2 + turn[2] ** 2)
    if theta == 0.0:
        for a in range(3):
            for b in range(3):
                out[a, b] = r0[a, b]
        return
    kx, ky, kz = turn[0] * t / theta, turn[1] * t / theta, turn[2] * t / theta
    s, c = math.sin(theta), 1.0 - math.cos(theta)
    # exp(t [turn]x), row by row (scalars: no array, so no reference counting).
    e00, e01, e02 = 1.0 - c * (ky * ky + kz * kz), -s * kz + c * kx * ky, s * ky + c * kx * kz
    e10, e11, e12 = s * kz + c * kx * ky, 1.0 - c * (kx * kx + kz * kz), -s * kx + c * ky * kz
    e20, e21, e22 = -s * ky + c * kx * kz, s * kx + c * ky * kz, 1.0 - c * (kx * kx + ky * ky)
    for a in range(3):
        r_a0, r_a1, r_a2 = r0[a, 0], r0[a, 1], r0[a, 2]
        out[a, 0] = r_a0 * e00 + r_a1 * e10 + r_a2 * e20
        out[a, 1] = r_a0 * e01 + r_a1 * e11 + r_a2 * e21
        out[a, 2] = r_a0 * e02 + r_a1 * e12 + r_a2 * e22


@kernel(refcounts=False)
def geometry_at(model, position, rotation, geo, lever):
    """Fill ``geo`` = (x_b, z_b, m_fx, m_fz) and ``lever`` (6, 3) = R b_i at the
    pose; True when a platform point is straight below its winch."""
    attachments = model.attachments
    for i in range(attachments.shape[0]):
        for a in range(3):
            lever[i, a] = (rotation[a, 0] * attachments[i, 0] + rotation[a, 1] * attachments[i, 1]
                           + rotation[a, 2] * attachments[i, 2])
    x_b, z_b, m_fx, m_fz = geo
    return pose_geometry_scalar(position[0], position[1], position[2], lever, model.winches, model.degenerate_distance,
                                x_b, z_b, m_fx, m_fz)


@kernel(refcounts=False)
def solution_geometry(model, position, rotation, y, geo, lever, ws):
    """:func:`geometry_at` of the pose a solution ``y`` stands at: a crane's
    rotation is that of its orientation row (crane_kernel), not ``rotation``."""
    if model.free.shape[0] > 0:
        return crane_geometry(model, position[0], position[1], position[2], y[model.winches.shape[0]], geo, lever,
                              ws[21][0])
    return geometry_at(model, position, rotation, geo, lever)


@kernel(refcounts=False)
def solve_at(model, position, rotation, y, geo, lever, ws, counters):
    """Newton at the pose (position, rotation) from ``y`` (n, 3), in place;
    (converged, condition, sign of det); ``model`` a continuation.RobotData.
    For a crane, ``y`` (n + 1, 3) ends with its orientation row: the imposed
    angles are taken from ``rotation``, the free ones solved from the row's."""
    x_b, z_b, m_fx, m_fz = geo
    counters[N_TRIED] += 1
    for i in range(model.winches.shape[0]):
        if not (y[i, 0] > 0.0 and y[i, 2] > 0.0):
            return False, math.inf, 0.0, math.nan
    if model.free.shape[0] > 0:
        impose_angles(model, rotation, y)
        converged, it, residual, condition, sign = newton_crane(
            model, position[0], position[1], position[2], y, geo, ws, model.max_iterations, model.stall_after, 0)
    else:
        if geometry_at(model, position, rotation, geo, lever):
            return False, math.inf, 0.0, math.nan
        converged, it, residual, condition, sign = newton_pose(
            x_b, z_b, m_fx, m_fz, model.platform_weight, y, model.cable_weight, model.stiffness, model.tolerance,
            model.max_iterations, model.stall_after, 0, model.max_log_step, model.force_scale, model.moment_scale,
            model.length_scale, ws)
    counters[N_ITERATIONS] += it
    if converged and escape_margin(y, x_b, z_b, model.platform_weight, model.escape_rest_ratio,
                                   model.escape_fx_fraction) > 0.0:
        return False, math.inf, 0.0, residual  # an escaped solution is no solution of the workspace
    return converged, condition, sign, residual


@kernel(refcounts=False)
def condition_bits(model, codes, limits, y, geo, ws):
    """Bit mask of the built-in optional conditions violated by ``y`` (bit k:
    margin code ``codes[k]``), with the pose's geometry ``geo`` from :func:`solve_at`
    (``ws``: its workspace, whose STIFFNESS matrix the stability margin uses)."""
    return violated_bits(codes, limits, y, model.winches, model.cable_weight, model.stiffness, geo[0], geo[1], geo[2],
                         geo[3], ws[STIFFNESS])


@kernel(refcounts=False)
def cable_terms(model, y, z_b, residual, out):
    """Per cable into ``out`` (5, 6): tension at the winch, at the platform, the
    smallest tension along the cable [N], the world altitude of its lowest
    point [m]; out[4, 0] = the largest scaled residual of the 18 equations."""
    winches, w, ea = model.winches, model.cable_weight, model.stiffness
    for i in range(winches.shape[0]):
        fx, fz, l0 = y[i, 0], y[i, 1], y[i, 2]
        out[0, i] = math.hypot(fx, fz - w[i] * l0)
        out[1, i] = math.hypot(fx, fz)
        out[2, i] = min_tension_scalar(fx, fz, l0, w[i])
        out[3, i] = winches[i, 2] + lowest_point_scalar(fx, fz, l0, w[i], ea[i], z_b[i])
        out[4, i] = residual


@kernel
def request_workspace(model, limits, ground):
    """ik_kernel.workspace for a request: a redundant robot's tension
    distribution takes the cables' max tensions from the last n entries of the
    request's limits vector (conditions.cable_limit) and, with ``ground``,
    keeps every cable's lowest point above the ground too where the tension
    optimum does not (the ground's pass, docs/method.md, section 11)."""
    nc = model.winches.shape[0]
    ws = workspace(nc, limits[limits.shape[0] - nc:], model.fx_floor, model.kappa)
    if ground:
        ground_into(ws, model.winches, limits[GROUND_AT])
    return ws


@kernel
def wants_ground(codes):
    """Whether the built-in conditions ``codes`` hold the ground's."""
    for k in range(codes.shape[0]):
        if codes[k] == GROUND_CODE:
            return True
    return False


@kernel
def check_from_seed(model, codes, limits, position, rotation, y, terms, counters):
    """check_pose's compiled path: Newton from the seed ``y`` (6, 3, updated in
    place) at the pose (position, rotation).  Returns (reached, condition number,
    bits of the built-in conditions ``codes`` violated); ``terms`` (5, 6) filled as
    :func:`cable_terms` does when reached (a solution within the escape bound)."""
    nc = model.winches.shape[0]
    geo = (np.empty(nc), np.empty(nc), np.empty((6, nc)), np.empty((6, nc)))
    lever = np.empty((nc, 3))
    ws = request_workspace(model, limits, wants_ground(codes))
    converged, condition, _, residual = solve_at(model, position, rotation, y, geo, lever, ws, counters)
    if not converged:
        return False, condition, np.int64(0)
    cable_terms(model, y, geo[1], residual, terms)
    return True, condition, condition_bits(model, codes, limits, y, geo, ws)


@kernel(refcounts=False)
def _pose(route, k, t, position, rotation):
    """The pose at ``t`` on segment k of ``route``, into position and rotation."""
    positions = route.positions
    for a in range(3):
        position[a] = positions[k, a] + t * (positions[k + 1, a] - positions[k, a])
    rotation_at(route.rotations[k], route.turns[k], t, rotation)


@kernel
def follow(model, rules, route, y0, out, event, event_y, counters, first_event_only):
    """Follow the branch of the solution Newton reaches at waypoint 0 from ``y0``
    along ``route`` (a :class:`Route`) under ``rules`` (:class:`Rules`); fill
    ``out`` (:class:`Waypoints`) at the waypoints reached.

    ``event`` (7,) = (kind, segment, t, label) of the first event, segment -1 for
    waypoint 0, its inside solution in ``event_y``; then (segment, t, label) of
    the end of the branch (segment -2 when the branch reaches the last
    waypoint).  ``first_event_only``: stop at a first crossing (its segment is returned; the waypoint outputs are then
    incomplete).  Returns the index of the last waypoint reached: -1 when Newton
    from ``y0`` does not converge at waypoint 0 (``y0`` keeps where it went), -2
    when it converges to a singular solution.
    """
    singular_condition, codes, limits, ground = rules
    h_min = route.h_min
    n = route.positions.shape[0]
    nc = model.winches.shape[0]
    geo = (np.empty(nc), np.empty(nc), np.empty((6, nc)), np.empty((6, nc)))
    ws = request_workspace(model, limits, ground)
    lever = np.empty((nc, 3))
    position, rotation = np.empty(3), np.empty((3, 3))
    scratch = Scratch(geo, lever, ws, counters, position, rotation)
    trial = np.empty(y0.shape)
    event[0] = NO_EVENT
    event[4] = -2
    # Waypoint 0.
    ok, condition, sign, residual = solve_at(model, route.positions[0], route.rotations[0], y0, geo, lever, ws,
                                             counters)
    if not ok:
        return -1
    if not condition < singular_condition:
        return -2
    current = y0.copy()
    mask = condition_bits(model, codes, limits, current, geo, ws)
    cable_terms(model, current, geo[1], residual, out.terms[0])
    _reached(0, current, condition, mask, out)
    if mask != 0:
        event[0], event[1], event[2], event[3] = CROSSING, -1, 0.0, lowest_set_bit(mask)
        event_y[:, :] = current
    # History for the fold test: the last two accepted (parameter, condition),
    # and the solution before the current one.
    y_prev = np.empty(y0.shape)
    last = n - 1
    for k in range(n - 1):
        nominal = 1.0 / route.substeps[k]
        h = nominal
        t = 0.0
        t_prev, c_prev = -math.inf, math.nan
        floor = max(h_min[k], T_RESOLUTION)  # smallest step; FOLD_REFINE times smaller near a fold
        while t < 1.0:
            h = min(h, 1.0 - t)
            t_new = 1.0 if 1.0 - (t + h) < 1e-12 else t + h
            _pose(route, k, t_new, position, rotation)
            trial[:, :] = current
            ok, c, s, res = solve_at(model, position, rotation, trial, geo, lever, ws, counters)
            if ok and s == sign and c < singular_condition:
                new_mask = condition_bits(model, codes, limits, trial, geo, ws)
                if new_mask != 0 and mask == 0 and event[0] == NO_EVENT:
                    _locate(model, rules, route, k, t, t_new, current, sign, new_mask, event, event_y, scratch)
                    if first_event_only:
                        return k
                mask = new_mask
                t_prev, c_prev = t, condition
                y_prev[:, :] = current
                current[:, :] = trial
                condition = c
                t = t_new
                if t == 1.0:
                    cable_terms(model, current, geo[1], res, out.terms[k + 1])
                h = min(2.0 * h, nominal)
                continue
            if h > floor:
                h *= 0.5
                continue
            # The branch ends in (t, t + h).
            label, reach = _end_label(ok and (s != sign or not c < singular_condition), t_prev, c_prev, t,
                                      condition, h)
            if mask == 0 and event[0] == NO_EVENT and floor == max(h_min[k], T_RESOLUTION):
                # The branch ends and no condition holds yet: approach its end
                # FOLD_REFINE times closer before deciding what ends it.
                floor = max(h_min[k] * FOLD_REFINE, T_RESOLUTION)
                h *= 0.5
                continue
            if label == SINGULAR and mask == 0 and event[0] == NO_EVENT and math.isfinite(t_prev):
                _fold_crossing(model, rules, route, k, t_prev, y_prev, t, current,
                               t + (reach if math.isfinite(reach) else 0.5 * h), sign, event, event_y, scratch)
            if event[0] == NO_EVENT:
                event[0], event[1], event[2], event[3] = BRANCH_END, k, t, label
                event_y[:, :] = current
            event[4], event[5], event[6] = k, t, label
            last = k
            break
        if t < 1.0:
            break
        _reached(k + 1, current, condition, mask, out)
    return last


@kernel
def _reached(k, y, condition, mask, out):
    """Waypoint ``k`` reached with the solution ``y`` (into ``out``, Waypoints)."""
    out.y[k] = y
    out.reached[k] = True
    out.condition[k] = condition
    out.mask[k] = mask


@kernel(refcounts=False)
def _end_label(folded, t_prev, c_prev, t, condition, h):
    """What ends a branch in (t, t + h), and how far beyond t its fold lies:
    (SINGULAR, reach) when Newton converged past it on another sheet
    (``folded``: the determinant's sign changed or the condition number blew
    up) or the condition number's growth from (t_prev, c_prev) to (t,
    condition) extrapolates to a fold within FOLD_REACH steps; else
    (NO_SOLUTION, reach)."""
    label = NO_SOLUTION
    reach = math.inf
    if math.isfinite(c_prev) and math.isfinite(condition) and condition > c_prev:
        # 1/c^2 vanishes at a fold: its zero t* beyond t, extrapolated linearly.
        g0, g1 = 1.0 / (c_prev * c_prev), 1.0 / (condition * condition)
        reach = g1 * (t - t_prev) / (g0 - g1)
    if folded:
        label = SINGULAR
        reach = min(reach, h)  # the fold lies in (t, t + h)
    elif reach <= FOLD_REACH * h:
        label = SINGULAR
    return label, reach


@kernel
def _locate(model, rules, route, k, lo, hi, y_lo_in, sign, hi_mask, event, event_y, scratch):
    """Bisect the crossing of an optional condition on segment k between lo
    (inside, solution ``y_lo_in``) and hi (violated, mask ``hi_mask``)."""
    singular_condition, codes, limits, _ = rules
    geo, lever, ws, counters, position, rotation = scratch
    y_lo = y_lo_in.copy()
    trial = np.empty(y_lo.shape)
    while hi - lo > max(route.h_min[k], T_RESOLUTION):
        mid = 0.5 * (lo + hi)
        _pose(route, k, mid, position, rotation)
        trial[:, :] = y_lo
        ok, c, s, res = solve_at(model, position, rotation, trial, geo, lever, ws, counters)
        if not (ok and s == sign and c < singular_condition):
            hi = mid
            continue
        m = condition_bits(model, codes, limits, trial, geo, ws)
        if m != 0:
            hi, hi_mask = mid, m
        else:
            lo = mid
            y_lo[:, :] = trial
    bit = lowest_set_bit(hi_mask)
    lo = _refine(model, rules, route, k, lo, hi, y_lo, sign, codes[bit], scratch)
    event[0], event[1], event[2], event[3] = CROSSING, k, lo, bit
    event_y[:, :] = y_lo


@kernel
def _margin(model, code, limits, y, geo):
    """Margin of built-in condition ``code`` (> 0: violated) at solution y, at
    the pose of geometry ``geo``."""
    winches, w, ea = model.winches, model.cable_weight, model.stiffness
    if code == INTERFERENCE_CODE:
        return worst_pair(y, winches, w, ea, geo[0], geo[1], geo[2], -1.0, limits, geo[3])[0]
    if code == STABILITY_CODE:
        return margin_scalar(y, w, ea, geo[0], geo[1], geo[2], geo[3], limits[WEIGHT_AT], limits[SIZE_AT],
                             np.empty((6, 6)))  # (this kernel allocates: its ground margin too)
    z_b = geo[1]
    lowest = np.empty(winches.shape[0])
    for i in range(winches.shape[0]):
        lowest[i] = winches[i, 2] + lowest_point_scalar(y[i, 0], y[i, 1], y[i, 2], w[i], ea[i], z_b[i])
    return margin_of(code, y, lowest, w, limits)


@kernel
def _refine(model, rules, route, k, lo, hi, y_lo, sign, code, scratch):
    """Move the inside end ``lo`` (solution ``y_lo``, updated) of a crossing's
    bracket [lo, hi] onto the crossing: regula falsi (Illinois) on the
    condition's margin, a bisection where a trial fails, until the margin at lo
    is within MARGIN_TOLERANCE of zero or the bracket is 1e-6 h_min wide
    (REDUNDANT_WIDTH h_min for n > 6 cables).  The located pose stays an
    inside one, within h_min of where bisection left it."""
    singular_condition, limits, h_min = rules.singular_condition, rules.limits, route.h_min[k]
    geo, lever, ws, counters, position, rotation = scratch
    trial = np.empty(y_lo.shape)
    _pose(route, k, lo, position, rotation)
    solution_geometry(model, position, rotation, y_lo, geo, lever, ws)
    m_lo = _margin(model, code, limits, y_lo, geo)
    m_hi = math.nan
    side = 0
    width = (REDUNDANT_WIDTH if model.winches.shape[0] > 6 else 1e-6) * h_min
    for _ in range(40):
        if not (-m_lo > MARGIN_TOLERANCE) or hi - lo <= width:
            break
        mid = 0.5 * (lo + hi)
        if math.isfinite(m_hi) and m_hi > m_lo:
            mid = lo - m_lo * (hi - lo) / (m_hi - m_lo)
            guard = 0.01 * (hi - lo)
            mid = min(max(mid, lo + guard), hi - guard)
        _pose(route, k, mid, position, rotation)
        trial[:, :] = y_lo
        ok, c, s, res = solve_at(model, position, rotation, trial, geo, lever, ws, counters)
        if not (ok and s == sign and c < singular_condition):
            hi, m_hi, side = mid, math.nan, 0
            continue
        m = _margin(model, code, limits, trial, geo)
        if m > 0.0:
            hi, m_hi = mid, m
            if side == 2:
                m_lo *= 0.5
            side = 2
        else:
            lo, m_lo = mid, m
            y_lo[:, :] = trial
            if side == 1:
                m_hi *= 0.5
            side = 1
    return lo


@kernel
def _extrapolated_bits(sq, model, rules, route, k, t_fold, u_f, slope, y, scratch):
    """Conditions violated by the solution extrapolated to s = ``sq`` before the
    fold (into ``y``), at the pose t_fold - sq² of segment k."""
    for i in range(y.shape[0]):
        for j in range(3):
            u = u_f[i, j] + slope[i, j] * sq
            y[i, j] = u if (j == 1 or i >= model.winches.shape[0]) else math.exp(u)
    geo, position, rotation = scratch.geo, scratch.position, scratch.rotation
    _pose(route, k, t_fold - sq * sq, position, rotation)
    if solution_geometry(model, position, rotation, y, geo, scratch.lever, scratch.ws):
        return np.int64(0)
    return condition_bits(model, rules.codes, rules.limits, y, geo, scratch.ws)


@kernel
def _fold_crossing(model, rules, route, k, t_prev, y_prev, t, y_cur, t_fold, sign, event, event_y, scratch):
    """Is an optional condition crossed between the last accepted solution (t,
    ``y_cur``, inside) and the fold at ``t_fold`` where the branch ends?

    Near a fold the branch is a parabola in the path parameter: the unknowns are
    smooth in s = sqrt(t_fold - t), and a cable going slack there (its sag, hence
    its lowest point, sweeping metres within a millimetre) can meet the ground
    well within the last step.  The unknowns (log fx, fz, log L0) are
    extrapolated linearly in s from the last two accepted solutions to the fold
    (s = 0); when the conditions are violated there, the crossing is bisected in
    s on that extrapolation to h_min in t and becomes the event, its inside
    solution refined by Newton (or the last accepted one if Newton fails)."""
    if not (t_fold > t > t_prev):
        return
    singular_condition, codes, limits, _ = rules
    geo, lever, ws, counters, position, rotation = scratch
    h_min = route.h_min[k]
    s_cur, s_prev = math.sqrt(t_fold - t), math.sqrt(t_fold - t_prev)
    u_f = np.empty(y_cur.shape)
    slope = np.empty(y_cur.shape)
    for i in range(y_cur.shape[0]):
        for j in range(3):
            a, b = y_cur[i, j], y_prev[i, j]
            if j != 1 and i < model.winches.shape[0]:  # (a crane's angles: linear)
                a, b = math.log(a), math.log(b)
            slope[i, j] = (b - a) / (s_prev - s_cur)
            u_f[i, j] = a - slope[i, j] * s_cur
    y = np.empty(y_cur.shape)
    args = (model, rules, route, k, t_fold, u_f, slope, y, scratch)
    bits = _extrapolated_bits(0.0, *args)
    if bits == 0:
        return
    lo, hi = 0.0, s_cur  # violated at lo, inside at hi
    for _ in range(60):
        if hi * hi - lo * lo <= h_min:
            break
        mid = 0.5 * (lo + hi)
        m = _extrapolated_bits(mid, *args)
        if m != 0:
            lo, bits = mid, m
        else:
            hi = mid
    _extrapolated_bits(hi, *args)
    trial = y.copy()
    t_star = t_fold - hi * hi
    _pose(route, k, t_star, position, rotation)
    ok, c, s, res = solve_at(model, position, rotation, trial, geo, lever, ws, counters)
    bit = lowest_set_bit(bits)
    if ok and s == sign and c < singular_condition and condition_bits(model, codes, limits, trial, geo, ws) == 0:
        t_star = _refine(model, rules, route, k, t_star, t_fold - lo * lo, trial, sign, codes[bit], scratch)
        event_y[:, :] = trial
    else:
        t_star = t
        event_y[:, :] = y_cur
    event[0], event[1], event[2], event[3] = CROSSING, k, t_star, bit


@kernel
def rotvec_between(a, b, out):
    """Rotation vectors out[k] (3,) with b[k] = a[k] exp([out[k]]) (body frame)."""
    for n in range(a.shape[0]):
        m = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                m[i, j] = a[n, 0, i] * b[n, 0, j] + a[n, 1, i] * b[n, 1, j] + a[n, 2, i] * b[n, 2, j]
        c = min(1.0, max(-1.0, (m[0, 0] + m[1, 1] + m[2, 2] - 1.0) / 2.0))
        angle = math.acos(c)
        sx, sy, sz = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]
        if angle < 1e-6:
            f = 0.5 + angle * angle / 12.0
            out[n, 0], out[n, 1], out[n, 2] = f * sx, f * sy, f * sz
        elif angle < math.pi - 1e-3:
            f = angle / (2.0 * math.sin(angle))
            out[n, 0], out[n, 1], out[n, 2] = f * sx, f * sy, f * sz
        else:
            # Near a half turn the skew part vanishes: the axis from m = c I + (1 - c) k k^T + sin [k].
            i = 0
            for d in range(1, 3):
                if m[d, d] > m[i, i]:
                    i = d
            k = np.empty(3)
            k[i] = math.sqrt(max(0.0, (m[i, i] - c) / (1.0 - c)))
            for d in range(3):
                if d != i:
                    k[d] = (m[i, d] + m[d, i]) / (2.0 * (1.0 - c) * k[i])
            if k[0] * sx + k[1] * sy + k[2] * sz < 0.0:
                k = -k
            norm = math.sqrt(k[0] ** 2 + k[1] ** 2 + k[2] ** 2)
            for d in range(3):
                out[n, d] = angle * k[d] / norm


@kernel
def edge_events(model, singular_condition, a, b, rotation, y_in, h_min, codes, limits, ground, kind, t_event,
                label, y_event, counters, threads):
    """The first event on each grid edge of a polygonal border (docs/method.md,
    section 6): the branch of ``y_in[e]`` at position a[e] followed by
    :func:`follow` toward b[e] at a fixed rotation, in one step shrunk as
    needed down to ``h_min`` (in t).  Per edge: ``kind`` (NO_EVENT, BRANCH_END,
    CROSSING), ``t_event`` (the inside end of the event on the edge), ``label``
    (SINGULAR, NO_SOLUTION or the bit of ``codes``) and ``y_event`` (the inside
    solution there).  NO_EVENT: the branch reaches b[e] inside.  ``ground``:
    as :class:`Rules`' (a section's polygons pass False).  The edges are
    independent: each of ``threads`` threads takes the next edge when it is
    free (one thread: no parallel region, as without a thread-safe layer)."""
    next_edge = np.zeros(1, dtype=np.int64)
    if threads <= 1:
        _edge_events(model, singular_condition, a, b, rotation, y_in, h_min, codes, limits, ground, kind,
                     t_event, label, y_event, counters, next_edge)
        return counters
    local = np.zeros((threads, counters.size), dtype=np.int64)
    _edge_events_parallel(model, singular_condition, a, b, rotation, y_in, h_min, codes, limits, ground, kind,
                          t_event, label, y_event, local, next_edge)
    for t in range(threads):
        for k in range(counters.size):
            counters[k] += local[t, k]
    return counters


@kernel(parallel=True)
def _edge_events_parallel(model, singular_condition, a, b, rotation, y_in, h_min, codes, limits, ground, kind,
                          t_event, label, y_event, local, next_edge):
    """:func:`_edge_events` on local.shape[0] threads, each counting into its
    row of ``local``.  Its arrays come from the caller: allocated here, numba
    would make parallel regions of them (and may read the shared counter
    before the loop's claims)."""
    for t in prange(local.shape[0]):
        _edge_events(model, singular_condition, a, b, rotation, y_in, h_min, codes, limits, ground, kind,
                     t_event, label, y_event, local[t], next_edge)


@kernel
def _edge_events(model, singular_condition, a, b, rotation, y_in, h_min, codes, limits, ground, kind, t_event,
                 label, y_event, counters, next_edge):
    """:func:`edge_events` on the edges this thread claims from the shared
    ``next_edge`` (:func:`jit.claim`) until none is left."""
    positions = np.empty((2, 3))
    rotations = np.empty((2, 3, 3))
    rotations[0] = rotation
    rotations[1] = rotation
    h = np.empty(1)
    route = Route(positions, rotations, np.zeros((1, 3)), np.ones(1, dtype=np.int64), h)
    rules = Rules(singular_condition, codes, limits, ground)
    rows, nc = y_in.shape[1], model.winches.shape[0]
    out = Waypoints(np.empty((2, rows, 3)), np.zeros(2, dtype=np.bool_), np.empty(2), np.zeros(2, dtype=np.int64),
                    np.empty((2, 5, nc)))
    event = np.empty(7)
    event_y = np.empty((rows, 3))
    y0 = np.empty((rows, 3))
    while True:
        e = claim(next_edge)
        if e >= a.shape[0]:
            break
        positions[0] = a[e]
        positions[1] = b[e]
        h[0] = h_min[e]
        y0[:, :] = y_in[e]
        last = follow(model, rules, route, y0, out, event, event_y, counters, True)
        if last < 0:  # the in end's own solution did not re-converge: no event known
            kind[e] = NO_EVENT
            continue
        kind[e] = int(event[0])
        t_event[e] = event[2]
        label[e] = int(event[3])
        y_event[e] = event_y
