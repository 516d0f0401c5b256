"""Compiled Newton-Raphson for the 18 IK equations, one pose after another.

The loops are compiled by numba: a pose costs a few microseconds instead of the
hundreds that numpy's per-call overhead would take on arrays of 6 cables.  The
cable formulas come from :mod:`.cable`; the wrench matrix (m_fx, m_fz) is built
by :func:`.ik.wrench_columns` and passed in.  The algebra of the reduced Newton
step is explained in :mod:`.ik`.  Compiled with ``nogil``: the ROS node's other
services keep answering while a cross-section runs.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.jit import kernel
from ..model.cable import closure_scalar, lowest_point_scalar


@kernel(refcounts=False)
def lu6(a, piv):
    """In-place LU with partial pivoting of a 6x6 matrix; returns the sign of det
    (0.0 when a pivot vanishes)."""
    sign = 1.0
    for k in range(6):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, 6):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        if not big > 0.0 or not math.isfinite(big):
            return 0.0
        piv[k] = p
        if p != k:
            sign = -sign
            for j in range(6):
                t = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = t
        for i in range(k + 1, 6):
            f = a[i, k] / a[k, k]
            a[i, k] = f
            for j in range(k + 1, 6):
                a[i, j] -= f * a[k, j]
        if a[k, k] < 0.0:
            sign = -sign
    return sign


@kernel(refcounts=False)
def lu_solve6(a, piv, b):
    """Solve in place with the factors of :func:`lu6`."""
    for k in range(6):
        p = piv[k]
        if p != k:
            t = b[k]
            b[k] = b[p]
            b[p] = t
    for i in range(6):
        for j in range(i):
            b[i] -= a[i, j] * b[j]
    for i in range(5, -1, -1):
        for j in range(i + 1, 6):
            b[i] -= a[i, j] * b[j]
        b[i] /= a[i, i]


@kernel(refcounts=False)
def evaluate(fx, fz, l0, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, cl, eq):
    """Closure values and derivatives into ``cl`` (7, n), wrench residual into
    ``eq`` (6,); returns the largest scaled residual (nan if not finite)."""
    worst = 0.0
    n = fx.shape[0]
    for i in range(n):
        r = closure_scalar(fx[i], fz[i], l0[i], w[i], ea[i])
        for j in range(7):
            cl[j, i] = r[j]
        e = max(abs(r[0] - x_b[i]), abs(r[1] - z_b[i])) / l_s
        if not e <= worst:
            worst = e  # also catches nan
    for k in range(6):
        s = 0.0
        for i in range(n):
            s += m_fx[k, i] * fx[i] + m_fz[k, i] * fz[i]
        eq[k] = s
    eq[2] -= weight
    for k in range(6):
        e = abs(eq[k]) / (f_s if k < 3 else m_s)
        if not e <= worst:
            worst = e
    if not math.isfinite(worst):
        return math.nan
    return worst


@kernel(refcounts=False)
def log_trial(fx, fz, l0, s_fx, s_fz, s_l, lam, max_log, t_fx, t_fz, t_l):
    """The trial point of ``lam`` times a Newton step taken in (log fx, fz,
    log L0): the step in log fx is s_fx / fx (the linear solve is that of J
    with its fx and L0 columns scaled by fx and L0), clipped to ``max_log``."""
    for i in range(fx.shape[0]):
        t_fx[i] = fx[i] * math.exp(min(max(lam * s_fx[i] / fx[i], -max_log), max_log))
        t_l[i] = l0[i] * math.exp(min(max(lam * s_l[i] / l0[i], -max_log), max_log))
        t_fz[i] = fz[i] + lam * s_fz[i]


@kernel(refcounts=False)
def take_trial(fx, fz, l0, t_fx, t_fz, t_l, cl, t_cl, eq, t_eq):
    """The trial point (and its closures and wrench residual) becomes the iterate."""
    for i in range(fx.shape[0]):
        fx[i], fz[i], l0[i] = t_fx[i], t_fz[i], t_l[i]
        for j in range(7):
            cl[j, i] = t_cl[j, i]
    for k in range(6):
        eq[k] = t_eq[k]


@kernel(refcounts=False)
def gave_up(r, it, max_it, stall_after, previous):
    """Newton stops without converging: a residual that is not finite, the
    iteration budget spent, or (from ``stall_after`` on, when >= 0) a residual
    that did not halve in the last iteration."""
    return not math.isfinite(r) or it >= max_it or (stall_after >= 0 and it >= stall_after and r > 0.5 * previous)


@kernel(refcounts=False)
def null_vectors(cl, n_fx, n_fz, n_l):
    """n_i = grad x_i  x  grad z_i for the n cables."""
    for i in range(n_fx.shape[0]):
        a1, b, a3, c2, c3 = cl[2, i], cl[3, i], cl[4, i], cl[5, i], cl[6, i]
        n_fx[i] = b * c3 - a3 * c2
        n_fz[i] = a3 * b - a1 * c3
        n_l[i] = a1 * c2 - b * b


@kernel(refcounts=False)
def closure_corrections(cl, x_b, z_b, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
    """The least-norm closure correction p_i of every cable into ``s_*`` (where
    the step is built), with the null vectors ``n_*`` already computed; False
    when a closure block has lost its rank."""
    for i in range(n_fx.shape[0]):
        a1, b, a3, c2, c3 = cl[2, i], cl[3, i], cl[4, i], cl[5, i], cl[6, i]
        r_x = cl[0, i] - x_b[i]
        r_z = cl[1, i] - z_b[i]
        g11 = a1 * a1 + b * b + a3 * a3
        g12 = a1 * b + b * c2 + a3 * c3
        g22 = b * b + c2 * c2 + c3 * c3
        det = n_fx[i] * n_fx[i] + n_fz[i] * n_fz[i] + n_l[i] * n_l[i]  # = g11 g22 - g12^2
        if not det > 0.0:
            return False
        lam1 = (g22 * r_x - g12 * r_z) / det
        lam2 = (g11 * r_z - g12 * r_x) / det
        # Least-norm closure correction p_i (kept in s_* until t is known).
        s_fx[i] = -(lam1 * a1 + lam2 * b)
        s_fz[i] = -(lam1 * b + lam2 * c2)
        s_l[i] = -(lam1 * a3 + lam2 * c3)
    return True


@kernel(refcounts=False)
def _step(cl, eq, x_b, z_b, m_fx, m_fz, k, rhs, piv, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
    """Exact Newton step through the reduced 6x6 system; False if it is singular."""
    null_vectors(cl, n_fx, n_fz, n_l)
    if not closure_corrections(cl, x_b, z_b, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
        return False
    for r in range(6):
        acc = -eq[r]
        for i in range(6):
            k[r, i] = m_fx[r, i] * n_fx[i] + m_fz[r, i] * n_fz[i]
            acc -= m_fx[r, i] * s_fx[i] + m_fz[r, i] * s_fz[i]
        rhs[r] = acc
    if lu6(k, piv) == 0.0:
        return False
    lu_solve6(k, piv, rhs)
    for i in range(6):
        s_fx[i] += rhs[i] * n_fx[i]
        s_fz[i] += rhs[i] * n_fz[i]
        s_l[i] += rhs[i] * n_l[i]
        if not (math.isfinite(s_fx[i]) and math.isfinite(s_fz[i]) and math.isfinite(s_l[i])):
            return False
    return True


@kernel(refcounts=False)
def scaled_reduced(cl, m_fx, m_fz, f_s, m_s, l_s, k, n_fx, n_fz, n_l):
    """The scaled reduced matrix K (6, n) into ``k``: rows in force and moment
    scales, null vectors of unit size in (fx/force, fz/force, L0/length); returns
    |K|_F^2, nan where a null vector vanishes."""
    null_vectors(cl, n_fx, n_fz, n_l)
    frob = 0.0
    for i in range(n_fx.shape[0]):
        norm = math.sqrt((n_fx[i] ** 2 + n_fz[i] ** 2) / f_s**2 + (n_l[i] / l_s) ** 2)
        if not norm > 0.0:
            return math.nan
        for r in range(6):
            v = (m_fx[r, i] * n_fx[i] + m_fz[r, i] * n_fz[i]) / norm / (f_s if r < 3 else m_s)
            k[r, i] = v
            frob += v * v
    return frob


@kernel(refcounts=False)
def reduced_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, piv, n_fx, n_fz, n_l, col):
    """(Frobenius condition number, sign of det) of the scaled reduced Jacobian."""
    frob = scaled_reduced(cl, m_fx, m_fz, f_s, m_s, l_s, k, n_fx, n_fz, n_l)
    if math.isnan(frob):
        return math.inf, 0.0
    return frobenius_condition(k, frob, piv, col)


@kernel(refcounts=False)
def frobenius_condition(k, frob, piv, col):
    """(|K|_F |K^-1|_F, sign of det) of a 6x6 matrix ``k`` with |K|_F^2 = ``frob``
    (``k`` is factored in place)."""
    sign = lu6(k, piv)
    if sign == 0.0:
        return math.inf, 0.0
    inv = 0.0
    for j in range(6):
        for r in range(6):
            col[r] = 1.0 if r == j else 0.0
        lu_solve6(k, piv, col)
        for r in range(6):
            inv += col[r] * col[r]
    cond = math.sqrt(frob * inv)
    if not math.isfinite(cond):
        return math.inf, sign
    return cond, sign


#: The escape bound (docs/method.md, section 4).  A branch of solutions followed
#: by continuation ends either at a fold or by escaping: a cable's rest length
#: grows without bound while its horizontal force fx falls to zero (the cable
#: hangs ever deeper).  A solution with a rest length above ``rest_ratio`` times
#: the cable's chord |A_i B_i|, or an fx below ``fx_fraction`` times the
#: platform weight, counts as escaped: the workspace kernels treat it as no
#: solution (label ``no_solution``); solve_ik still returns it, flagged.  The
#: values are the robot's (robot.ESCAPE_REST_RATIO, ESCAPE_FX_FRACTION by default;
#: a robot file's escape_bound, a request's); inf and 0 switch a criterion off.


@kernel(refcounts=False)
def escape_margin(y, x_b, z_b, weight, rest_ratio, fx_fraction):
    """Margin of the escape bound at one pose, ``y`` (6, 3): the largest over the
    cables of log(L0 / (rest_ratio chord)) and log(fx_fraction weight / fx);
    positive exactly when the solution has escaped (-inf with no bound)."""
    margin = -math.inf
    for i in range(x_b.shape[0]):  # (a crane's y has its orientation row below the cables)
        if rest_ratio < math.inf:
            margin = max(margin, math.log(y[i, 2] / (rest_ratio * math.hypot(x_b[i], z_b[i]))))
        if fx_fraction > 0.0:
            margin = max(margin, math.log(fx_fraction * weight / y[i, 0]))
    return margin


@kernel(refcounts=False)
def lu(a, piv):
    """In-place LU with partial pivoting of an m x m matrix; returns the sign of
    det (0.0 when a pivot vanishes): :func:`lu6` for any size (the FK's
    2n + 6).  lu6 stays for the six-cable Newton, whose results and speed the
    n-cable change leaves as they were."""
    m = a.shape[0]
    sign = 1.0
    for k in range(m):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, m):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        if not big > 0.0 or not math.isfinite(big):
            return 0.0
        piv[k] = p
        if p != k:
            sign = -sign
            for j in range(m):
                t = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = t
        for i in range(k + 1, m):
            f = a[i, k] / a[k, k]
            a[i, k] = f
            for j in range(k + 1, m):
                a[i, j] -= f * a[k, j]
        if a[k, k] < 0.0:
            sign = -sign
    return sign


@kernel(refcounts=False)
def lu_solve(a, piv, b):
    """Solve in place with the factors of :func:`lu`."""
    m = a.shape[0]
    for k in range(m):
        p = piv[k]
        if p != k:
            t = b[k]
            b[k] = b[p]
            b[p] = t
    for i in range(m):
        for j in range(i):
            b[i] -= a[i, j] * b[j]
    for i in range(m - 1, -1, -1):
        for j in range(i + 1, m):
            b[i] -= a[i, j] * b[j]
        b[i] /= a[i, i]


# --------------------------------------------------------------------------------
# The tension distribution of a redundant robot, n > 6 cables (docs/method.md,
# section 11).  The solutions of a pose form an (n - 6)-dimensional family; the
# one reported maximises the soft minimum Phi of the cables' normalised tension
# margins over it (and, in the ground's pass, of their ground margins too), and
# decides "in": Phi <= M <= Phi + log(J) / kappa, with M their true minimum and
# J their number (3n, or 4n in the ground's pass).

#: Sharpness of the soft minimum at the start (the smallest: each robot's is
#: ik.distribution_sharpness, from 200 to KAPPA_MAX / KAPPA_GROWTH), its growth
#: when the pose is not decided yet, and its largest value (the band left:
#: log(3n) / KAPPA_MAX of the largest tension, 2.8e-4 for 12 cables).
KAPPA_START = 200.0
KAPPA_GROWTH = 4.0
KAPPA_MAX = 12800.0
#: The Hessian of Phi along the family is the soft minimum's covariance, which
#: vanishes where one margin dominates; this fraction of each cable's own
#: curvature is added so that every step is a bounded ascent.
REGULARISATION = 1e-3
#: Stationary when the step along the family is below this, in units of the
#: force scale (the platform weight) per cable.
FAMILY_TOLERANCE = 1e-7
#: Iterations of the optimisation allowed beyond the equations' budget, for each
#: sharpening of the soft minimum.
DISTRIBUTION_ITERATIONS = 12
#: The ground's pass's budget (its equations' part; DISTRIBUTION_ITERATIONS
#: more), or the caller's when that is larger (a section's border poses
#: lifted: border._Propagation.lift).  The pass starts from the tension optimum, on the equations, and
#: stops at its first member within every margin: after 6 iterations (median)
#: at the poses CoGiRo-size-8's 2 cm section lifts, 15 for 90 % of them.
#: Where no member is in, it creeps on to the budget (90 iterations at 200:
#: docs/method.md, section 11).  (At KAPPA_MAX rather than the robot's own
#: sharpness, Newton failed at frame-8-fully-constrained's poses.)
GROUND_ITERATIONS = 24
#: The ground's pass gives up where its smallest margin M rose at every ascent
#: over its last GROUND_WINDOW iterations (or more: from one checkpoint to the
#: next), by steps that did not grow, and at that rate would still be
#: negative GROUND_HORIZON iterations on (or at the end of its budget): no
#: member within every margin is in reach.  Most poses where no member is in
#: are decided so in 8 to 16 iterations instead of creeping to stationarity or
#: to the budget (up to 200 at a section's border poses).  A pass whose M
#: oscillates, or rises faster and faster, goes on: some get in after 30
#: iterations of it (docs/method.md, section 11, the measurements).
GROUND_WINDOW, GROUND_HORIZON = 8, 48
#: Once the equations hold, a step that raises Phi may leave a residual up to
#: this many times the tolerance, which the next steps remove (a step along the
#: family is exact to first order only).
RESTORE = 1e6
#: Step halvings of the distribution's Newton.
BACKTRACKS_DISTRIBUTION = 8
#: A margin this many 1/kappa above the smallest has the weight exp(-60) =
#: 9e-27 in the soft minimum: taken as 0 (its exponential is not computed).
NEGLIGIBLE = 60.0
#: A converged solution whose residual is above POLISH times the tolerance
#: gets up to POLISH_STEPS restoration steps more.
POLISH = 1e-3
POLISH_STEPS = 2
#: The curved ascent (where the family of a slack cable bends too much for a
#: straight step): closure steps per cable, and their tolerance relative to
#: the chord.
CURVED_ITERATIONS = 8
CURVED_TOLERANCE = 1e-13
#: An ascent step along the family shorter than this (force scale units) is
#: not retried along the curve.
CURVED_MIN = 1e-5
#: Restoration steps an ascent's trial gets before it is judged, when it
#: leaves the equations by more than RESTORE times the tolerance.
PROJECT_STEPS = 3
#: Once the equations hold, an ascent whose full step is not accepted and
#: changes Phi by less than this (a fraction of the largest tension, as the
#: margins) is not halved: its shorter steps change Phi by less still, below
#: what the restoration of the residual within the step moves it (Phi is
#: stationary to that precision).
PHI_TOLERANCE = 1e-9
#: Slots of the distribution's parameters (``ws[20][6]``): the floor of fx,
#: the starting kappa, then the n cables' largest tensions [N], then their
#: winches' heights above the ground [m] when the request has the ground
#: condition (nan otherwise: no ground margin, :func:`ground_margin`), and last
#: 1.0 where the ground's pass runs alone from the seed (:func:`seed_only_into`),
#: 0.0 where it starts from the tension optimum.
P_FX_FLOOR, P_KAPPA, P_MAX_TENSION = 0, 1, 2
#: Rows per cable of the margins: three tension margins, then the ground's.
MARGIN_ROWS = 4


@kernel(refcounts=False)
def closure_at_fx(fx, fz, l0, w, ea, x_b, z_b):
    """(fz, L0) of the cable whose horizontal force is ``fx`` [N] and whose
    closure reaches (x_b, z_b) [m]: Newton on the two closure equations in
    (fz, L0) from (``fz``, ``l0``), CURVED_ITERATIONS steps at most; nan when
    it does not close to the tolerance (relative to the chord)."""
    chord = math.hypot(x_b, z_b)
    for _ in range(CURVED_ITERATIONS):
        x, z, _, x_fz, x_l, z_fz, z_l = closure_scalar(fx, fz, l0, w, ea)
        r_x, r_z = x - x_b, z - z_b
        if not math.isfinite(r_x + r_z):
            return math.nan, math.nan
        if max(abs(r_x), abs(r_z)) <= CURVED_TOLERANCE * chord:
            return fz, l0
        det = x_fz * z_l - x_l * z_fz
        if not abs(det) > 0.0:
            return math.nan, math.nan
        d_fz = -(z_l * r_x - x_l * r_z) / det
        d_l = -(x_fz * r_z - z_fz * r_x) / det
        fz += d_fz
        l0 = max(l0 + d_l, 0.5 * l0)
    return math.nan, math.nan


@kernel(refcounts=False)
def curved_trial(fx, fz, l0, s_fx, s_fz, s_l, lam, max_log, w, ea, x_b, z_b, t_fx, t_fz, t_l):
    """The step ``lam`` s taken along each cable's curve into t_*: fx in its
    logarithm, then (fz, L0) from :func:`closure_at_fx`, started from the
    step's own (fz, L0 in its logarithm); False when a closure fails."""
    closed = True
    for i in range(fx.shape[0]):
        t_fx[i] = fx[i] * math.exp(min(max(lam * s_fx[i] / fx[i], -max_log), max_log))
        start = l0[i] * math.exp(min(max(lam * s_l[i] / l0[i], -max_log), max_log))
        t_fz[i], t_l[i] = closure_at_fx(t_fx[i], fz[i] + lam * s_fz[i], start, w[i], ea[i], x_b[i], z_b[i])
        closed = closed and math.isfinite(t_fz[i])
    return closed


