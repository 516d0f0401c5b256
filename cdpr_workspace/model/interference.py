"""Distances between sagging cables: the geometry of issue 27's interference
condition (docs/method.md, section 12).  Pure core: no ROS.

Each cable is an Irvine catenary in its own vertical plane (section 2): the
point of cable i at unstrained arc coordinate s in [0, L0_i] (0 at the winch
A_i, L0_i at the platform point B_i) is

    P_i(s) = A_i + x_i(s) u_i + z_i(s) e_z,

u_i the horizontal unit vector from A_i towards B_i, (x_i(s), z_i(s)) the
closed-form profile of :func:`.cable.profile`, whose tangent
(fx, V(s)) (1/EA + 1/T(s)), V(s) = fz + w (s - L0), T = |(fx, V)|, comes from
the same closure's derivatives.

The distance between two cables is min |P_i(s) - P_j(t)| over the rectangle
[0, L0_i] x [0, L0_j]: the squared distance is sampled on a coarse grid of
arc coordinates, and each local minimum of the samples brackets a bounded
2-D minimisation (L-BFGS-B with the analytic gradient) in the cell around it;
the smallest of those, and of the four corners, is the answer.  Two curves
that bend slowly (sag of a cable metres long) have few local minima, so a
16 x 16 grid brackets them; the test checks against a dense search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import cable

#: Arc-coordinate samples per cable of the bracketing grid.
SAMPLES = 16
#: Local minima of the grid refined by the 2-D minimisation (smallest first).
CANDIDATES = 4


@dataclass(frozen=True)
class CableCurve:
    """One cable's curve: winch A [m], horizontal unit direction u towards its
    platform point, its forces fx, fz at B [N], rest length L0 [m], weight per
    metre w [N/m] and stiffness EA [N]."""

    winch: np.ndarray
    direction: np.ndarray
    fx: float
    fz: float
    rest_length: float
    w: float
    ea: float

    def at(self, s) -> tuple[np.ndarray, np.ndarray]:
        """(points (k, 3), tangents dP/ds (k, 3)) at unstrained arc coordinates
        ``s`` (k,) [m], from one closure evaluation: the arc from A to s is a
        cable of rest length s with vertical end force V(s) = fz + w (s - L0)
        (cable.profile), so dP/ds = w d/dfz + d/dL0 of that closure."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        c = cable.closure(self.fx, self.fz + self.w * (s - self.rest_length), s, self.w, self.ea)
        u = np.array([self.direction[0], self.direction[1], 0.0])
        up = np.array([0.0, 0.0, 1.0])
        points = self.winch + np.outer(c.x, u) + np.outer(c.z, up)
        tangents = np.outer(self.w * c.x_fz + c.x_l, u) + np.outer(self.w * c.z_fz + c.z_l, up)
        return points, tangents

    def points(self, s) -> np.ndarray:
        """(k, 3) points at unstrained arc coordinates ``s`` (k,) [m]."""
        return self.at(s)[0]

    def tangents(self, s) -> np.ndarray:
        """(k, 3) dP/ds at ``s`` (k,)."""
        return self.at(s)[1]


def cable_curves(robot, position, rotation, y) -> list[CableCurve]:
    """The curves of a pose's cables: G at ``position`` [m], ``rotation`` (3, 3),
    ``y`` (n, 3) the IK solution (fx, fz, L0 per cable)."""
    b = np.asarray(position, dtype=float) + robot.attachments @ np.asarray(rotation, dtype=float).T  # (n, 3)
    w, ea = robot.cable_weights, robot.stiffnesses
    curves = []
    for i in range(robot.n_cables):
        horizontal = (b[i] - robot.winches[i])[:2]
        u = horizontal / np.linalg.norm(horizontal)
        curves.append(CableCurve(robot.winches[i].copy(), u, float(y[i, 0]), float(y[i, 1]), float(y[i, 2]),
                                 float(w[i]), float(ea[i])))
    return curves


@dataclass(frozen=True)
class Closest:
    """The closest points of two cables: their ``distance`` [m], the arc
    coordinates ``s``, ``t`` [m] (from each winch) and the points themselves."""

    distance: float
    s: float
    t: float
    point_a: np.ndarray
    point_b: np.ndarray


def closest_points(a: CableCurve, b: CableCurve, samples: int = SAMPLES) -> Closest:
    """The closest points of cables ``a`` and ``b`` (module docstring)."""
    from scipy.optimize import minimize

    s_grid = np.linspace(0.0, a.rest_length, samples)
    t_grid = np.linspace(0.0, b.rest_length, samples)
    pa, pb = a.points(s_grid), b.points(t_grid)
    d2 = ((pa[:, None, :] - pb[None, :, :]) ** 2).sum(axis=2)
    padded = np.pad(d2, 1, constant_values=np.inf)
    centre = padded[1:-1, 1:-1]
    local = np.ones_like(d2, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                local &= centre <= padded[1 + di:samples + 1 + di, 1 + dj:samples + 1 + dj]
    order = np.argsort(np.where(local, d2, np.inf), axis=None)[:CANDIDATES]

    def squared(q):
        (p, dp), (r, dr) = a.at(q[0]), b.at(q[1])
        d = p[0] - r[0]
        return float(d @ d), np.array([2.0 * d @ dp[0], -2.0 * d @ dr[0]])

    best = (np.inf, 0.0, 0.0)
    for flat in order:
        i, j = np.unravel_index(flat, d2.shape)
        if not np.isfinite(d2[i, j]):
            break
        bounds = [(s_grid[max(i - 1, 0)], s_grid[min(i + 1, samples - 1)]),
                  (t_grid[max(j - 1, 0)], t_grid[min(j + 1, samples - 1)])]
        found = minimize(squared, [s_grid[i], t_grid[j]], jac=True, method="L-BFGS-B", bounds=bounds,
                         options={"ftol": 1e-15, "gtol": 1e-14, "maxiter": 200})
        value = min(float(found.fun), float(d2[i, j]))
        q = found.x if found.fun <= d2[i, j] else (s_grid[i], t_grid[j])
        if value < best[0]:
            best = (value, float(q[0]), float(q[1]))
    _, s, t = best
    point_a, point_b = a.points(s)[0], b.points(t)[0]
    return Closest(float(np.linalg.norm(point_a - point_b)), s, t, point_a, point_b)
