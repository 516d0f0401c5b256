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
from ..model.cable import closure_scalar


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
def _evaluate(fx, fz, l0, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, cl, eq):
    """Closure values and derivatives into ``cl`` (7, 6), wrench residual into
    ``eq`` (6,); returns the largest scaled residual (nan if not finite)."""
    worst = 0.0
    for i in range(6):
        r = closure_scalar(fx[i], fz[i], l0[i], w, ea)
        for j in range(7):
            cl[j, i] = r[j]
        e = max(abs(r[0] - x_b[i]), abs(r[1] - z_b[i])) / l_s
        if not e <= worst:
            worst = e  # also catches nan
    for k in range(6):
        s = 0.0
        for i in range(6):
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
def _null_vectors(cl, n_fx, n_fz, n_l):
    """n_i = grad x_i  x  grad z_i for the 6 cables."""
    for i in range(6):
        a1, b, a3, c2, c3 = cl[2, i], cl[3, i], cl[4, i], cl[5, i], cl[6, i]
        n_fx[i] = b * c3 - a3 * c2
        n_fz[i] = a3 * b - a1 * c3
        n_l[i] = a1 * c2 - b * b


@kernel(refcounts=False)
def _step(cl, eq, x_b, z_b, m_fx, m_fz, k, rhs, piv, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
    """Exact Newton step through the reduced 6x6 system; False if it is singular."""
    _null_vectors(cl, n_fx, n_fz, n_l)
    for i in range(6):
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
def reduced_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, piv, n_fx, n_fz, n_l, col):
    """(Frobenius condition number, sign of det) of the scaled reduced Jacobian."""
    _null_vectors(cl, n_fx, n_fz, n_l)
    frob = 0.0
    for i in range(6):
        norm = math.sqrt((n_fx[i] ** 2 + n_fz[i] ** 2) / f_s**2 + (n_l[i] / l_s) ** 2)
        if not norm > 0.0:
            return math.inf, 0.0
        for r in range(6):
            v = (m_fx[r, i] * n_fx[i] + m_fz[r, i] * n_fz[i]) / norm / (f_s if r < 3 else m_s)
            k[r, i] = v
            frob += v * v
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
    for i in range(6):
        if rest_ratio < math.inf:
            margin = max(margin, math.log(y[i, 2] / (rest_ratio * math.hypot(x_b[i], z_b[i]))))
        if fx_fraction > 0.0:
            margin = max(margin, math.log(fx_fraction * weight / y[i, 0]))
    return margin


@kernel
def workspace():
    """Scratch arrays of :func:`newton_pose`, allocated once per batch."""
    return (np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6),
            np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6),
            np.empty((7, 6)), np.empty((7, 6)), np.empty(6), np.empty(6),
            np.empty((6, 6)), np.empty(6), np.empty(6), np.empty(6, dtype=np.int64))


@kernel(refcounts=False)
def newton_pose(x_b, z_b, m_fx, m_fz, weight, y, w, ea, tol, max_it, stall_after, backtracks, max_log,
                f_s, m_s, l_s, ws):
    """Newton on one pose; ``y`` (6, 3) is updated in place, ``ws`` from :func:`workspace`.

    Returns (converged, iterations, residual, condition, sign of det) with the
    condition number and sign of the scaled reduced Jacobian at converged poses
    (inf and 0 otherwise).  ``stall_after`` < 0 disables stall detection.
    """
    fx, fz, l0, t_fx, t_fz, t_l, s_fx, s_fz, s_l, n_fx, n_fz, n_l, cl, t_cl, eq, t_eq, k, rhs, col, piv = ws
    for i in range(6):
        fx[i], fz[i], l0[i] = y[i, 0], y[i, 1], y[i, 2]
    r = _evaluate(fx, fz, l0, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, cl, eq)
    previous = math.inf
    it = 0
    converged = False
    condition, sign = math.inf, 0.0
    while True:
        if r <= tol:
            converged = True
            condition, sign = reduced_condition(cl, m_fx, m_fz, f_s, m_s, l_s, k, piv, n_fx, n_fz, n_l, col)
            break
        if not math.isfinite(r) or it >= max_it:
            break
        if stall_after >= 0 and it >= stall_after and r > 0.5 * previous:
            break
        if not _step(cl, eq, x_b, z_b, m_fx, m_fz, k, rhs, piv, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
            break
        # Newton in (log fx, fz, log L0): the linear solve is that of J with its
        # fx and L0 columns scaled by fx and L0, so the step in log fx is s_fx/fx.
        lam = 1.0
        r_t = math.nan
        for b in range(backtracks + 1):
            for i in range(6):
                t_fx[i] = fx[i] * math.exp(min(max(lam * s_fx[i] / fx[i], -max_log), max_log))
                t_l[i] = l0[i] * math.exp(min(max(lam * s_l[i] / l0[i], -max_log), max_log))
                t_fz[i] = fz[i] + lam * s_fz[i]
            r_t = _evaluate(t_fx, t_fz, t_l, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, t_cl, t_eq)
            if r_t < r or r_t <= tol:
                break
            lam *= 0.5
        for i in range(6):
            fx[i], fz[i], l0[i] = t_fx[i], t_fz[i], t_l[i]
            eq[i] = t_eq[i]
            for j in range(7):
                cl[j, i] = t_cl[j, i]
        previous = r
        r = r_t
        it += 1
    for i in range(6):
        y[i, 0], y[i, 1], y[i, 2] = fx[i], fz[i], l0[i]
    return converged, it, r, condition, sign


@kernel
def newton_batch(
    x_b, z_b, m_fx, m_fz, weight, y, active, w, ea, tol, max_it, stall_after, backtracks,
    max_log, f_s, m_s, l_s, converged, iterations, residual, condition, sign,
):
    """:func:`newton_pose` on each active pose of the batch; ``y`` (n, 6, 3) is
    updated in place; outputs (n,) as newton_pose returns them."""
    ws = workspace()
    for p in range(y.shape[0]):
        if not active[p]:
            continue
        converged[p], iterations[p], residual[p], condition[p], sign[p] = newton_pose(
            x_b[p], z_b[p], m_fx[p], m_fz[p], weight, y[p], w, ea, tol, max_it, stall_after, backtracks,
            max_log, f_s, m_s, l_s, ws)


@kernel(refcounts=False)
def pose_geometry_scalar(px, py, pz, lever, winches, degenerate_distance, x_b, z_b, m_fx, m_fz):
    """Geometry of one pose with G at (px, py, pz) and levers R b_i (6, 3): x_b, z_b
    (6,) and the wrench columns m_fx, m_fz (6, 6) filled in; returns True when some
    B_i is straight below its A_i.  The compiled twin of ik.pose_geometry and
    ik.wrench_columns (test_ik checks they agree)."""
    degenerate = False
    for i in range(6):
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
    """Condition number and det sign of the scaled reduced Jacobian at each y."""
    n_fx, n_fz, n_l = np.empty(6), np.empty(6), np.empty(6)
    cl = np.empty((7, 6))
    k, col = np.empty((6, 6)), np.empty(6)
    piv = np.empty(6, dtype=np.int64)
    for p in range(y.shape[0]):
        for i in range(6):
            r = closure_scalar(y[p, i, 0], y[p, i, 1], y[p, i, 2], w, ea)
            for j in range(7):
                cl[j, i] = r[j]
        condition[p], sign[p] = reduced_condition(cl, m_fx[p], m_fz[p], f_s, m_s, l_s, k, piv, n_fx, n_fz, n_l, col)