@kernel(refcounts=False)
def cable_margins(fx, fz, l0, w, t_max, f_lo, g, row):
    """The three normalised tension margins of one cable, positive inside: its
    smallest tension (fx where the cable's lowest point lies between its ends,
    else the smaller end tension) above the floor, the tensions at the platform
    and at the winch below t_max, each divided by t_max (in the rigid limit all
    three are the LP's tau bounds), t_max the cable's own limit; their gradients
    in (fx, fz, L0) into rows row..row+2 of ``g`` (3n, 3)."""
    va = fz - w * l0
    tb = math.hypot(fx, fz)
    ta = math.hypot(fx, va)
    g[row + 1, 0], g[row + 1, 1], g[row + 1, 2] = -fx / (tb * t_max), -fz / (tb * t_max), 0.0
    g[row + 2, 0], g[row + 2, 1], g[row + 2, 2] = -fx / (ta * t_max), -va / (ta * t_max), w * va / (ta * t_max)
    if 0.0 <= fz <= w * l0:
        low = fx
        g[row, 0], g[row, 1], g[row, 2] = 1.0 / t_max, 0.0, 0.0
    elif tb <= ta:
        low = tb
        g[row, 0], g[row, 1], g[row, 2] = -g[row + 1, 0], -g[row + 1, 1], 0.0
    else:
        low = ta
        g[row, 0], g[row, 1], g[row, 2] = -g[row + 2, 0], -g[row + 2, 1], -g[row + 2, 2]
    return (low - f_lo) / t_max, (t_max - tb) / t_max, (t_max - ta) / t_max


