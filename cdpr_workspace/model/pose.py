"""Platform orientation: conversions to rotation matrices, validated."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError


class PoseError(InputError):
    """A pose that cannot be used; the message names the field."""


#: Largest coordinate of a pose, a winch or an attachment point [m]: beyond it
#: the geometry overflows.
MAX_COORDINATE = 1e6


def _finite(values: Sequence[float], field: str, count: int, unit: str) -> tuple[np.ndarray, list[float]]:
    """(array, the same as floats) of ``count`` finite numbers.  The checks run on
    floats: a service request's pose is a few numbers, for which a numpy ufunc and
    reduction cost several times the Python loop."""
    array = np.asarray(values, dtype=float)
    if array.shape != (count,):
        raise PoseError(f"{field}: got {list(np.ravel(array))!r}, expected {count} numbers ({unit})")
    floats = array.tolist()
    if not all(map(math.isfinite, floats)):
        raise PoseError(f"{field}: got {floats!r}, expected finite numbers ({unit})")
    return array, floats


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the ROS convention (REP 103), radians."""
    roll, pitch, yaw = _finite(rpy, "rpy", 3, "rad")[1]
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def quaternion_to_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation of a quaternion (x, y, z, w), the order of geometry_msgs; normalised."""
    x, y, z, w = _finite(q, "orientation", 4, "quaternion x, y, z, w")[1]
    norm = math.hypot(x, y, z, w)  # no overflow for huge components
    if norm < 1e-9:
        raise PoseError(f"orientation: quaternion norm is {norm:g}, expected a non-zero quaternion")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    # quaternions_to_matrices' entries, on floats: one pose is a service request.
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternions_to_matrices(q: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations of unit quaternions (n, 4) (x, y, z, w)."""
    x, y, z, w = np.asarray(q, dtype=float).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


def matrix_to_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2])."""
    r = np.asarray(rotation, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    yaw = math.atan2(r[1, 0], r[0, 0])
    return roll + 0.0, pitch + 0.0, yaw + 0.0  # + 0.0: no -0.0 in outputs


def as_rotation(orientation) -> np.ndarray:
    """Accept None (identity), a 3x3 rotation matrix, a quaternion (x, y, z, w) or rpy."""
    if orientation is None:
        return np.eye(3)
    array = np.asarray(orientation, dtype=float)
    if array.shape == (3, 3):
        # On floats, as _finite: the largest entry of |R R^T - I|, then the determinant.
        (a, b, c), (d, e, f), (g, h, i) = rows = array.tolist()
        if not all(map(math.isfinite, rows[0] + rows[1] + rows[2])) or not max(
            abs(a * a + b * b + c * c - 1.0), abs(d * d + e * e + f * f - 1.0), abs(g * g + h * h + i * i - 1.0),
            abs(a * d + b * e + c * f), abs(a * g + b * h + c * i), abs(d * g + e * h + f * i),
        ) <= 1e-6:
            raise PoseError("orientation: expected a finite orthonormal 3x3 rotation matrix")
        if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:  # the determinant
            raise PoseError("orientation: matrix has determinant -1, expected a rotation")
        return array
    if array.shape == (4,):
        return quaternion_to_matrix(array)
    if array.shape == (3,):
        return rpy_to_matrix(array)
    raise PoseError(
        f"orientation: got shape {array.shape}, expected a 3x3 matrix, a quaternion (x, y, z, w)"
        " or roll, pitch, yaw in rad"
    )


def as_position(position, field: str = "position") -> np.ndarray:
    """A finite (3,) position of G [m], within MAX_COORDINATE of the origin."""
    array, floats = _finite(position, field, 3, "m")
    if max(map(abs, floats)) > MAX_COORDINATE:
        raise PoseError(f"{field}: got {floats!r}, expected coordinates within {MAX_COORDINATE:g} m")
    return array


def wrench_rows(u: np.ndarray, lever: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The equilibrium matrix of poses, (m_fx, m_fz), each (k, 6, n) [row, cable]:
    m_fx[:, :, i] is the wrench on the platform (force, moment about G) per
    newton of fx_i, m_fz[:, :, i] per newton of fz_i, from the horizontal unit
    vectors ``u`` (k, n, 2) from the winches towards the platform points and the
    levers R b_i (k, n, 3) [m].  The force of cable i on the platform is
    f_i = -(fx_i u_i + fz_i e_z), applied at B_i."""
    ux, uy = u[..., 0], u[..., 1]
    rx, ry, rz = lever[..., 0], lever[..., 1], lever[..., 2]
    k, n_cables = ux.shape
    m_fx = np.empty((k, 6, n_cables))
    m_fz = np.zeros((k, 6, n_cables))  # contiguous: the kernels read them
    # -(u, r x u) with u = (ux, uy, 0);  -(e_z, r x e_z)
    m_fx[:, 0], m_fx[:, 1], m_fx[:, 2] = -ux, -uy, 0.0
    m_fx[:, 3], m_fx[:, 4], m_fx[:, 5] = rz * uy, -rz * ux, ry * ux - rx * uy
    m_fz[:, 2], m_fz[:, 3], m_fz[:, 4] = -1.0, -ry, rx
    return m_fx, m_fz
