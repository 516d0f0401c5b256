"""Certified IK solutions of a crane (3 to 5 cables; docs/method.md, sections 7
and 11): Kantorovich's theorem (certify.kantorovich) on the crane's square system.

Its 2n + 6 unknowns are the 3n scaled cable unknowns (fx / s_i, fz / s_i,
L0 / L; s_i = min(F, fx_i), :func:`unknown_scales`) and the 6 - n free angles
(kinematics.crane; radians, unscaled), its equations the 2n closures (/ L) and
the 6 equilibrium rows (/ F, / M).  The chords (x_b,
z_b) and the wrench columns move with the free angles, so beyond the
six-cable case

- J(u0) has angle columns: -d(x_b, z_b)/da in the closure rows, and
  sum_i (dm_fx/da fx_i + dm_fz/da fz_i) in the equilibrium rows;
- the Lipschitz bound of J over the ball adds, per closure row, the angles'
  second derivatives of its chord and, per equilibrium row, the mixed
  derivatives dm/da (twice: H is symmetric) and sum_i (d2m/da2 fx_i + ...)
  with the forces over the ball.

The geometry and its angle derivatives are sympy's (formulas.geometry_functions),
evaluated in ball arithmetic with the free angles as balls: unlike the
six-cable certificate, which takes the pose's geometry as computed in double
precision, the crane's chords are enclosed too.
"""

from __future__ import annotations

import numpy as np

from ..kinematics.ik import Scales
from ..model.robot import Robot
from .formulas import closure_functions, geometry_functions
from .kantorovich import Certificate, cable_balls, force_scales, hessian_blocks, kantorovich

#: Positions in formulas.geometry_functions' 14 values.
X_B, Z_B, M_FX, M_FZ = 0, 1, 2, 8


def geometry_balls(robot: Robot, position, rpy, radius: float) -> list:
    """Per cable, (values, firsts, seconds) of the geometry with the free
    angles as balls of ``radius`` [rad] about ``rpy``."""
    from flint import arb

    values, firsts, seconds = geometry_functions()
    free = robot.free_angles
    angles = [arb(float(rpy[a]), radius if a in free else 0.0) for a in range(3)]
    g = [arb(float(v)) for v in position]
    out = []
    for winch, b in zip(robot.winches, robot.attachments):
        args = (*angles, *g, *(arb(float(v)) for v in winch), *(arb(float(v)) for v in b))
        out.append((values(*args), firsts(*args), seconds(*args)))
    return out


def certify_crane(robot: Robot, position, y0: np.ndarray) -> Certificate:
    """Kantorovich's certificate of a crane's IK solution ``y0`` (n + 1, 3: the
    cables' (fx, fz, L0), then the orientation row (roll, pitch, yaw) [rad]) at
    G = ``position`` [m] (module docstring)."""
    return kantorovich(*crane_system(robot, position, y0))


def unknown_scales(robot: Robot, y0: np.ndarray) -> np.ndarray:
    """The scales of the crane certificate's 2n + 6 unknowns, in their order:
    per cable (s_i, s_i, L) (kantorovich.force_scales: s_i = min(F, fx_i)), then
    1 rad per free angle."""
    n = robot.n_cables
    y0 = np.asarray(y0, dtype=float)
    force = force_scales(robot, y0[:n])
    return np.r_[np.c_[force, force, np.full(n, Scales.of(robot).length)].ravel(), np.ones(len(robot.free_angles))]