@kernel(refcounts=False)
def ground_margin(fx, fz, l0, w, ea, z_b, height, g, row):
    """The normalised ground margin of one cable, positive inside: the altitude
    of its lowest point above the ground divided by that of its lower end,
    1 - sag / e with e = height + min(0, z_b) the lower end's height above the
    ground and sag the depth of the lowest point below that end (0 unless
    0 <= fz <= w L0); ``height`` its winch's height above the ground [m].  Its
    gradient in (fx, fz, L0) into row ``row`` of ``g``: that of z(s*) at fixed
    s* (dz/ds = 0 there), so the margin is continuously differentiable where
    the lowest point leaves the end.  inf with a zero gradient (no margin)
    where ``height`` is nan (no ground condition) or e <= 0 (an end on or
    below the ground: no solution of the family lifts it)."""
    g[row, 0], g[row, 1], g[row, 2] = 0.0, 0.0, 0.0
    end = min(0.0, z_b)
    e = height + end
    if not e > 0.0:
        return math.inf
    wl = w * l0
    if not 0.0 <= fz <= wl:
        return 1.0
    s = l0 - fz / w
    ta = math.hypot(fx, fz - wl)
    stretch = 1.0 / ea + 1.0 / ta
    g[row, 0] = w * s * s / (ta * (ta + fx)) / e
    g[row, 1] = s * stretch / e
    g[row, 2] = -w * s * stretch / e
    return 1.0 - (end - lowest_point_scalar(fx, fz, l0, w, ea, z_b)) / e


