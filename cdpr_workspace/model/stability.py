"""The platform's stiffness at fixed rest lengths: the stability condition's
geometry (docs/method.md, section 13).  Pure core: no ROS.

At a pose X = (G, theta) (a small rotation theta about the world axes, applied
to the current orientation), the wrench on the platform is

    W(X) = sum_i [f_i ; r_i x f_i] + [0, 0, -m g ; 0],   f_i = -(fx_i u_i + fz_i e_z),

r_i = R b_i the lever of cable i and u_i the horizontal unit vector from A_i
towards B_i = G + r_i.  At fixed rest lengths the forces follow the pose
through the closure equations: C_i(fx_i, fz_i, L0_i) = (x_b,i, z_b,i)(X), so

    dF_i/dX = M_i^-1 dg_i/dX,   M_i = d(x, z)/d(fx, fz) (cable.closure's derivatives),
    dg_i/dX = [[u_i, r_i x u_i], [e_z, r_i x e_z]]  (2 x 6),

and the stiffness is K = -dW/dX = -(dW/dX|_F + sum_i dW/dF_i dF_i/dX), with
dW/dX|_F from the turn of u_i (du_i = (I_h - u_i u_i^T) dB_i / x_b,i) and of the
levers (dr_i = theta x r_i).  The equilibrium is stable when K is positive
definite.  In the scaling D = diag(1, 1, 1, 1/l, 1/l, 1/l), l the platform's
size (a rotation counted as the arc it moves the farthest attachment point
through), D K D is in N/m throughout; its smallest eigenvalue, over m g / l,
is the margin.

The numpy functions batch poses (check_pose, the tests); the kernels at the
end compute the same margin per pose without arrays, for the compiled
propagation, paths and stream (margin code 6, conditions.violated_bits).
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled.jit import kernel
from . import cable
from .cable import closure_scalar


def _cross_matrix(v: np.ndarray) -> np.ndarray:
    """[v]x, (..., 3, 3): [v]x w = v x w."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def stiffness_of(robot, y, x_b, z_b, u, lever) -> np.ndarray:
    """K (k, 6, 6) of k poses from their solutions ``y`` (k, n, 3) and geometry
    (ik.pose_geometry): ``x_b``, ``z_b`` (k, n) [m], ``u`` (k, n, 2), ``lever``
    (k, n, 3) = R b_i [m].  Rows and columns (x, y, z [m], theta [rad]); force
    rows in N, moment rows in N m."""
    y = np.asarray(y, dtype=float).reshape(len(x_b), -1, 3)
    fx, fz, l0 = y[..., 0], y[..., 1], y[..., 2]
    r = np.asarray(lever, dtype=float)
    u = np.concatenate([np.asarray(u, dtype=float), np.zeros(fx.shape + (1,))], axis=-1)
    e_z = np.broadcast_to(np.array([0.0, 0.0, 1.0]), r.shape)
    c = cable.closure(fx, fz, l0, robot.cable_weights, robot.stiffnesses)
    m = np.stack([np.stack([c.x_fx, c.x_fz], axis=-1), np.stack([c.x_fz, c.z_fz], axis=-1)], axis=-2)
    g = np.concatenate([np.stack([u, e_z], axis=-2), np.stack([np.cross(r, u), np.cross(r, e_z)], axis=-2)],
                       axis=-1)  # (k, n, 2, 6): d(x_b, z_b)/dX
    df = np.linalg.solve(m, g)  # (k, n, 2, 6): d(fx, fz)/dX at fixed rest lengths
    w_f = -np.concatenate([np.stack([u, e_z], axis=-1), np.stack([np.cross(r, u), np.cross(r, e_z)], axis=-1)],
                          axis=-2)  # (k, n, 6, 2): dW/d(fx, fz)
    # dW/dX at fixed forces: the directions u_i and the levers r_i turn.
    f = -(fx[..., None] * u + fz[..., None] * e_z)
    rx = _cross_matrix(r)
    d_b = np.concatenate([np.broadcast_to(np.eye(3), rx.shape), -rx], axis=-1)  # (k, n, 3, 6): dB_i/dX
    project = np.diag([1.0, 1.0, 0.0]) - u[..., :, None] * u[..., None, :]
    force = -(fx / np.asarray(x_b, dtype=float))[..., None, None] * (project @ d_b)
    moment = rx @ force
    moment[..., 3:] += _cross_matrix(f) @ rx
    direct = np.concatenate([force, moment], axis=-2).sum(axis=1)
    return -(direct + np.einsum("knij,knjl->kil", w_f, df))


