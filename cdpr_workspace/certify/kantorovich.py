"""Kantorovich's theorem in ball arithmetic (docs/method.md, section 7): the
test of one computed solution u0 of a square scaled system G(u) = 0, from
J(u0) and G(u0) as python-flint arb matrices and an upper bound gamma of J's
Lipschitz constant over a ball about u0 (infinity norm).

beta >= ||J(u0)^-1|| and eta >= ||J(u0)^-1 G(u0)|| come from a ball-arithmetic
inverse; h = beta gamma eta.  When h <= 1/2 the system has a solution within
r0 = (1 - sqrt(1 - 2h)) / (beta gamma) of u0 and no other within
r1 = min(R, (1 + sqrt(1 - 2h)) / (beta gamma)), R the ball's radius: the
largest of RADII (and finally 2.5 eta) for which the test passes.  The systems
are certify.poses' (6 to 12 cables) and certify.crane's (3 to 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.ik import Scales
from ..model.robot import Robot

#: Trial radii of the uniqueness ball, in scaled unknowns (largest first).
RADII = tuple(10.0 ** -k for k in range(2, 9))


@dataclass(frozen=True)
class Certificate:
    """Kantorovich's numbers at one solution (scaled, infinity norm):
    ``certified`` when h <= 1/2 (upper bound); then a unique solution lies within
    ``r0`` of the computed one and no other within ``r1``; nan otherwise."""

    h: float
    r0: float
    r1: float
    beta: float
    eta: float
    gamma: float
    #: (lower, upper) bounds of the stability margin over the solutions within
    #: r0 (certify.stiffness), when a section with stability asked for them.
    stability: tuple[float, float] | None = None

    @property
    def certified(self) -> bool:
        return bool(self.h <= 0.5)

    @property
    def stable(self) -> bool | None:
        """True: every enclosed solution is a stable equilibrium; False: none
        is; None: undecided or not asked."""
        if self.stability is None:
            return None
        return True if self.stability[1] < 0.0 else (False if self.stability[0] > 0.0 else None)

    def as_dict(self) -> dict:
        def number(v):
            return float(v) if np.isfinite(v) else None

        out = {"h": number(self.h), "r0": number(self.r0), "r1": number(self.r1), "certified": self.certified}
        if self.stability is not None:
            out["stability_margin"] = [number(v) for v in self.stability]
            out["stable"] = self.stable
        return out


def _norm(matrix) -> float:
    """Upper bound of the infinity norm of an arb_mat."""
    from flint import arb

    return float(max(sum((abs(matrix[r, c]) for c in range(matrix.ncols())), arb(0)).upper()
                     for r in range(matrix.nrows())))


def kantorovich(jac, g, lipschitz) -> Certificate:
    """The certificate from J(u0) and G(u0) (arb_mat, scaled) and
    ``lipschitz(radius)``, an upper bound of J's Lipschitz constant over the
    ball of that radius about u0 (module docstring)."""
    from flint import arb

    try:
        inverse = jac.inv()
    except ZeroDivisionError:  # J(u0) singular within its enclosure
        return Certificate(np.inf, np.nan, np.nan, np.inf, np.nan, np.nan)
    beta = _norm(inverse)
    eta = _norm(inverse * g)

    best = Certificate(np.inf, np.nan, np.nan, beta, eta, np.inf)
    for radius in RADII + (2.5 * eta,):
        gamma = lipschitz(radius)
        h = float((arb(beta) * arb(gamma) * arb(eta)).upper()) if np.isfinite(gamma) else np.inf
        if h <= 0.5:
            bg = arb(beta) * arb(gamma)  # a ball: the radii below are bounds, not roundings
            root = (1 - 2 * arb(h)).sqrt()
            r0 = float(((1 - root) / bg).upper()) if gamma > 0 else eta
            r1 = min(radius, float(((1 + root) / bg).lower())) if gamma > 0 else radius
            if r0 <= radius:
                return Certificate(h, r0, r1, beta, eta, gamma)
        if h < best.h:
            best = Certificate(h, np.nan, np.nan, beta, eta, gamma)
    return best


def hessian_blocks(arb, hessians, y0, col, l_s, w, ea, radius: float):
    """Per cable, the scaled second derivatives of its two closure rows (2 x 3 x 3
    balls) enclosed over the ball of ``radius`` (scaled unknowns, infinity norm)
    about y0 (``col``: the unknowns' scales; ``w``, ``ea``: the cables' weights
    and stiffnesses, balls); None when the ball reaches fx <= 0 or L0 <= 0 or
    a derivative has no finite enclosure there."""
    blocks = []
    for i in range(len(y0)):
        balls = []
        for j in range(3):
            half = radius * float(col[j].mid())
            if j != 1 and y0[i, j] - half <= 0.0:
                return None
            balls.append(arb(float(y0[i, j]), half))
        try:
            hess = hessians(*balls, w[i], ea[i])
        except (ZeroDivisionError, ValueError):
            return None
        blocks.append([[[hess[r][j][k] * col[j] * col[k] / l_s for k in range(3)] for j in range(3)]
                       for r in range(2)])
    return blocks


def cable_balls(robot: Robot) -> tuple[list, list]:
    """Each cable's weight per length [N/m] and stiffness EA [N], as python-flint
    balls (every certificate's closure takes cable i's own)."""
    from flint import arb

    return [arb(float(v)) for v in robot.cable_weights], [arb(float(v)) for v in robot.stiffnesses]


def force_scales(robot: Robot, cables: np.ndarray) -> np.ndarray:
    """(n,) scale [N] of each cable's two force unknowns: s_i = min(F, fx_i), F
    the platform weight.  Near a slack cable (fx of a few newtons under
    F = 981 N) the closure's second derivatives grow as 1 / fx^2; scaled by
    F alone that cable made the Lipschitz bound of the whole system 1e6 to 1e7
    and h above 1/2 (docs/method.md, section 7)."""
    return np.minimum(Scales.of(robot).force, np.asarray(cables, dtype=float)[:, 0])