@kernel(refcounts=False)
def margins_into(fx, fz, l0, w, ea, z_b, params, ground, g, m):
    """The n cables' margins (MARGIN_ROWS per cable: three of tension, then the
    ground's, with ``ground`` only) into ``m`` and their gradients into ``g``
    (4n, 3), under the distribution's ``params`` (each cable's limit [N], the
    floor of fx [N] and the winches' heights above the ground); returns their
    minimum."""
    n = fx.shape[0]
    f_lo = params[P_FX_FLOOR]
    low = math.inf
    for i in range(n):
        row = MARGIN_ROWS * i
        a, b, c = cable_margins(fx[i], fz[i], l0[i], w[i], params[P_MAX_TENSION + i], f_lo, g, row)
        d = ground_margin(fx[i], fz[i], l0[i], w[i], ea[i], z_b[i],
                          params[P_MAX_TENSION + n + i] if ground else math.nan, g, row + 3)
        m[row], m[row + 1], m[row + 2], m[row + 3] = a, b, c, d
        low = min(low, a, b, c, d)
    return low


@kernel(refcounts=False)
def has_ground(params, n):
    """Whether the distribution's parameters hold the ground (:func:`ground_into`)."""
    return not math.isnan(params[P_MAX_TENSION + n])


@kernel(refcounts=False)
def soft_min(fx, fz, l0, w, ea, z_b, params, ground, kappa, g, m):
    """(Phi, M) of the n cables' margins: the soft minimum
    -(1/kappa) log sum exp(-kappa m_j) and the true minimum; ``m`` (4n,) and
    ``g`` (4n, 3) receive the margins and their gradients (:func:`margins_into`)."""
    low = margins_into(fx, fz, l0, w, ea, z_b, params, ground, g, m)
    total = 0.0
    for j in range(m.shape[0]):
        e = kappa * (m[j] - low)
        if e < NEGLIGIBLE:
            total += math.exp(-e)
    return low - math.log(total) / kappa, low


