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
"""

from __future__ import annotations

import numpy as np

from . import cable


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
