"""Compiled Newton for the forward kinematics: the 18 equations with the rest
lengths given (docs/method.md, section 9).

Unknowns: G (3) [m], a rotation vector theta (3) [rad] about the current
orientation (R <- exp([theta]) R after each step, in the world frame), fx (n)
and fz (n) [N] of the n cables.  Equations, scaled as the IK's: the 2n closures
X(fx, fz, L0) - x_b(pose), Z(fx, fz, L0) - z_b(pose) [m] and the 6 equilibrium
rows [platform weights, weight x platform size].

The Jacobian's force columns are exact (the closures' derivatives of
:func:`cable.closure_scalar`, the wrench matrix); its pose columns are forward
differences of the pose terms (x_b, z_b and the wrench of the current forces),
which involve no cable formula and cost a few hundred nanoseconds each.  The
(2n + 6)-square system (18 x 18 for six cables) is solved by LU with partial
pivoting.  A step that does not
lower the largest scaled residual, or makes some fx non-positive, is halved (up
to BACKTRACKS times).  The forces of the start come from straight rigid cables
at the guess (:func:`straight_forces`) unless given.
"""

from __future__ import annotations

import math

import numpy as np
from ..compiled import jit
from ..compiled.jit import kernel
from ..model.cable import closure_scalar
from .continuation_kernel import geometry_at, rotation_at
from .ik_kernel import condition_of, gram_matrix, lu, lu6, lu_solve, lu_solve6, workspace

jit.materialize()  # this module's kernels call the IK's: numba's dispatchers, not the lazy kernels

BACKTRACKS = 10
#: Forward-difference step of the pose columns [m, rad].
H = 1e-7


@kernel
def _turned(e, rotation, out):
    """out = exp([e]) rotation: a world-frame turn by the rotation vector e."""
    turn = np.empty((3, 3))
    rotation_at(np.eye(3), e, 1.0, turn)
    for a in range(3):
        for b in range(3):
            out[a, b] = turn[a, 0] * rotation[0, b] + turn[a, 1] * rotation[1, b] + turn[a, 2] * rotation[2, b]


@kernel
def _pose_terms(model, position, rotation, fx, fz, out, geo, lever):
    """The pose's part of the 2n + 6 scaled residuals: -x_b, -z_b [m] and the
    wrench of the forces; False for a degenerate pose."""
    weight, f_s, m_s, l_s = model.platform_weight, model.force_scale, model.moment_scale, model.length_scale
    if geometry_at(model, position, rotation, geo, lever):
        return False
    x_b, z_b, m_fx, m_fz = geo
    n = x_b.shape[0]
    for i in range(n):
        out[i] = -x_b[i] / l_s
        out[n + i] = -z_b[i] / l_s
    for r in range(6):
        s = 0.0
        for i in range(n):
            s += m_fx[r, i] * fx[i] + m_fz[r, i] * fz[i]
        if r == 2:
            s -= weight
        out[2 * n + r] = s / (f_s if r < 3 else m_s)
    return True


@kernel
def _residual(model, l0, position, rotation, fx, fz, f, cl, geo, lever):
    """The 2n + 6 scaled residuals into ``f``, closures' values and derivatives
    into ``cl`` (7, n); returns the largest |f| (nan when not finite or
    degenerate)."""
    w, ea, l_s = model.cable_weight, model.stiffness, model.length_scale
    if not _pose_terms(model, position, rotation, fx, fz, f, geo, lever):
        return math.nan
    worst = 0.0
    n = fx.shape[0]
    for i in range(n):
        if not fx[i] > 0.0:
            return math.nan
        r = closure_scalar(fx[i], fz[i], l0[i], w[i], ea[i])
        for j in range(7):
            cl[j, i] = r[j]
        f[i] += r[0] / l_s
        f[n + i] += r[1] / l_s
    for k in range(f.shape[0]):
        if not abs(f[k]) <= worst:
            worst = abs(f[k])
    if not math.isfinite(worst):
        return math.nan
    return worst


@kernel
def straight_forces(model, position, rotation, forces):
    """(fx, fz) (n, 2) of straight rigid massless cables holding the platform at
    the pose (the 6x6 statics; for n > 6 its least-norm tensions W^T (W W^T)^-1
    w, for n < 6 its least-squares ones); False when the matrix is singular or
    a tension is not positive."""
    n = forces.shape[0]
    geo = (np.empty(n), np.empty(n), np.empty((6, n)), np.empty((6, n)))
    lever = np.empty((n, 3))
    if geometry_at(model, position, rotation, geo, lever):
        return False
    x_b, z_b, m_fx, m_fz = geo
    a = np.empty((6, n))
    chord = np.empty(n)
    for i in range(n):
        chord[i] = math.hypot(x_b[i], z_b[i])
        for r in range(6):
            a[r, i] = (m_fx[r, i] * x_b[i] + m_fz[r, i] * z_b[i]) / chord[i]
    piv = np.empty(6, dtype=np.int64)
    t = np.zeros(n)
    if n == 6:
        if lu6(a, piv) == 0.0:
            return False
        t[2] = model.platform_weight
        lu_solve6(a, piv, t)
    elif n < 6:  # a crane at a guessed orientation: the least-squares tensions (W^T W)^-1 W^T w
        normal, p_n = np.empty((n, n)), np.empty(n, dtype=np.int64)
        for i in range(n):
            t[i] = a[2, i] * model.platform_weight
            for j in range(n):
                normal[i, j] = 0.0
                for r in range(6):
                    normal[i, j] += a[r, i] * a[r, j]
        if lu(normal, p_n) == 0.0:
            return False
        lu_solve(normal, p_n, t)
    else:
        gram, mu = np.empty((6, 6)), np.zeros(6)
        gram_matrix(a, gram)
        mu[2] = model.platform_weight
        if lu(gram, piv) == 0.0:
            return False
        lu_solve(gram, piv, mu)
        for i in range(n):
            for r in range(6):
                t[i] += a[r, i] * mu[r]
    for i in range(n):
        if not t[i] > 0.0:
            return False
        forces[i, 0] = t[i] * x_b[i] / chord[i]
        forces[i, 1] = t[i] * z_b[i] / chord[i]
    return True