@kernel(refcounts=False)
def _distribution_step(cl, eq, x_b, z_b, m_fx, m_fz, y_now, w, ea, f_s, m_s, l_s, kappa, ground, optimise, rd, n_v,
                       s_v):
    """One Newton step of max Phi subject to the 2n + 6 equations, in the reduced
    coordinates: s_i = p_i + t_i n_i (n_i scaled to unit size), with t the
    solution of the n + 6 KKT system [H A^T; A 0] [t; mu] = [-grad Phi; b] of
    the margins linearised after the closure corrections; without
    ``optimise``, the restoration step onto the equations (grad Phi taken as 0:
    the correction of least H-norm).  H is diagonal plus rank one (the soft
    minimum's covariance), so the system is solved through its 6 x 6 Schur
    complement A H^-1 A^T, with H^-1 by Sherman-Morrison.  Returns the largest
    |t_i| (the step along the family, force scale units), nan if singular."""
    fx, fz, l0 = y_now
    n_fx, n_fz, n_l = n_v
    s_fx, s_fz, s_l = s_v
    rows, z, piv, g, m, schur, params, _ = rd
    n = fx.shape[0]
    null_vectors(cl, n_fx, n_fz, n_l)
    if not closure_corrections(cl, x_b, z_b, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
        return math.nan
    for i in range(n):
        norm = math.sqrt((n_fx[i] ** 2 + n_fz[i] ** 2) / f_s**2 + (n_l[i] / l_s) ** 2)
        if not norm > 0.0:
            return math.nan
        n_fx[i] /= norm
        n_fz[i] /= norm
        n_l[i] /= norm
    margins_into(fx, fz, l0, w, ea, z_b, params, ground, g, m)
    # Linearised margins c_j + a_j t_i after the closure corrections; the soft
    # minimum's weights at t = 0 (a margin that is not there, inf, weighs 0).
    low = math.inf
    for j in range(MARGIN_ROWS * n):
        i = j // MARGIN_ROWS
        m[j] += g[j, 0] * s_fx[i] + g[j, 1] * s_fz[i] + g[j, 2] * s_l[i]
        low = min(low, m[j])
    total = 0.0
    for j in range(MARGIN_ROWS * n):
        e = kappa * (m[j] - low)
        m[j] = math.exp(-e) if e < NEGLIGIBLE else 0.0
        total += m[j]
    # Row i of rows (n, 9): A^T (6 columns: the wrench of the family direction of cable
    # i, scaled), then h_i (H's diagonal part), dPhi/dt_i and v_i = dPhi/dt_i / h_i.
    gv = 0.0
    for i in range(n):
        grad, curv, own = 0.0, 0.0, 0.0
        for j in range(MARGIN_ROWS * i, MARGIN_ROWS * i + MARGIN_ROWS):
            slope = (g[j, 0] * n_fx[i] + g[j, 1] * n_fz[i] + g[j, 2] * n_l[i])
            weight = m[j] / total
            grad += weight * slope
            curv += weight * slope * slope
            own += slope * slope / 3.0  # (a ground margin that is not there adds 0)
        h = -kappa * (curv + REGULARISATION * own)
        if not h < 0.0:
            return math.nan
        for r in range(6):
            rows[i, r] = (m_fx[r, i] * n_fx[i] + m_fz[r, i] * n_fz[i]) / (f_s if r < 3 else m_s)
        rows[i, 6], rows[i, 7], rows[i, 8] = h, grad, grad / h
        gv += grad * grad / h
    # H = diag(h) + kappa grad grad^T: H^-1 = diag(1/h) - beta v v^T.
    denominator = 1.0 + kappa * gv
    if not denominator > 0.0:
        return math.nan
    beta = kappa / denominator
    # The Schur complement S = A H^-1 A^T and its right-hand side
    # A H^-1 c - b, with c = -grad Phi (H^-1 c = -(1 - beta grad.v) v) or 0.
    shrink = 1.0 - beta * gv
    for r in range(6):
        acc = 0.0
        for i in range(n):
            acc += rows[i, r] * rows[i, 8]
        z[n + r] = acc  # (A v)_r
    for r in range(6):
        for c in range(r, 6):
            acc = 0.0
            for i in range(n):
                acc += rows[i, r] * rows[i, c] / rows[i, 6]
            schur[r, c] = acc - beta * z[n + r] * z[n + c]
            schur[c, r] = schur[r, c]
    for r in range(6):
        b = -eq[r]
        for i in range(n):
            b -= m_fx[r, i] * s_fx[i] + m_fz[r, i] * s_fz[i]
        b /= (f_s if r < 3 else m_s)
        z[r] = (-shrink * z[n + r] if optimise else 0.0) - b
    if lu6(schur, piv) == 0.0:
        return math.nan
    lu_solve6(schur, piv, z)
    # t = H^-1 (c - A^T mu).
    vx = 0.0
    for i in range(n):
        x = -rows[i, 7] if optimise else 0.0
        for r in range(6):
            x -= rows[i, r] * z[r]
        z[6 + i] = x
        vx += rows[i, 8] * x
    largest = 0.0
    for i in range(n):
        t = z[6 + i] / rows[i, 6] - beta * rows[i, 8] * vx
        s_fx[i] += t * n_fx[i]
        s_fz[i] += t * n_fz[i]
        s_l[i] += t * n_l[i]
        if not (math.isfinite(s_fx[i]) and math.isfinite(s_fz[i]) and math.isfinite(s_l[i])):
            return math.nan
        largest = max(largest, abs(t))
    return largest


@kernel(refcounts=False)
def gram_matrix(a, out):
    """out (6, 6) = a a^T of a wrench matrix a (6, n)."""
    for r in range(6):
        for c in range(6):
            acc = 0.0
            for i in range(a.shape[1]):
                acc += a[r, i] * a[c, i]
            out[r, c] = acc


@kernel(refcounts=False)
def distribution_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, rd, n_fx, n_fz, n_l, col):
    """(Frobenius condition number, 1.0) of the scaled reduced matrix K (6 x n) of
    a redundant robot: |K| |K^+| with |K^+|^2 = trace((K K^T)^-1); infinite where
    K has lost its rank (a singularity of the family)."""
    gram = rd[5]
    frob = scaled_reduced(cl, m_fx, m_fz, f_s, m_s, l_s, k, n_fx, n_fz, n_l)
    if math.isnan(frob):
        return math.inf, 0.0
    gram_matrix(k, gram)
    # trace((K K^T)^-1) = |L^-1|_F^2 with K K^T = L L^T (Cholesky, in place).
    for c in range(6):
        d = gram[c, c]
        for j in range(c):
            d -= gram[c, j] * gram[c, j]
        if not d > 0.0:
            return math.inf, 0.0
        d = math.sqrt(d)
        gram[c, c] = d
        for r in range(c + 1, 6):
            acc = gram[r, c]
            for j in range(c):
                acc -= gram[r, j] * gram[c, j]
            gram[r, c] = acc / d
    inv = 0.0
    for j in range(6):  # column j of L^-1, by forward substitution
        for r in range(6):
            if r < j:
                col[r] = 0.0
                continue
            acc = 1.0 if r == j else 0.0
            for q in range(j, r):
                acc -= gram[r, q] * col[q]
            col[r] = acc / gram[r, r]
            inv += col[r] * col[r]
    cond = math.sqrt(frob * inv)
    if not math.isfinite(cond):
        return math.inf, 1.0
    return cond, 1.0


@kernel(refcounts=False)
def condition_of(cl, m_fx, m_fz, f_s, m_s, l_s, ws):
    """(condition number, sign) of the scaled reduced matrix of any n > 5 with the
    closures' ``cl`` (7, n), from a :func:`workspace` of n: reduced_condition
    for six cables, distribution_condition for more."""
    n_fx, n_fz, n_l, k, col, piv, rd = ws[9], ws[10], ws[11], ws[16], ws[18], ws[19], ws[20]
    if n_fx.shape[0] == 6:
        return reduced_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, piv, n_fx, n_fz, n_l, col)
    return distribution_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, rd, n_fx, n_fz, n_l, col)


@kernel(refcounts=False)
def _project(t_fx, t_fz, t_l, t_cl, t_eq, r_t, u_v, u_cl, u_eq, x_b, z_b, m_fx, m_fz, weight, w, ea, target, max_log,
             f_s, m_s, l_s, kappa, ground, rd, n_v, s_v):
    """An ascent's trial (t_*, its closures and wrench residual, updated in
    place) brought back towards the equations until its residual is at most
    ``target``: up to PROJECT_STEPS restoration steps along the curve (fx in its
    logarithm, each cable's closure solved again), each kept when it lowers the
    residual; returns the trial's residual."""
    u_fx, u_fz, u_l = u_v[0], u_v[1], u_v[2]
    s_fx, s_fz, s_l = s_v
    for _ in range(PROJECT_STEPS):
        if r_t <= target:
            break
        if not math.isfinite(_distribution_step(t_cl, t_eq, x_b, z_b, m_fx, m_fz, (t_fx, t_fz, t_l), w, ea, f_s, m_s,
                                                l_s, kappa, ground, False, rd, n_v, s_v)):
            break
        if not curved_trial(t_fx, t_fz, t_l, s_fx, s_fz, s_l, 1.0, max_log, w, ea, x_b, z_b, u_fx, u_fz, u_l):
            break
        r_u = evaluate(u_fx, u_fz, u_l, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, u_cl, u_eq)
        if not r_u < r_t:
            break
        take_trial(t_fx, t_fz, t_l, u_fx, u_fz, u_l, t_cl, u_cl, t_eq, u_eq)
        r_t = r_u
    return r_t


