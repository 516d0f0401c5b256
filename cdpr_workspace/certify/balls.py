"""Ball-arithmetic pieces shared by the cell test (krawczyk.py) and the margin
bounds (bounds.py): outward-rounded ends of python-flint's arb balls, and the
geometry of the cables over a set of horizontal positions."""

from __future__ import annotations

import math

import numpy as np

from ..model.robot import Robot


def up(value) -> float:
    """An upper bound of an arb as a float (rounded outward)."""
    return float(np.nextafter(float(value.upper()), math.inf))


def down(value) -> float:
    """A lower bound of an arb as a float (rounded outward)."""
    return float(np.nextafter(float(value.lower()), -math.inf))


def ends(value) -> tuple[float, float]:
    """(down, up) of an arb; an indeterminate ball (nan, e.g. a division by an
    interval through 0) bounds nothing: (-inf, inf)."""
    low, high = down(value), up(value)
    return (-math.inf, math.inf) if math.isnan(low) or math.isnan(high) else (low, high)


def meet(a, b):
    """The intersection of two enclosures (arb balls) of one value; one that
    is not finite (an interval divisor holding 0 gives nan) gives way to the
    other."""
    return a.intersection(b) if a.is_finite() and b.is_finite() else (a if a.is_finite() else b)


def interval(lower: float, upper: float):
    """The arb ball holding [lower, upper]."""
    from flint import arb

    return arb(float(lower)).union(arb(float(upper)))


class Geometry:
    """Per cable, in ball arithmetic over a set of horizontal positions: the
    chord rho, the unit vector u, du_a/dp_b and d2u_a/dp_b dp_c."""

    def __init__(self, robot: Robot, lever: np.ndarray, px, py):
        from flint import arb

        one, zero = arb(1), arb(0)
        delta = (lambda a, b: one if a == b else zero)
        self.rho, self.u, self.du, self.ddu = [], [], [], []
        for i in range(robot.n_cables):
            d = (px + arb(float(lever[i, 0])) - arb(float(robot.winches[i, 0])),
                 py + arb(float(lever[i, 1])) - arb(float(robot.winches[i, 1])))
            rho = (d[0] * d[0] + d[1] * d[1]).sqrt()
            u = (d[0] / rho, d[1] / rho)
            self.rho.append(rho)
            self.u.append(u)
            self.du.append([[(delta(a, b) - u[a] * u[b]) / rho for b in range(2)] for a in range(2)])
            self.ddu.append([[[(3 * u[a] * u[b] * u[c] - delta(a, b) * u[c] - delta(a, c) * u[b] - delta(b, c) * u[a])
                               / (rho * rho) for c in range(2)] for b in range(2)] for a in range(2)])

    def fx_column(self, lever_maps, vectors):
        """Rows 0..5 (force, moment) of each cable's fx column for the horizontal
        vectors ``vectors[i]`` (u, or one of its derivatives)."""
        return [[lever_maps[i][k][0] * vectors[i][0] + lever_maps[i][k][1] * vectors[i][1] for i in range(len(vectors))]
                for k in range(6)]


def lever_map(lever_i):
    """The fx column of the wrench is this 6 x 2 map of the cable's horizontal
    unit vector: -(u, r x u) with u = (ux, uy, 0) (ik.wrench_columns)."""
    from flint import arb

    rx, ry, rz = (arb(float(v)) for v in lever_i)
    z, one = arb(0), arb(1)
    return [[-one, z], [z, -one], [z, z], [z, rz], [-rz, z], [ry, -rx]]
