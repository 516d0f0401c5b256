"""Irvine elastic catenary: the one module where the cable formulas live.

Frame of one cable (SPEC section 2): origin at the winch point A, z up, x horizontal
from A towards the platform point B.  Unknowns: ``fx`` > 0 and ``fz``, the force
applied *on the cable* at B [N], and ``rest_length`` L0 > 0 [m].  Cable data:
``w`` = weight per unit unstrained length [N/m], ``ea`` = axial stiffness E*A0 [N].

Every function is vectorised: arguments broadcast against each other, so a call can
cover one cable, the 6 cables of one pose ``(6,)`` or many poses ``(n_poses, 6)``.

The textbook closure formulas are differences of two nearly equal terms when the
cable is light compared with its tension (w*L0 << fx); they are evaluated here in
algebraically equivalent forms without that cancellation, so the weightless limit
(a straight elastic cable) comes out to machine precision.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Closure(NamedTuple):
    """Position of B relative to A in the cable plane, and its partial derivatives.

    ``x``, ``z``: coordinates of B [m].  ``x_fx`` = dx/dfx, ``x_fz`` = dx/dfz
    (= dz/dfx: the closure map is a gradient), ``x_l`` = dx/dL0, ``z_fz``, ``z_l``
    likewise (m/N for force derivatives, dimensionless for L0).
    """

    x: np.ndarray
    z: np.ndarray
    x_fx: np.ndarray
    x_fz: np.ndarray
    x_l: np.ndarray
    z_fz: np.ndarray
    z_l: np.ndarray

    @property
    def dx(self) -> np.ndarray:
        """Gradient of x w.r.t. (fx, fz, L0), trailing axis of 3."""
        return np.stack([self.x_fx, self.x_fz, self.x_l], axis=-1)

    @property
    def dz(self) -> np.ndarray:
        """Gradient of z w.r.t. (fx, fz, L0), trailing axis of 3."""
        return np.stack([self.x_fz, self.z_fz, self.z_l], axis=-1)


def _asinh_difference(a: np.ndarray, b: np.ndarray, a_minus_b: np.ndarray) -> np.ndarray:
    """asinh(a) - asinh(b) for a >= b, without cancellation when a is close to b.

    Uses asinh(a) - asinh(b) = asinh(a sqrt(1+b^2) - b sqrt(1+a^2)); when a and b
    have the same sign the argument is rewritten as (a - b)(a + b) / (a sqrt(1+b^2)
    + b sqrt(1+a^2)), whose terms then add instead of cancelling.  ``a_minus_b`` is
    passed in, computed from the data (w L0 / fx), not as a difference of roundings.
    """
    sa = np.sqrt(1.0 + a * a)
    sb = np.sqrt(1.0 + b * b)
    same_sign = a * b > 0.0
    direct = a * sb - b * sa
    with np.errstate(divide="ignore", invalid="ignore"):
        rewritten = a_minus_b * (a + b) / (a * sb + b * sa)
    return np.arcsinh(np.where(same_sign, rewritten, direct))


def tension_at_winch(fx, fz, rest_length, w):
    """Tension at A, sqrt(fx^2 + (fz - w L0)^2) [N]."""
    return np.hypot(fx, fz - w * rest_length)


def tension_at_platform(fx, fz):
    """Tension at B, sqrt(fx^2 + fz^2) [N]."""
    return np.hypot(fx, fz)


def max_tension(fx, fz, rest_length, w):
    """Largest tension along the cable [N]: at A or at B, since V(s) is monotonic."""
    return np.maximum(tension_at_winch(fx, fz, rest_length, w), tension_at_platform(fx, fz))


def closure(fx, fz, rest_length, w, ea) -> Closure:
    """Closure equations of SPEC section 2 at s = L0, with analytic derivatives.

    Shapes: arrays broadcastable against each other; results have their shape.
    """
    fx, fz, rest_length = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (fx, fz, rest_length))
    )
    wl = w * rest_length
    va = fz - wl  # vertical force component at the winch
    ta = np.hypot(fx, va)
    tb = np.hypot(fx, fz)
    sum_t = ta + tb
    two_fz_minus_wl = 2.0 * fz - wl

    d_asinh = _asinh_difference(fz / fx, va / fx, wl / fx)
    x = fx * rest_length / ea + fx / w * d_asinh
    # sqrt(fx^2+fz^2) - sqrt(fx^2+va^2) = wL0 (2 fz - wL0) / (tb + ta): no 1/w left.
    z = fz * rest_length / ea - wl * rest_length / (2.0 * ea) + rest_length * two_fz_minus_wl / sum_t

    # Mixed derivative dx/dfz = dz/dfx = (fx/w)(1/tb - 1/ta), rewritten without 1/w.
    mixed = fx * rest_length * (-two_fz_minus_wl) / (sum_t * ta * tb)
    dx_dfx = rest_length / ea + (d_asinh - fz / tb + va / ta) / w
    dx_dl = fx / ea + fx / ta
    # dz/dfz = L0/EA + (fz/tb - va/ta)/w; the bracket is rewritten like the asinh
    # difference: fz/tb - va/ta = fx^2 wL0 (2fz - wL0) / (tb ta (fz ta + va tb)).
    same_sign = fz * va > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        rewritten = fx * fx * rest_length * two_fz_minus_wl / (ta * tb * (fz * ta + va * tb))
    direct = (fz / tb - va / ta) / w
    dz_dfz = rest_length / ea + np.where(same_sign, rewritten, direct)
    dz_dl = va * (1.0 / ea + 1.0 / ta)

    return Closure(x, z, dx_dfx, mixed, dx_dl, dz_dfz, dz_dl)


def profile(fx, fz, rest_length, w, ea, s):
    """Points (x(s), z(s)) of the cable at unstrained arc coordinates ``s`` [m].

    Scalars for the cable, any shape for ``s``; used for plots and tests.
    """
    v = fz + w * (s - rest_length)
    v0 = fz - w * rest_length
    x = fx * s / ea + fx / w * _asinh_difference(v / fx, np.full_like(v, v0 / fx), w * s / fx)
    t = np.hypot(fx, v)
    t0 = np.hypot(fx, v0)
    # (T(s) - T(0)) / w = (V^2 - V0^2) / (w (T + T0)) with V - V0 = w s.
    z = (fz * s + w * (s * s / 2.0 - rest_length * s)) / ea + s * (v + v0) / (t + t0)
    return x, z


def lowest_point(fx, fz, rest_length, w, ea, z_b=None):
    """Altitude of the lowest point of the cable relative to A [m].

    ``z_b`` is the altitude of B relative to A when the caller knows it already
    (the IK does: it is the pose's geometry); otherwise it is computed.

    The slope dz/ds = V(s) (1/EA + 1/T(s)) vanishes at s* = L0 - fz/w; when
    0 <= fz <= w L0 the cable sags below both ends and the lowest point is z(s*),
    otherwise it is the lower end point (A at 0, or B at z_b).
    """
    fx, fz, rest_length, w, ea = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (fx, fz, rest_length, w, ea))
    )
    wl = w * rest_length
    va = fz - wl
    ta = np.hypot(fx, va)
    s_star = rest_length - fz / w
    # z(s*) with V(s*) = 0 and T(s*) = fx: (fx - ta)/w = -va^2 / (w (fx + ta)).
    z_star = (fz * s_star + w * (s_star * s_star / 2.0 - rest_length * s_star)) / ea - va * va / (
        w * (fx + ta)
    )
    if z_b is None:
        z_b = closure(fx, fz, rest_length, w, ea).z
    z_end = np.minimum(0.0, z_b)
    sags = (fz >= 0.0) & (fz <= wl)
    return np.where(sags, z_star, z_end)