@kernel(refcounts=False)
def _newton_distribution(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol, max_it, stall_after, max_log, f_s, m_s, l_s,
                         ws):
    """:func:`newton_pose` of a redundant robot: :func:`_distribution_pass` on
    the tension margins; then, with the ground condition (:func:`ground_into`),
    where that optimum meets every tension margin but leaves a cable's lowest
    point on or below the ground, a second pass from it with the ground
    margins too.  Its member is reported when it meets every margin (the pose
    is in, some solution of the family lifts the cable); otherwise the tension
    optimum is, and the ground condition calls the pose out as before.  With
    :func:`seed_only_into`, the ground's pass alone runs, from the seed, and
    its member is reported either way (converged where it solves the
    equations: its margins say in or out)."""
    rd = ws[20]
    g, m, params, spare = rd[3], rd[4], rd[6], rd[7]
    n = y.shape[0]
    fx, fz, l0 = ws[0], ws[1], ws[2]
    if has_ground(params, n) and params[params.shape[0] - 1] > 0.0:  # (seed_only_into)
        lifted, it, r, condition, sign = _distribution_pass(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol,
                                                            max(GROUND_ITERATIONS, max_it), stall_after, max_log,
                                                            f_s, m_s, l_s, ws, True)
        return lifted and r <= tol, it, r, condition, sign
    converged, it, r, condition, sign = _distribution_pass(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol, max_it,
                                                           stall_after, max_log, f_s, m_s, l_s, ws, False)
    if not (converged and has_ground(params, n)):
        return converged, it, r, condition, sign
    for i in range(n):
        fx[i], fz[i], l0[i] = y[i, 0], y[i, 1], y[i, 2]
    if not margins_into(fx, fz, l0, w, ea, z_b, params, False, g, m) > 0.0:
        return converged, it, r, condition, sign  # (a tension margin fails: the ground changes nothing)
    if margins_into(fx, fz, l0, w, ea, z_b, params, True, g, m) > 0.0:
        return converged, it, r, condition, sign  # (every cable above the ground already)
    optimum = spare[17:20]
    for i in range(n):
        optimum[0, i], optimum[1, i], optimum[2, i] = y[i, 0], y[i, 1], y[i, 2]
    lifted, more, r_g, condition_g, sign_g = _distribution_pass(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol,
                                                                max(GROUND_ITERATIONS, max_it), stall_after, max_log,
                                                                f_s, m_s, l_s, ws, True)
    for i in range(n):
        fx[i], fz[i], l0[i] = y[i, 0], y[i, 1], y[i, 2]
    if lifted and r_g <= tol and margins_into(fx, fz, l0, w, ea, z_b, params, True, g, m) > 0.0:
        return lifted, it + more, r_g, condition_g, sign_g
    for i in range(n):
        y[i, 0], y[i, 1], y[i, 2] = optimum[0, i], optimum[1, i], optimum[2, i]
    return converged, it + more, r, condition, sign