@kernel
def _jacobian(model, position, rotation, fx, fz, cl, geo, lever, jac, plus, minus, p_t, r_t, e):
    """The scaled (2n + 6) x (2n + 6) Jacobian at the pose whose closures' derivatives ``cl``
    and geometry ``geo`` the last residual left: its force columns exact, its
    pose columns forward differences of the pose terms (their rounding error,
    about 1e-10 relative, only slows Newton's last digits).  False where a pose
    term is not finite."""
    f_s, m_s, l_s = model.force_scale, model.moment_scale, model.length_scale
    size = jac.shape[0]
    for row in range(size):
        for col in range(size):
            jac[row, col] = 0.0
    x_b, z_b, m_fx, m_fz = geo
    n = x_b.shape[0]
    for i in range(n):
        jac[i, 6 + i] = cl[2, i] * f_s / l_s  # dX/dfx, unknowns fx / f_s
        jac[i, 6 + n + i] = cl[3, i] * f_s / l_s
        jac[n + i, 6 + i] = cl[3, i] * f_s / l_s
        jac[n + i, 6 + n + i] = cl[5, i] * f_s / l_s
        for row in range(6):
            scale = f_s / (f_s if row < 3 else m_s)
            jac[2 * n + row, 6 + i] = m_fx[row, i] * scale
            jac[2 * n + row, 6 + n + i] = m_fz[row, i] * scale
    if not _pose_terms(model, position, rotation, fx, fz, minus, geo, lever):
        return False
    for j in range(6):
        if j < 3:
            p_t[:] = position
            p_t[j] += H
            ok = _pose_terms(model, p_t, rotation, fx, fz, plus, geo, lever)
        else:
            e[:] = 0.0
            e[j - 3] = H
            _turned(e, rotation, r_t)
            ok = _pose_terms(model, position, r_t, fx, fz, plus, geo, lever)
        if not ok:
            return False
        for row in range(size):
            jac[row, j] = (plus[row] - minus[row]) / H
    return True


@kernel
def fk_newton(model, l0, position, rotation, forces, tol, max_it):
    """Newton from (position, rotation, forces (n, 2)), all updated in place.

    Returns (converged, iterations, residual, condition number, sign of det) with
    the condition number of the scaled reduced IK Jacobian at a converged pose.
    """
    f_s, m_s, l_s = model.force_scale, model.moment_scale, model.length_scale
    n = l0.shape[0]
    size = 2 * n + 6
    geo = (np.empty(n), np.empty(n), np.empty((6, n)), np.empty((6, n)))
    lever = np.empty((n, 3))
    fx, fz = forces[:, 0].copy(), forces[:, 1].copy()
    f, f_t = np.empty(size), np.empty(size)
    cl = np.empty((7, n))
    jac = np.empty((size, size))
    piv = np.empty(size, dtype=np.int64)
    plus, minus = np.empty(size), np.empty(size)
    p_t, r_t = np.empty(3), np.empty((3, 3))
    fx_t, fz_t = np.empty(n), np.empty(n)
    step = np.empty(size)
    e = np.zeros(3)
    r = _residual(model, l0, position, rotation, fx, fz, f, cl, geo, lever)
    it = 0
    converged = False
    while math.isfinite(r) and it < max_it:
        if r <= tol:
            converged = True
            break
        if not _jacobian(model, position, rotation, fx, fz, cl, geo, lever, jac, plus, minus, p_t, r_t, e):
            return False, it, r, math.inf, 0.0
        if lu(jac, piv) == 0.0:
            break
        for k in range(size):
            step[k] = -f[k]
        lu_solve(jac, piv, step)
        lam = 1.0
        r_new = math.nan
        for _ in range(BACKTRACKS + 1):
            for a in range(3):
                p_t[a] = position[a] + lam * step[a]
                e[a] = lam * step[3 + a]
            _turned(e, rotation, r_t)
            for i in range(n):
                fx_t[i] = fx[i] + lam * step[6 + i] * f_s
                fz_t[i] = fz[i] + lam * step[6 + n + i] * f_s
            r_new = _residual(model, l0, p_t, r_t, fx_t, fz_t, f_t, cl, geo, lever)
            if r_new < r:
                break
            lam *= 0.5
        if not r_new < r:
            break
        position[:] = p_t
        rotation[:, :] = r_t
        fx[:] = fx_t
        fz[:] = fz_t
        f[:] = f_t
        r = r_new
        it += 1
    if not converged and r <= tol:
        converged = True
    forces[:, 0] = fx
    forces[:, 1] = fz
    if not converged:
        return False, it, r, math.inf, 0.0
    # Condition of the reduced IK Jacobian at the solution: cl and geo hold the
    # last accepted evaluation (the pose columns are only differenced while the
    # residual is above the tolerance).
    x_b, z_b, m_fx, m_fz = geo
    condition, sign = condition_of(cl, m_fx, m_fz, f_s, m_s, l_s,  # (condition_of reads no tension limit)
                                   workspace(n, np.ones(n), model.fx_floor, model.kappa))
    return True, it, r, condition, sign
