"""The platform's stiffness at fixed rest lengths written for tests on their
own: the wrench of the cables and gravity, each cable's forces re-solved from
its two closure equations (2-D Newton), and -dW/dX by central differences
(docs/method.md, section 13), not the formula of model/stability.py."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cdpr_workspace.model import cable
from cdpr_workspace.model.robot import robot_from_dict


def wrench(robot, position, rotation, y):
    """The wrench on the platform (force [N], moment about G [N m]) of forces ``y``."""
    fx, fz = y[:, 0], y[:, 1]
    r = robot.attachments @ rotation.T
    d = position + r - robot.winches
    u = np.c_[d[:, :2] / np.hypot(d[:, 0], d[:, 1])[:, None], np.zeros(len(d))]
    f = -(fx[:, None] * u + fz[:, None] * np.array([0.0, 0.0, 1.0]))
    return np.r_[f.sum(axis=0) + [0.0, 0.0, -robot.platform_weight], np.cross(r, f).sum(axis=0)]


def resolved_forces(robot, position, rotation, y):
    """``y`` with each cable's (fx, fz) re-solved (2-D Newton on its closure)
    for the pose, at its rest length."""
    y = y.copy()
    d = position + robot.attachments @ rotation.T - robot.winches
    target = np.c_[np.hypot(d[:, 0], d[:, 1]), d[:, 2]]
    for _ in range(60):
        c = cable.closure(y[:, 0], y[:, 1], y[:, 2], robot.cable_weights, robot.stiffnesses)
        residual = np.c_[c.x, c.z] - target
        if np.abs(residual).max() < 1e-13:
            break
        m = np.stack([np.c_[c.x_fx, c.x_fz], np.c_[c.x_fz, c.z_fz]], axis=1)
        y[:, :2] -= np.linalg.solve(m, residual[..., None])[..., 0]
    assert np.abs(residual).max() < 1e-11
    return y


def moved(position, rotation, dx):
    return position + dx[:3], Rotation.from_rotvec(dx[3:]).as_matrix() @ rotation


def stiffness_by_differences(robot, position, rotation, y, h=1e-6):
    """-dW/dX by central differences (the forces re-solved at each side)."""
    k = np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        sides = []
        for sign in (1.0, -1.0):
            p, r = moved(position, rotation, sign * e)
            sides.append(wrench(robot, p, r, resolved_forces(robot, p, r, y)))
        k[:, j] = -(sides[0] - sides[1]) / (2 * h)
    return k


def tripod(attachment_z: float):
    """Three cables from winches 3 m from the axis, 10 m up, to a platform
    whose attachment points are 0.5 m from its axis and ``attachment_z`` from
    G: below G (-0.8 m) the equilibrium under the centre is unstable."""
    angles = np.deg2rad([90.0, 210.0, 330.0])
    return robot_from_dict({
        "name": "tripod", "length_unit": "m",
        "winches": [[3.0 * np.cos(a), 3.0 * np.sin(a), 10.0] for a in angles],
        "attachments": [[0.5 * np.cos(a), 0.5 * np.sin(a), attachment_z] for a in angles],
        "cable": {"young_modulus": 1e11, "diameter": 0.004, "linear_density": 0.079, "max_tension": 13734.0},
        "platform": {"mass": 100.0},
        "cross_section": {"altitude": 5.0, "rpy": [0.0, 0.0, 0.0], "start": [0.0, 0.0]}})