@kernel(refcounts=False)
def _distribution_pass(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol, max_it, stall_after, max_log, f_s, m_s, l_s, ws,
                       ground):
    """Newton on the equations and on max Phi of the tension margins (with
    ``ground``, of the ground margins too), :func:`_distribution_step`:
    restoration steps onto the equations
    while the residual is above the tolerance, accepted when they lower it;
    once the equations hold, ascent steps of Phi, accepted when they raise it
    and keep the residual within RESTORE times the tolerance (both halved up to
    BACKTRACKS_DISTRIBUTION times).  At a stationary point the pose is decided
    when M > 0 (the solution meets the margins) or Phi + log(J) / kappa <= 0
    (no solution of the family does); otherwise kappa grows and Newton goes on."""
    fx, fz, l0, t_fx, t_fz, t_l, s_fx, s_fz, s_l, n_fx, n_fz, n_l, cl, t_cl, eq, t_eq, k, rhs, col, piv, rd, _, _ = ws
    g, m, params, spare = rd[3], rd[4], rd[6], rd[7]
    # spare's rows: the last solution of the equations, an ascent's step, the
    # projection's trial, its closures and (row 16, n > 6) its wrench residual
    kept, d_v, u_v, u_cl, u_eq = spare[0:3], spare[3:6], spare[6:9], spare[9:16], spare[16, :6]
    have_kept = False  # kept: the last iterate that solved the equations
    n = y.shape[0]
    kappa = params[P_KAPPA]
    band = math.log(MARGIN_ROWS * n if ground else 3 * n)
    for i in range(n):
        fx[i], fz[i], l0[i] = y[i, 0], y[i, 1], y[i, 2]
    r = evaluate(fx, fz, l0, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, cl, eq)
    phi, _ = soft_min(fx, fz, l0, w, ea, z_b, params, ground, kappa, g, m)
    previous = math.inf
    it = 0
    budget = max_it + DISTRIBUTION_ITERATIONS
    converged = False
    flat = False  # a full ascent step, not accepted, changed Phi by less than PHI_TOLERANCE
    # The ground's pass's last checkpoint of M (GROUND_WINDOW), the M of its
    # last ascent, whether M rose at every ascent since the checkpoint, and
    # the first rise since it (nan before one).
    mark_it, mark_low, last_low, rising, first_rise = -1, -math.inf, -math.inf, True, math.nan
    while math.isfinite(r) and it < budget:
        if r > tol and stall_after >= 0 and it >= stall_after and r > 0.5 * previous:
            break
        if r > tol and it >= max_it:
            break
        family = _distribution_step(cl, eq, x_b, z_b, m_fx, m_fz, (fx, fz, l0), w, ea, f_s, m_s, l_s, kappa,
                                    ground, r <= tol, rd, (n_fx, n_fz, n_l), (s_fx, s_fz, s_l))
        if not math.isfinite(family):
            break
        if r <= tol:
            have_kept = True
            for i in range(n):
                kept[0, i], kept[1, i], kept[2, i] = fx[i], fz[i], l0[i]
        if r <= tol and family <= FAMILY_TOLERANCE:
            phi, low = soft_min(fx, fz, l0, w, ea, z_b, params, ground, kappa, g, m)
            if low > 0.0 or phi + band / kappa <= 0.0 or kappa >= KAPPA_MAX or ground:
                converged = True
                break
            kappa *= KAPPA_GROWTH
            budget += DISTRIBUTION_ITERATIONS
            phi, _ = soft_min(fx, fz, l0, w, ea, z_b, params, ground, kappa, g, m)
            continue
        r_t, phi_t, low_t = math.nan, math.nan, -math.inf
        accepted = False
        # A restoration steps in (log fx, fz, log L0), as for six cables; an
        # ascent straight (the equilibrium is linear in the forces).  Where the
        # family curves too much for that (a slack cable, whose rest length
        # changes by metres for a newton of fx: its straight steps miss the
        # equations), the step is taken along the curve: fx in its logarithm,
        # each cable's closure solved again for (fz, L0) at that fx.  Order:
        # restorations, and ascents longer than CURVED_MIN, try the curve first
        # and straight steps when it fails; shorter ascents step straight only.
        # (The step is kept in d: an ascent's projection computes restoration
        # steps into s.)
        d_fx, d_fz, d_l = d_v[0], d_v[1], d_v[2]
        for i in range(n):
            d_fx[i], d_fz[i], d_l[i] = s_fx[i], s_fz[i], s_l[i]
        for attempt in range(2 if (r > tol or family > CURVED_MIN) else 1):
            curved = attempt == 0 and (r > tol or family > CURVED_MIN)
            lam = 1.0
            for b in range(BACKTRACKS_DISTRIBUTION + 1):
                closed = True
                if curved:
                    closed = curved_trial(fx, fz, l0, d_fx, d_fz, d_l, lam, max_log, w, ea, x_b, z_b, t_fx, t_fz, t_l)
                elif r > tol:
                    log_trial(fx, fz, l0, d_fx, d_fz, d_l, lam, max_log, t_fx, t_fz, t_l)
                else:
                    for i in range(n):
                        t_fx[i] = max(fx[i] + lam * d_fx[i], 0.5 * fx[i])
                        t_l[i] = max(l0[i] + lam * d_l[i], 0.5 * l0[i])
                        t_fz[i] = fz[i] + lam * d_fz[i]
                if closed:
                    r_t = evaluate(t_fx, t_fz, t_l, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, t_cl, t_eq)
                    if r > tol:
                        accepted = r_t < r or r_t <= tol
                    else:  # (Phi is compared in the ascent only; a restoration leaves it to the next one)
                        if r_t > RESTORE * tol:  # a long ascent: judged once projected back (_project)
                            r_t = _project(t_fx, t_fz, t_l, t_cl, t_eq, r_t, u_v, u_cl, u_eq, x_b, z_b, m_fx, m_fz,
                                           weight, w, ea, RESTORE * tol, max_log, f_s, m_s, l_s, kappa, ground,
                                           rd, (n_fx, n_fz, n_l), (s_fx, s_fz, s_l))
                        phi_t, low_t = soft_min(t_fx, t_fz, t_l, w, ea, z_b, params, ground, kappa, g, m)
                        accepted = r_t <= RESTORE * tol and phi_t >= phi
                        flat = not accepted and lam == 1.0 and abs(phi_t - phi) <= PHI_TOLERANCE
                    if accepted or flat or (r <= tol and family <= CURVED_MIN):
                        break  # (a step this short that does not raise Phi: stationary to that precision)
                lam *= 0.5
            if accepted or flat:
                break
        if not accepted:
            if r <= tol:  # no ascent left at this precision: stationary
                phi, low = soft_min(fx, fz, l0, w, ea, z_b, params, ground, kappa, g, m)
                converged = True
                break
            if stall_after >= 0:
                break
        take_trial(fx, fz, l0, t_fx, t_fz, t_l, cl, t_cl, eq, t_eq)
        previous = r if r > tol else math.inf  # stalls are those of the restoration steps
        if r > tol and r_t <= tol:  # the equations hold: the ascent compares with this Phi
            phi_t, _ = soft_min(fx, fz, l0, w, ea, z_b, params, ground, kappa, g, m)
        r, phi = r_t, phi_t
        it += 1
        if ground and low_t > 0.0 and r <= tol:  # the ground pass asks for a member within every margin
            converged = True
            break
        if ground and math.isfinite(low_t):  # (an ascent was taken: M at its trial)
            rise = low_t - last_low
            rising = rising and rise >= 0.0
            if math.isnan(first_rise):
                first_rise = rise
            last_low = low_t
            if mark_it < 0:
                mark_it, mark_low, rising, first_rise = it, low_t, True, math.nan
            elif it - mark_it >= GROUND_WINDOW:
                rate = (low_t - mark_low) / (it - mark_it)
                if (rising and rise <= first_rise and low_t <= 0.0
                        and low_t + rate * min(GROUND_HORIZON, budget - it) < 0.0):
                    break  # (no member within every margin in reach at this rate: out)
                mark_it, mark_low, rising, first_rise = it, low_t, True, math.nan
    if not converged and r <= tol:
        converged = True  # the equations hold; the distribution is not the optimum
    elif not converged and have_kept:
        # Sharpening the soft minimum lost the equations (within the band where
        # the pose is not decided yet): the last solution of the equations is
        # reported, its margins decide.
        converged = True
        for i in range(n):
            fx[i], fz[i], l0[i] = kept[0, i], kept[1, i], kept[2, i]
        r = evaluate(fx, fz, l0, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, cl, eq)
    # The solution reported is polished onto the equations: a pose decided on
    # an iterate that only just met the tolerance (its last ascent's residual
    # restored once) gets up to POLISH_STEPS restoration steps more, each kept
    # when it lowers the residual.
    for _ in range(POLISH_STEPS if converged else 0):
        if r <= POLISH * tol:
            break
        if not math.isfinite(_distribution_step(cl, eq, x_b, z_b, m_fx, m_fz, (fx, fz, l0), w, ea, f_s, m_s, l_s,
                                                kappa, ground, False, rd, (n_fx, n_fz, n_l), (s_fx, s_fz, s_l))):
            break
        log_trial(fx, fz, l0, s_fx, s_fz, s_l, 1.0, max_log, t_fx, t_fz, t_l)
        r_t = evaluate(t_fx, t_fz, t_l, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, t_cl, t_eq)
        if not r_t < r:
            break
        take_trial(fx, fz, l0, t_fx, t_fz, t_l, cl, t_cl, eq, t_eq)
        r = r_t
    condition, sign = math.inf, 0.0
    if converged:
        condition, sign = distribution_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, rd, n_fx, n_fz, n_l, col)
    for i in range(n):
        y[i, 0], y[i, 1], y[i, 2] = fx[i], fz[i], l0[i]
    return converged, it, r, condition, sign


#: Index in :func:`workspace` of the stability margin's scratch matrix.
STIFFNESS = 22


@kernel
def workspace(n, max_tension, fx_floor, kappa):
    """Scratch arrays of :func:`newton_pose` for ``n`` cables, allocated once per
    batch; item 20 holds the tension distribution's (n > 6): its rows per cable
    and vector of the KKT system's Schur solve, pivots, margins, the 6 x 6
    Schur complement, parameters (the floor of fx [N], the soft minimum's
    starting kappa, each cable's largest tension [N], ``max_tension`` (n,), and
    no ground margin: :func:`ground_into` adds it)
    and rows for the last solution of the equations, an ascent's step,
    the projection's trial, its closures and wrench residual, and the tension
    optimum while the ground's pass runs (:func:`_newton_distribution`);
    item 21 a crane's; item 22 (STIFFNESS) the stability margin's 6 x 6 matrix
    (conditions.violated_bits, at a solved pose)."""
    params = np.empty(P_MAX_TENSION + 2 * n + 1)
    params[P_FX_FLOOR], params[P_KAPPA], params[P_MAX_TENSION + 2 * n] = fx_floor, kappa, 0.0
    for i in range(n):
        params[P_MAX_TENSION + i] = max_tension[i]
        params[P_MAX_TENSION + n + i] = math.nan
    size = n + 6
    rows = MARGIN_ROWS * n
    distribution = (np.empty((n, 9)), np.empty(size), np.empty(size, dtype=np.int64), np.empty((rows, 3)),
                    np.empty(rows), np.empty((6, 6)), params, np.empty((20, max(n, 6))))
    # A crane's (crane_kernel.newton_crane): the rotation, a trial and the
    # current orientation, the geometry's angle derivatives (dx_b, dz_b (3, n),
    # of the cables' wrench (3, 6)), the closure-compatible directions q
    # (3, 3, n), the levers, a scratch geometry and the reduced 6x6 matrix.
    crane = (np.empty((3, 3)), np.empty(3), np.empty(3), np.empty((3, n)), np.empty((3, n)), np.empty((3, 6)),
             np.empty((3, 3, n)), np.empty((n, 3)), (np.empty(n), np.empty(n), np.empty((6, n)), np.empty((6, n))),
             np.empty((6, 6)))
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
            np.empty((7, n)), np.empty((7, n)), np.empty(6), np.empty(6),
            np.empty((6, n)), np.empty(6), np.empty(6), np.empty(6, dtype=np.int64), distribution, crane,
            np.empty((6, 6)))