def crane_system(robot: Robot, position, y0: np.ndarray):
    """(J(u0), G(u0), lipschitz) of the crane's scaled square system at ``y0``
    (certify_crane): arb_mat of (2n + 6) x (2n + 6) and (2n + 6) x 1, unknowns in
    the order (fx, fz, L0) per cable then the free angles, and the function of
    the radius bounding J's Lipschitz constant over that ball (inf where the
    ball leaves fx > 0, L0 > 0)."""
    from flint import arb, arb_mat

    _, values, gradients, hessians = closure_functions()
    n, free = robot.n_cables, robot.free_angles
    y0 = np.asarray(y0, dtype=float)
    cables, rpy = y0[:n], y0[n]
    scales = Scales.of(robot)
    l_s, m_s, f_s = arb(scales.length), arb(scales.moment), arb(scales.force)
    w, ea = cable_balls(robot)
    force_scales = unknown_scales(robot, y0)[0:3 * n:3]
    cols = [[arb(float(v)), arb(float(v)), l_s] for v in force_scales]
    rows = [f_s] * 3 + [m_s] * 3
    size = 3 * n + len(free)

    g = arb_mat(size, 1)
    jac = arb_mat(size, size)
    geo = geometry_balls(robot, position, rpy, 0.0)
    forces = [(arb(float(fx)), arb(float(fz))) for fx, fz, _ in cables]
    for i, (value, first, _) in enumerate(geo):
        fx, fz = forces[i]
        x, z = values(fx, fz, arb(float(cables[i, 2])), w[i], ea[i])
        g[2 * i, 0] = (x - value[X_B]) / l_s
        g[2 * i + 1, 0] = (z - value[Z_B]) / l_s
        grad = gradients(fx, fz, arb(float(cables[i, 2])), w[i], ea[i])
        for r, chord in enumerate((X_B, Z_B)):
            for j in range(3):
                jac[2 * i + r, 3 * i + j] = grad[r][j] * cols[i][j] / l_s
            for c, a in enumerate(free):
                jac[2 * i + r, 3 * n + c] = -first[a][chord] / l_s
    for k in range(6):
        total = arb(-robot.platform_weight) if k == 2 else arb(0)
        for i, (value, _, _) in enumerate(geo):
            total += value[M_FX + k] * forces[i][0] + value[M_FZ + k] * forces[i][1]
            jac[2 * n + k, 3 * i] = value[M_FX + k] * cols[i][0] / rows[k]
            jac[2 * n + k, 3 * i + 1] = value[M_FZ + k] * cols[i][0] / rows[k]
        for c, a in enumerate(free):
            jac[2 * n + k, 3 * n + c] = sum((first[a][M_FX + k] * fx + first[a][M_FZ + k] * fz
                                             for (_, first, _), (fx, fz) in zip(geo, forces)), arb(0)) / rows[k]
        g[2 * n + k, 0] = total / rows[k]

    def lipschitz(radius: float) -> float:
        blocks = []
        for i in range(n):
            block = hessian_blocks(arb, hessians, cables[i:i + 1], cols[i], l_s, w[i:i + 1], ea[i:i + 1], radius)
            if block is None:
                return np.inf
            blocks += block
        ball = geometry_balls(robot, position, rpy, radius)
        bounds = []
        for block, (_, _, second) in zip(blocks, ball):
            for r, chord in enumerate((X_B, Z_B)):
                s = sum((abs(v) for line in block[r] for v in line), arb(0))
                s += sum((abs(second(a, b)[chord]) for a in free for b in free), arb(0)) / l_s
                bounds.append(s)
        spread = [(arb(float(fx), radius * float(v)), arb(float(fz), radius * float(v)))
                  for (fx, fz, _), v in zip(cables, force_scales)]
        for k in range(6):
            s = 2 * sum(((abs(first[a][M_FX + k]) + abs(first[a][M_FZ + k])) * col[0]
                         for (_, first, _), col in zip(ball, cols) for a in free), arb(0)) / rows[k]
            for a in free:
                for b in free:
                    s += abs(sum((second(a, b)[M_FX + k] * fx + second(a, b)[M_FZ + k] * fz
                                  for (_, _, second), (fx, fz) in zip(ball, spread)), arb(0))) / rows[k]
            bounds.append(s)
        worst = max(float(b.upper()) for b in bounds)
        return worst if np.isfinite(worst) else np.inf

    return jac, g, lipschitz
