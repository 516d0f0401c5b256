"""Compiled Newton for an under-constrained robot (3 to 5 cables: a crane run on
some of its winches), docs/method.md, section 11.

Only n of the platform's six coordinates are imposed: the position of G and,
for n = 4, the yaw, for n = 5 the yaw and the pitch.  The 6 - n free angles
(``RobotData.free``: indices into (roll, pitch, yaw)) are unknowns with the 3n
cable unknowns: 2n + 6 unknowns for the 2n closure and 6 equilibrium
equations, a square system.  A solution is stored as ``y`` (n + 1, 3): the n
cables' (fx, fz, L0), then the *orientation row*, the platform's (roll, pitch,
yaw) [rad] (the imposed angles as the caller set them, the free ones solved).

The Newton step is the six-cable one (:mod:`.ik`) with the free angles among
the reduced unknowns.  Linearised, cable i's closure reads
G_i dy_i = -r_i + (d b_i / d a) da (b_i = (x_b, z_b), which move with the
angles a), so dy_i = p_i + t_i n_i + sum_j da_j q_ij with p_i the least-norm
closure correction, n_i the null vector and q_ij = G_i^+ d b_i / d a_j; the six
equilibrium equations then give a 6x6 system in the n cable coordinates t_i
and the 6 - n angle steps da_j.  The derivatives of the geometry with respect
to the angles are central differences (ANGLE_STEP): they set Newton's
convergence rate and the reduced matrix's condition number (to about 1e-9
relative), never the solution, whose residual is evaluated exactly.  The
condition number and the branch (sign of det) are those of that 6x6 matrix,
scaled as the six-cable one, the angle columns in radians.
"""

from __future__ import annotations

import math

from ..compiled.jit import kernel
from .ik_kernel import (closure_corrections, evaluate, frobenius_condition, gave_up, log_trial, lu6, lu_solve6,
                        null_vectors, pose_geometry_scalar, take_trial)

#: Central-difference step of the geometry's derivatives in the free angles [rad].
ANGLE_STEP = 1e-6
#: Largest Newton step of a free angle [rad].
MAX_ANGLE_STEP = 0.5


@kernel(refcounts=False)
def solution_rows(model):
    """Rows of a solution ``y``: the cables', and a crane's orientation row."""
    return model.winches.shape[0] + (1 if model.free.shape[0] > 0 else 0)