@kernel(refcounts=False)
def ground_into(ws, winches, ground_altitude):
    """A :func:`workspace` whose tension distribution (n > 6) also keeps each
    cable's lowest point above ``ground_altitude`` [m] (the ground condition):
    its winches' heights above it into the parameters."""
    params = ws[20][6]
    n = winches.shape[0]
    for i in range(n):
        params[P_MAX_TENSION + n + i] = winches[i, 2] - ground_altitude


@kernel(refcounts=False)
def seed_only_into(ws):
    """A :func:`ground_into` workspace whose Newton takes its seed for a member
    of the family near one that meets every margin (a lifted neighbour's:
    polygons.locate, border._Propagation.lift) and runs the ground's pass alone
    from it (:func:`_newton_distribution`)."""
    params = ws[20][6]
    params[params.shape[0] - 1] = 1.0


@kernel(refcounts=False)
def newton_pose(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol, max_it, stall_after, backtracks, max_log,
                f_s, m_s, l_s, ws):
    """Newton on one pose; ``y`` (6, 3) is updated in place, ``ws`` from :func:`workspace`.

    Returns (converged, iterations, residual, condition, sign of det) with the
    condition number and sign of the scaled reduced Jacobian at converged poses
    (inf and 0 otherwise).  ``stall_after`` < 0 disables stall detection.
    """
    if y.shape[0] != 6:
        return _newton_distribution(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol, max_it, stall_after, max_log, f_s,
                                    m_s, l_s, ws)
    fx, fz, l0, t_fx, t_fz, t_l, s_fx, s_fz, s_l, n_fx, n_fz, n_l, cl, t_cl, eq, t_eq, k, rhs, col, piv, _, _, _ = ws
    for i in range(6):
        fx[i], fz[i], l0[i] = y[i, 0], y[i, 1], y[i, 2]
    r = evaluate(fx, fz, l0, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, cl, eq)
    previous = math.inf
    it = 0
    converged = False
    condition, sign = math.inf, 0.0
    while True:
        if r <= tol:
            converged = True
            condition, sign = reduced_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, piv, n_fx, n_fz, n_l, col)
            break
        if gave_up(r, it, max_it, stall_after, previous):
            break
        if not _step(cl, eq, x_b, z_b, m_fx, m_fz, k, rhs, piv, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
            break
        lam = 1.0
        r_t = math.nan
        for b in range(backtracks + 1):
            log_trial(fx, fz, l0, s_fx, s_fz, s_l, lam, max_log, t_fx, t_fz, t_l)
            r_t = evaluate(t_fx, t_fz, t_l, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, t_cl, t_eq)
            if r_t < r or r_t <= tol:
                break
            lam *= 0.5
        take_trial(fx, fz, l0, t_fx, t_fz, t_l, cl, t_cl, eq, t_eq)
        previous = r
        r = r_t
        it += 1
    for i in range(6):
        y[i, 0], y[i, 1], y[i, 2] = fx[i], fz[i], l0[i]
    return converged, it, r, condition, sign


@kernel
def newton_batch(
    x_b, z_b, m_fx, m_fz, weight, y, active, w, ea, tol, max_it, stall_after, backtracks,
    max_log, f_s, m_s, l_s, max_tension, fx_floor, kappa, converged, iterations, residual, condition, sign,
):
    """:func:`newton_pose` on each active pose of the batch; ``y`` (poses, n, 3)
    is updated in place; outputs (poses,) as newton_pose returns them;
    ``max_tension`` (n,), ``fx_floor`` [N] and ``kappa`` those of a redundant
    robot's distribution."""
    ws = workspace(y.shape[1], max_tension, fx_floor, kappa)
    for p in range(y.shape[0]):
        if not active[p]:
            continue
        converged[p], iterations[p], residual[p], condition[p], sign[p] = newton_pose(
            x_b[p], z_b[p], m_fx[p], m_fz[p], weight, y[p], w, ea, tol, max_it, stall_after, backtracks,
            max_log, f_s, m_s, l_s, ws)


@kernel(refcounts=False)
def pose_geometry_scalar(px, py, pz, lever, winches, degenerate_distance, x_b, z_b, m_fx, m_fz):
    """Geometry of one pose with G at (px, py, pz) and levers R b_i (n, 3): x_b, z_b
    (n,) and the wrench columns m_fx, m_fz (6, n) filled in; returns True when some
    B_i is straight below its A_i.  The compiled twin of ik.pose_geometry and
    ik.wrench_columns (test_ik checks they agree)."""
    degenerate = False
    for i in range(lever.shape[0]):
        rx, ry, rz = lever[i, 0], lever[i, 1], lever[i, 2]
        dx = (px + rx) - winches[i, 0]
        dy = (py + ry) - winches[i, 1]
        x_b[i] = math.hypot(dx, dy)
        z_b[i] = (pz + rz) - winches[i, 2]
        if x_b[i] < degenerate_distance:
            degenerate = True
            ux, uy = dx, dy
        else:
            ux, uy = dx / x_b[i], dy / x_b[i]
        m_fx[0, i], m_fx[1, i], m_fx[2, i] = -ux, -uy, 0.0
        m_fx[3, i], m_fx[4, i], m_fx[5, i] = rz * uy, -rz * ux, ry * ux - rx * uy
        m_fz[0, i], m_fz[1, i], m_fz[2, i] = 0.0, 0.0, -1.0
        m_fz[3, i], m_fz[4, i], m_fz[5, i] = -ry, rx, 0.0
    return degenerate


@kernel
def condition_batch(m_fx, m_fz, y, w, ea, f_s, m_s, l_s, condition, sign):
    """Condition number and det sign of the scaled reduced Jacobian at each y
    (poses, n, 3)."""
    n = y.shape[1]
    ws = workspace(n, np.ones(n), 0.0, KAPPA_START)
    cl = ws[12]
    for p in range(y.shape[0]):
        for i in range(n):
            r = closure_scalar(y[p, i, 0], y[p, i, 1], y[p, i, 2], w[i], ea[i])
            for j in range(7):
                cl[j, i] = r[j]
        condition[p], sign[p] = condition_of(cl, m_fx[p], m_fz[p], f_s, m_s, l_s, ws)
