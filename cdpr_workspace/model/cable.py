"""Irvine elastic catenary: the one module where the cable formulas live.

Frame of one cable (docs/method.md, section 2): origin at the winch point A, z up, x horizontal
from A towards the platform point B.  Unknowns: ``fx`` > 0 and ``fz``, the force
applied *on the cable* at B [N], and ``rest_length`` L0 > 0 [m].  Cable data:
``w`` = weight per unit unstrained length [N/m], ``ea`` = axial stiffness E*A0 [N].

The formulas are written once, as scalar functions compiled by numba
(``closure_scalar``, ``lowest_point_scalar``); the IK kernel calls them directly,
and the array functions below (``closure``, ``lowest_point``, ...) broadcast them
over any shapes: one cable, ``(6,)`` cables of a pose, ``(n_poses, 6)``.

The textbook closure formulas are differences of two nearly equal terms when the
cable is light compared with its tension (w*L0 << fx); they are evaluated here in
algebraically equivalent forms without that cancellation, so the weightless limit
(a straight elastic cable) comes out to machine precision.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..compiled.jit import kernel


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


@kernel
def asinh_difference(a, b, a_minus_b):
    """asinh(a) - asinh(b) for a >= b, without cancellation when a is close to b.

    Uses asinh(a) - asinh(b) = asinh(a sqrt(1+b^2) - b sqrt(1+a^2)); when a and b
    have the same sign the argument is rewritten as (a - b)(a + b) / (a sqrt(1+b^2)
    + b sqrt(1+a^2)), whose terms then add instead of cancelling.  ``a_minus_b`` is
    passed in, computed from the data (w L0 / fx), not as a difference of roundings.
    """
    sa = math.sqrt(1.0 + a * a)
    sb = math.sqrt(1.0 + b * b)
    if a * b > 0.0:
        return math.asinh(a_minus_b * (a + b) / (a * sb + b * sa))
    return math.asinh(a * sb - b * sa)


@kernel
def closure_scalar(fx, fz, l0, w, ea):
    """Closure equations of docs/method.md, section 2 at s = L0 and their derivatives.

    Returns (x, z, dx/dfx, dx/dfz = dz/dfx, dx/dL0, dz/dfz, dz/dL0).
    """
    wl = w * l0
    va = fz - wl  # vertical force component at the winch
    ta = math.hypot(fx, va)
    tb = math.hypot(fx, fz)
    sum_t = ta + tb
    two_fz_minus_wl = 2.0 * fz - wl

    d_asinh = asinh_difference(fz / fx, va / fx, wl / fx)
    x = fx * l0 / ea + fx / w * d_asinh
    # sqrt(fx^2+fz^2) - sqrt(fx^2+va^2) = wL0 (2 fz - wL0) / (tb + ta): no 1/w left.
    z = fz * l0 / ea - wl * l0 / (2.0 * ea) + l0 * two_fz_minus_wl / sum_t

    # dx/dfz = dz/dfx = (fx/w)(1/tb - 1/ta), rewritten without 1/w.
    mixed = -fx * l0 * two_fz_minus_wl / (sum_t * ta * tb)
    x_fx = l0 / ea + (d_asinh - fz / tb + va / ta) / w
    x_l = fx / ea + fx / ta
    # dz/dfz = L0/EA + (fz/tb - va/ta)/w; when fz and va have the same sign the
    # bracket is fx^2 wL0 (2fz - wL0) / (tb ta (fz ta + va tb)), without 1/w.
    if fz * va > 0.0:
        z_fz = l0 / ea + fx * fx * l0 * two_fz_minus_wl / (ta * tb * (fz * ta + va * tb))
    else:
        z_fz = l0 / ea + (fz / tb - va / ta) / w
    z_l = va * (1.0 / ea + 1.0 / ta)
    return x, z, x_fx, mixed, x_l, z_fz, z_l


@kernel
def lowest_point_scalar(fx, fz, l0, w, ea, z_b):
    """Altitude of the lowest point of the cable relative to A [m].

    The slope dz/ds = V(s) (1/EA + 1/T(s)) vanishes at s* = L0 - fz/w; when
    0 <= fz <= w L0 the cable sags below both ends and the lowest point is z(s*),
    otherwise it is the lower end point (A at 0, or B at ``z_b``).
    """
    wl = w * l0
    if 0.0 <= fz <= wl:
        va = fz - wl
        ta = math.hypot(fx, va)
        s = l0 - fz / w
        # z(s*) with V(s*) = 0 and T(s*) = fx: (fx - ta)/w = -va^2 / (w (fx + ta)).
        return (fz * s + w * (s * s / 2.0 - l0 * s)) / ea - va * va / (w * (fx + ta))
    return min(0.0, z_b)


@kernel
def max_tension_scalar(fx, fz, l0, w):
    """Largest tension along the cable [N]: at A or at B, since V(s) is monotonic."""
    return max(math.hypot(fx, fz - w * l0), math.hypot(fx, fz))


@kernel
def min_tension_scalar(fx, fz, l0, w):
    """Smallest tension along the cable [N]: fx where V(s) = 0 lies on the cable
    (0 <= fz <= w L0), else the smaller end tension."""
    if 0.0 <= fz <= w * l0:
        return fx
    return min(math.hypot(fx, fz - w * l0), math.hypot(fx, fz))


@kernel
def _closure_many(fx, fz, l0, w, ea, out):
    for k in range(fx.size):
        r = closure_scalar(fx[k], fz[k], l0[k], w[k], ea[k])
        for j in range(7):
            out[j, k] = r[j]


@kernel
def _lowest_many(fx, fz, l0, w, ea, z_b, out):
    for k in range(fx.size):
        out[k] = lowest_point_scalar(fx[k], fz[k], l0[k], w[k], ea[k], z_b[k])


def _flat(*values):
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values))
    # Copies: a broadcast array is a read-only view (per-cable weights, (n,),
    # broadcast against (poses, n)), which the kernels must not be handed.
    return arrays[0].shape, [np.array(a, order="C").ravel() for a in arrays]


def closure(fx, fz, rest_length, w, ea) -> Closure:
    """Closure equations of docs/method.md, section 2 at s = L0, with analytic derivatives.

    Shapes: arrays broadcastable against each other; results have their shape.
    """
    shape, flat = _flat(fx, fz, rest_length, w, ea)
    out = np.empty((7, flat[0].size))
    with np.errstate(all="ignore"):
        _closure_many(*flat, out)
    return Closure(*(row.reshape(shape) for row in out))


def lowest_point(fx, fz, rest_length, w, ea, z_b=None):
    """Altitude of the lowest point of the cable relative to A [m], any shapes.

    ``z_b`` is the altitude of B relative to A when the caller knows it already
    (the IK does: it is the pose's geometry); otherwise it is computed.
    """
    if z_b is None:
        z_b = closure(fx, fz, rest_length, w, ea).z
    shape, flat = _flat(fx, fz, rest_length, w, ea, z_b)
    out = np.empty(flat[0].size)
    _lowest_many(*flat, out)
    return out.reshape(shape)


def tension_at_winch(fx, fz, rest_length, w):
    """Tension at A, sqrt(fx^2 + (fz - w L0)^2) [N]."""
    return np.hypot(fx, np.subtract(fz, np.multiply(w, rest_length)))


def tension_at_platform(fx, fz):
    """Tension at B, sqrt(fx^2 + fz^2) [N]."""
    return np.hypot(fx, fz)


def max_tension(fx, fz, rest_length, w):
    """Largest tension along the cable [N]: at A or at B, since V(s) is monotonic."""
    return np.maximum(tension_at_winch(fx, fz, rest_length, w), tension_at_platform(fx, fz))


def min_tension(fx, fz, rest_length, w):
    """Smallest tension along the cable [N]: fx where V(s) = 0 lies on the cable
    (0 <= fz <= w L0), else the smaller end tension."""
    sags = (np.asarray(fz) >= 0.0) & (np.asarray(fz) <= np.multiply(w, rest_length))
    ends = np.minimum(tension_at_winch(fx, fz, rest_length, w), tension_at_platform(fx, fz))
    return np.where(sags, fx, ends)


def profile(fx, fz, rest_length, w, ea, s):
    """Points (x(s), z(s)) of the cable at unstrained arc coordinates ``s`` [m].

    Scalars for the cable, any shape for ``s``; used for plots and tests.  At
    s = L0 it is :func:`closure`: the arc from A to s is a cable of rest length s
    with the same fx and vertical force V(s) at its end.
    """
    s = np.asarray(s, dtype=float)
    v = fz + w * (s - rest_length)
    c = closure(fx, v, s, w, ea)
    return c.x, c.z