def stiffness(robot, position, rotation, y) -> np.ndarray:
    """K (6, 6) at one pose: G at ``position`` [m], ``rotation`` (3, 3), the
    IK solution ``y`` (n, 3) (:func:`stiffness_of`)."""
    lever = np.asarray(robot.attachments, dtype=float) @ np.asarray(rotation, dtype=float).T
    d = np.asarray(position, dtype=float) + lever - robot.winches
    x_b = np.hypot(d[:, 0], d[:, 1])
    return stiffness_of(robot, np.asarray(y, dtype=float)[None], x_b[None], d[None, :, 2],
                        (d[:, :2] / x_b[:, None])[None], lever[None])[0]


def scaled_stiffness(robot, k: np.ndarray) -> np.ndarray:
    """D K D with D = diag(1, 1, 1, 1/l, 1/l, 1/l), l = robot.platform_size [N/m]."""
    d = np.r_[np.ones(3), np.full(3, 1.0 / robot.platform_size)]
    return d[:, None] * k * d[None, :]


def margins_of(robot, k: np.ndarray) -> np.ndarray:
    """The stability margins of stiffnesses ``k`` (..., 6, 6): minus the
    smallest eigenvalue of the symmetric part of D K D, over m g / l;
    positive when the equilibrium is unstable."""
    ks = scaled_stiffness(robot, k)
    smallest = np.linalg.eigvalsh(0.5 * (ks + np.swapaxes(ks, -1, -2)))[..., 0]
    return -smallest / (robot.platform_weight / robot.platform_size)


def stability_margin(robot, position, rotation, y) -> float:
    """:func:`margins_of` at one pose."""
    return float(margins_of(robot, stiffness(robot, position, rotation, y)))


# -- compiled: the margin at every solved pose and sub-step -----------------------

#: Jacobi sweeps of :func:`smallest_eigenvalue` (a 6 x 6 matrix converges in 6-10).
JACOBI_SWEEPS = 30


@kernel(refcounts=False)
def smallest_eigenvalue(a):
    """Smallest eigenvalue of the symmetric matrix ``a`` (m, m), which is
    overwritten: cyclic Jacobi rotations until the off-diagonal part is 1e-15
    of the diagonal's (relative accuracy, for any scale of the entries)."""
    m = a.shape[0]
    for _ in range(JACOBI_SWEEPS):
        off = 0.0
        diagonal = 0.0
        for p in range(m):
            diagonal += a[p, p] * a[p, p]
            for q in range(p + 1, m):
                off += a[p, q] * a[p, q]
        if off <= 1e-30 * diagonal:
            break
        for p in range(m - 1):
            for q in range(p + 1, m):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(m):
                    akp, akq = a[k, p], a[k, q]
                    a[k, p], a[k, q] = c * akp - s * akq, s * akp + c * akq
                for k in range(m):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k], a[q, k] = c * apk - s * aqk, s * apk + c * aqk
    smallest = a[0, 0]
    for p in range(1, m):
        smallest = min(smallest, a[p, p])
    return smallest


@kernel(refcounts=False)
def _cross(rx, ry, rz, a, b):
    """Entry (a, b) of [r]x (r x w = [r]x w)."""
    if a == 0:
        return 0.0 if b == 0 else (-rz if b == 1 else ry)
    if a == 1:
        return rz if b == 0 else (0.0 if b == 1 else -rx)
    return -ry if b == 0 else (rx if b == 1 else 0.0)


