"""The IK solution a certified cell encloses at one of its poses, solved apart
from the project's Newton: MINPACK (scipy's hybrid Powell) on the numpy
residual of the 2n + 6 equations (ik.residual), and for a redundant robot
(n > 6) on the cell's slice of the family, whose directions come from scipy's
null_space of the Jacobian at the centre."""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space
from scipy.optimize import root

from cdpr_workspace.kinematics import ik


def unknown_scales(robot) -> np.ndarray:
    """(3n,) the cell test's scales of (fx, fz, L0) per cable: F, F, L."""
    s = ik.Scales.of(robot)
    return np.tile([s.force, s.force, s.length], robot.n_cables)


def scaled_system(robot, position, u, col):
    """(G(u), J(u)) of the 2n + 6 equations in scaled unknowns ``u`` (``col``
    their scales), numpy."""
    s = ik.Scales.of(robot)
    y = (u * col).reshape(1, robot.n_cables, 3)
    geometry = ik.pose_geometry(robot, [position], np.eye(3))
    closure, eq = ik.residual(robot, geometry, y)
    rows = np.r_[np.full(2 * robot.n_cables, s.length), np.full(3, s.force), np.full(3, s.moment)]
    return np.r_[closure[0].ravel(), eq[0]] / rows, ik.jacobian(robot, geometry, y)[0] * col[None, :] / rows[:, None]


def independent_solve(robot, position, guess: np.ndarray, basis: np.ndarray | None = None) -> np.ndarray:
    """Scaled unknowns (3n,) solving the equations at ``position`` from
    ``guess``; with ``basis`` (3n, n - 6), on the slice basis^T (u - guess) = 0."""
    col = unknown_scales(robot)

    def g(u):
        residual = scaled_system(robot, position, u, col)[0]
        return residual if basis is None else np.r_[residual, basis.T @ (u - guess)]

    found = root(g, guess, method="hybr", options={"xtol": 1e-14})
    assert np.max(np.abs(g(found.x))) < 1e-11  # (MINPACK may report its xtol as unreachable)
    return found.x


def cell_member(robot, cert, position) -> np.ndarray:
    """The solution (n, 3) [N, N, m] the certified cell ``cert`` encloses at
    ``position`` (x, y, z) of it, from its predictor u0 + S xi."""
    col = unknown_scales(robot)
    xi = np.asarray(position, dtype=float)[:2] - np.asarray(cert.centre)
    guess = cert.u0 + cert.tangent @ xi
    basis = None
    if robot.n_cables > 6:
        centre = [*cert.centre, float(position[2])]
        basis = null_space(scaled_system(robot, centre, cert.u0, col)[1])
    return (independent_solve(robot, position, guess, basis) * col).reshape(-1, 3)