@kernel(refcounts=False)
def rpy_rotation(roll, pitch, yaw, out):
    """out = Rz(yaw) Ry(pitch) Rx(roll), as pose.rpy_to_matrix."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    out[0, 0], out[0, 1], out[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    out[1, 0], out[1, 1], out[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr


@kernel(refcounts=False)
def impose_angles(model, rotation, y):
    """Write the imposed angles of ``rotation`` (those of (roll, pitch, yaw) not
    in ``model.free``) into the orientation row of ``y``, as pose.matrix_to_rpy
    reads them."""
    n = model.winches.shape[0]
    rpy0 = math.atan2(rotation[2, 1], rotation[2, 2])
    rpy1 = math.asin(max(-1.0, min(1.0, -rotation[2, 0])))
    rpy2 = math.atan2(rotation[1, 0], rotation[0, 0])
    for a in range(3):
        free = False
        for j in range(model.free.shape[0]):
            free = free or model.free[j] == a
        if not free:
            y[n, a] = rpy0 if a == 0 else (rpy1 if a == 1 else rpy2)


@kernel(refcounts=False)
def crane_geometry(model, px, py, pz, rpy, geo, lever, rotation):
    """Geometry (x_b, z_b, m_fx, m_fz) of the pose with G at (px, py, pz) and
    orientation ``rpy``; ``lever`` (n, 3) = R b_i; True when degenerate."""
    rpy_rotation(rpy[0], rpy[1], rpy[2], rotation)
    b = model.attachments
    for i in range(b.shape[0]):
        for a in range(3):
            lever[i, a] = rotation[a, 0] * b[i, 0] + rotation[a, 1] * b[i, 1] + rotation[a, 2] * b[i, 2]
    x_b, z_b, m_fx, m_fz = geo
    return pose_geometry_scalar(px, py, pz, lever, model.winches, model.degenerate_distance, x_b, z_b, m_fx, m_fz)


@kernel(refcounts=False)
def _angle_derivatives(model, px, py, pz, rpy, fx, fz, cr):
    """Central differences of x_b, z_b and of the cables' wrench sum_i (m_fx fx
    + m_fz fz) in each free angle, into cr's arrays; False when a shifted pose
    is degenerate."""
    rotation, trial, _, d_xb, d_zb, d_eq, _, lever, g, _ = cr
    g_xb, g_zb, g_mfx, g_mfz = g
    n = fx.shape[0]
    for j in range(model.free.shape[0]):
        a = model.free[j]
        for i in range(n):
            d_xb[j, i], d_zb[j, i] = 0.0, 0.0
        for r in range(6):
            d_eq[j, r] = 0.0
        for side in range(2):
            sgn = 1.0 if side == 0 else -1.0
            for c in range(3):
                trial[c] = rpy[c]
            trial[a] += sgn * ANGLE_STEP
            if crane_geometry(model, px, py, pz, trial, g, lever, rotation):
                return False
            for i in range(n):
                d_xb[j, i] += sgn * g_xb[i] / (2.0 * ANGLE_STEP)
                d_zb[j, i] += sgn * g_zb[i] / (2.0 * ANGLE_STEP)
                for r in range(6):
                    d_eq[j, r] += sgn * (g_mfx[r, i] * fx[i] + g_mfz[r, i] * fz[i]) / (2.0 * ANGLE_STEP)
    return True


@kernel(refcounts=False)
def _reduced_matrix(model, px, py, pz, rpy, fx, fz, cl, m_fx, m_fz, kmat, n_fx, n_fz, n_l, cr):
    """The reduced 6x6 matrix into ``kmat`` (columns: the n cables' null
    directions, then the free angles with their closure-compatible cable
    changes q); False when it cannot be formed."""
    q, d_xb, d_zb, d_eq = cr[6], cr[3], cr[4], cr[5]
    n = fx.shape[0]
    null_vectors(cl, n_fx, n_fz, n_l)
    if not _angle_derivatives(model, px, py, pz, rpy, fx, fz, cr):
        return False
    for i in range(n):
        a1, b, a3, c2, c3 = cl[2, i], cl[3, i], cl[4, i], cl[5, i], cl[6, i]
        g11 = a1 * a1 + b * b + a3 * a3
        g12 = a1 * b + b * c2 + a3 * c3
        g22 = b * b + c2 * c2 + c3 * c3
        det = n_fx[i] * n_fx[i] + n_fz[i] * n_fz[i] + n_l[i] * n_l[i]
        if not det > 0.0:
            return False
        for j in range(model.free.shape[0]):
            lam1 = (g22 * d_xb[j, i] - g12 * d_zb[j, i]) / det
            lam2 = (g11 * d_zb[j, i] - g12 * d_xb[j, i]) / det
            q[j, 0, i] = lam1 * a1 + lam2 * b
            q[j, 1, i] = lam1 * b + lam2 * c2
            q[j, 2, i] = lam1 * a3 + lam2 * c3
    for r in range(6):
        for i in range(n):
            kmat[r, i] = m_fx[r, i] * n_fx[i] + m_fz[r, i] * n_fz[i]
        for j in range(model.free.shape[0]):
            s = d_eq[j, r]
            for i in range(n):
                s += m_fx[r, i] * q[j, 0, i] + m_fz[r, i] * q[j, 1, i]
            kmat[r, n + j] = s
    return True


@kernel(refcounts=False)
def _condition(model, px, py, pz, rpy, fx, fz, cl, m_fx, m_fz, ws, cr):
    """(Frobenius condition number, sign of det) of the scaled reduced matrix."""
    kmat, piv, n_fx, n_fz, n_l, col = cr[9], ws[19], ws[9], ws[10], ws[11], ws[18]
    f_s, m_s, l_s = model.force_scale, model.moment_scale, model.length_scale
    if not _reduced_matrix(model, px, py, pz, rpy, fx, fz, cl, m_fx, m_fz, kmat, n_fx, n_fz, n_l, cr):
        return math.inf, 0.0
    n = fx.shape[0]
    frob = 0.0
    for c in range(6):
        norm = 1.0  # an angle column: radians
        if c < n:
            norm = math.sqrt((n_fx[c] ** 2 + n_fz[c] ** 2) / f_s**2 + (n_l[c] / l_s) ** 2)
        for r in range(6):
            v = kmat[r, c] / norm / (f_s if r < 3 else m_s)
            kmat[r, c] = v
            frob += v * v
    return frobenius_condition(kmat, frob, piv, col)


@kernel(refcounts=False)
def newton_crane(model, px, py, pz, y, geo, ws, max_it, stall_after, backtracks):
    """Newton on one pose of a crane (module docstring): ``y`` (n + 1, 3) is
    updated in place, its orientation row holding the imposed angles and the
    free ones' start; ``geo`` is left at the last iterate's geometry.  Returns
    (converged, iterations, residual, condition, sign of det), as
    ik_kernel.newton_pose."""
    fx, fz, l0, t_fx, t_fz, t_l, s_fx, s_fz, s_l, n_fx, n_fz, n_l, cl, t_cl, eq, t_eq, _, rhs, col, piv, _, cr, _ = ws
    rotation, trial, rpy, lever, kmat = cr[0], cr[1], cr[2], cr[7], cr[9]
    q = cr[6]
    free = model.free
    x_b, z_b, m_fx, m_fz = geo
    weight, w, ea, tol = model.platform_weight, model.cable_weight, model.stiffness, model.tolerance
    f_s, m_s, l_s, max_log = model.force_scale, model.moment_scale, model.length_scale, model.max_log_step
    n = model.winches.shape[0]
    for i in range(n):
        fx[i], fz[i], l0[i] = y[i, 0], y[i, 1], y[i, 2]
    for a in range(3):
        rpy[a] = y[n, a]
    r = math.nan
    if not crane_geometry(model, px, py, pz, rpy, geo, lever, rotation):
        r = evaluate(fx, fz, l0, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, cl, eq)
    previous = math.inf
    it = 0
    converged = False
    condition, sign = math.inf, 0.0
    while True:
        if r <= tol:
            converged = True
            condition, sign = _condition(model, px, py, pz, rpy, fx, fz, cl, m_fx, m_fz, ws, cr)
            break
        if gave_up(r, it, max_it, stall_after, previous):
            break
        if not _reduced_matrix(model, px, py, pz, rpy, fx, fz, cl, m_fx, m_fz, kmat, n_fx, n_fz, n_l, cr):
            break
        if not closure_corrections(cl, x_b, z_b, n_fx, n_fz, n_l, s_fx, s_fz, s_l):
            break
        for row in range(6):
            acc = -eq[row]
            for i in range(n):
                acc -= m_fx[row, i] * s_fx[i] + m_fz[row, i] * s_fz[i]
            rhs[row] = acc
        if lu6(kmat, piv) == 0.0:
            break
        lu_solve6(kmat, piv, rhs)
        finite = True
        for i in range(n):
            s_fx[i] += rhs[i] * n_fx[i]
            s_fz[i] += rhs[i] * n_fz[i]
            s_l[i] += rhs[i] * n_l[i]
            for j in range(free.shape[0]):
                s_fx[i] += rhs[n + j] * q[j, 0, i]
                s_fz[i] += rhs[n + j] * q[j, 1, i]
                s_l[i] += rhs[n + j] * q[j, 2, i]
            finite = finite and math.isfinite(s_fx[i]) and math.isfinite(s_fz[i]) and math.isfinite(s_l[i])
        if not finite:
            break
        # As the six-cable Newton, in (log fx, fz, log L0), the angles linear.
        lam = 1.0
        r_t = math.nan
        for b in range(backtracks + 1):
            log_trial(fx, fz, l0, s_fx, s_fz, s_l, lam, max_log, t_fx, t_fz, t_l)
            for a in range(3):
                trial[a] = rpy[a]
            for j in range(free.shape[0]):
                trial[free[j]] += min(max(lam * rhs[n + j], -MAX_ANGLE_STEP), MAX_ANGLE_STEP)
            r_t = math.nan
            if not crane_geometry(model, px, py, pz, trial, geo, lever, rotation):
                r_t = evaluate(t_fx, t_fz, t_l, x_b, z_b, m_fx, m_fz, weight, w, ea, f_s, m_s, l_s, t_cl, t_eq)
            if r_t < r or r_t <= tol:
                break
            lam *= 0.5
        take_trial(fx, fz, l0, t_fx, t_fz, t_l, cl, t_cl, eq, t_eq)
        for a in range(3):
            rpy[a] = trial[a]
        previous = r
        r = r_t
        it += 1
    for i in range(n):
        y[i, 0], y[i, 1], y[i, 2] = fx[i], fz[i], l0[i]
    for a in range(3):
        y[n, a] = rpy[a]
    return converged, it, r, condition, sign