@kernel(refcounts=False)
def lever_of(m_fx, m_fz, i):
    """The lever r_i = R b_i [m] of cable i, from the wrench columns m_fx, m_fz
    (6, n) of ik_kernel.pose_geometry_scalar: (m_fz[4], -m_fz[3], m_fx[3] u_y -
    m_fx[4] u_x) with u_i = -m_fx[0:2]."""
    return m_fz[4, i], -m_fz[3, i], m_fx[3, i] * -m_fx[1, i] - m_fx[4, i] * -m_fx[0, i]


@kernel(refcounts=False)
def stiffness_scalar(y, w, ea, x_b, z_b, m_fx, m_fz, k):
    """K = -dW/dX (6, 6) into ``k``, at fixed rest lengths (:func:`stiffness_of`,
    the same terms, per cable, without arrays): ``y`` (n, 3) the solution, the
    pose's geometry x_b, z_b (n,) and wrench columns m_fx, m_fz (6, n)
    (ik_kernel.pose_geometry_scalar), from which u_i = -m_fx[0:2] and the
    lever r_i = (m_fz[4], -m_fz[3], m_fx[3] u_y - m_fx[4] u_x) come back."""
    for a in range(6):
        for j in range(6):
            k[a, j] = 0.0
    for i in range(x_b.shape[0]):
        fx, fz, l0 = y[i, 0], y[i, 1], y[i, 2]
        ux, uy = -m_fx[0, i], -m_fx[1, i]
        rx, ry, rz = lever_of(m_fx, m_fz, i)
        c = closure_scalar(fx, fz, l0, w[i], ea[i])
        x_fx, mixed, z_fz = c[2], c[3], c[5]
        det = x_fx * z_fz - mixed * mixed
        # g_i rows: d(x_b)/dX = [u, r x u], d(z_b)/dX = [e_z, r x e_z].
        g0 = (ux, uy, 0.0, -rz * uy, rz * ux, rx * uy - ry * ux)
        g1 = (0.0, 0.0, 1.0, ry, -rx, 0.0)
        f = (-fx * ux, -fx * uy, -fz)
        scale = fx / x_b[i]
        for j in range(6):
            dfx = (z_fz * g0[j] - mixed * g1[j]) / det
            dfz = (x_fx * g1[j] - mixed * g0[j]) / det
            # dW/dF dF/dX, with dW/d(fx, fz) = -(g0, g1) as columns.
            for a in range(6):
                k[a, j] += g0[a] * dfx + g1[a] * dfz
            # The direction u_i turns: force = -(fx / x_b) (I_h - u u^T) dB_i/dX,
            # dB_i/dX = [I, -[r]x]; its moment [r]x force, plus [f]x [r]x for the
            # lever turning under the fixed force.
            col = (0.0, 0.0, 0.0)
            d0 = (1.0 if j == 0 else 0.0) if j < 3 else -_cross(rx, ry, rz, 0, j - 3)
            d1 = (1.0 if j == 1 else 0.0) if j < 3 else -_cross(rx, ry, rz, 1, j - 3)
            along = ux * d0 + uy * d1
            col = (-scale * (d0 - ux * along), -scale * (d1 - uy * along), 0.0)
            for a in range(3):
                k[a, j] -= col[a]
                moment = _cross(rx, ry, rz, a, 0) * col[0] + _cross(rx, ry, rz, a, 1) * col[1]
                if j >= 3:
                    for b in range(3):
                        moment += _cross(f[0], f[1], f[2], a, b) * _cross(rx, ry, rz, b, j - 3)
                k[3 + a, j] -= moment


@kernel(refcounts=False)
def margin_scalar(y, w, ea, x_b, z_b, m_fx, m_fz, weight, size, k):
    """The stability margin of one pose (:func:`margins_of`): minus the
    smallest eigenvalue of sym(D K D), over m g / l; ``k`` (6, 6) scratch."""
    stiffness_scalar(y, w, ea, x_b, z_b, m_fx, m_fz, k)
    for a in range(6):
        for j in range(6):
            if a >= 3:
                k[a, j] /= size
            if j >= 3:
                k[a, j] /= size
    for a in range(6):
        for j in range(a + 1, 6):
            mean = 0.5 * (k[a, j] + k[j, a])
            k[a, j] = mean
            k[j, a] = mean
    return -smallest_eigenvalue(k) / (weight / size)
