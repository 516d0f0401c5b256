"""Certified cells of a cross-section: a parametric Krawczyk test over a square of
poses, in ball arithmetic (docs/method.md, section 7).

A cell is the square of half-width h about a pose p0 = (x0, y0) at the section's
altitude and orientation; xi = p - p0 ranges over Xi = [-h, h]^2.  From the IK
solution u0 at p0 (scaled unknowns u = (fx / F, fz / F, L0 / L) per cable, the
scaled equations G of certify.py) and the branch's tangent S = -J0^-1 G_p (a
float 18 x 2 matrix, any value is valid), the solution at p is sought as

    u(p) = u0 + S xi + v,   v in V = [-r, r]  (18 radii).

With Phi(v, xi) = G(u0 + S xi + v, p0 + xi) and a float approximate inverse A of
J0 = G_u(u0, p0), the Krawczyk operator is

    K = -A Phi(0, Xi) + (I - A Phi_v(V, Xi)) V.

When K lies inside the interior of V (every component, upper bounds), every pose
of the cell has exactly one solution with v in V (Krawczyk, Neumaier's parametric
form).  The two enclosures keep the signs that make the test tight:

- A Phi(0, Xi) by a second-order Taylor form in xi: A G(u0, p0) + (A D) xi +
  1/2 xi^T (A Phi_xixi) xi, D = J0 S + G_p (close to 0 by the choice of S), the
  second derivatives (closure Hessians along S, the chords' curvature, the
  wrench matrix's first and second derivatives times the forces) enclosed over
  the cell and the predictor's box u0 + S Xi;
- A Phi_v by a mean-value form along the branch: A J0 + (A P_x) xi_x +
  (A P_y) xi_y + A Q_V, P_a the derivative of the Jacobian along the tangent
  (closure Hessians times S_a, the wrench rows' derivative in p_a) and Q_V the
  closure Hessians times V, all over the cell's box.

The radii start at twice the bound of |A Phi(0, Xi)| and are inflated by 1.5 up
to :data:`ITERATIONS` times.  Every quantity, geometry included, is a ball of
python-flint's arb (outward rounding); only A and S are floats, which the
theorem allows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..kinematics.ik import Scales, newton, pose_geometry
from ..model.conditions import MARGIN_CODES, Limits, limits_vector
from ..model.pose import rpy_to_matrix
from ..model.robot import N_CABLES, Robot
from .poses import certify, closure_functions, stop_reason

#: Krawczyk iterations (radius inflations) per cell: on MARIONET-CRANE every
#: success came at the first or second (150 random poses, 3 half-widths).
ITERATIONS = 3
#: Inflation factor of the radii between iterations.
INFLATION = 1.5
#: A certified cell's solution is then shown unique over a box this many times
#: wider, when the test allows (for the continuity of neighbouring cells).
UNIQUE = 2.0


def _up(value) -> float:
    """An upper bound of an arb as a float (rounded outward)."""
    return float(np.nextafter(float(value.upper()), math.inf))


def _down(value) -> float:
    return float(np.nextafter(float(value.lower()), -math.inf))


def _ends(value) -> tuple[float, float]:
    """(_down, _up) of an arb; an indeterminate ball (nan, e.g. a division by an
    interval through 0) bounds nothing: (-inf, inf)."""
    low, high = _down(value), _up(value)
    return (-math.inf, math.inf) if math.isnan(low) or math.isnan(high) else (low, high)


@dataclass(frozen=True)
class CellCertificate:
    """The Krawczyk test of one cell.  ``certified``: every pose p of the cell has
    exactly one solution u = u0 + S (p - p0) + v with |v| <= ``radius``
    (componentwise, scaled unknowns); ``box`` = (lower, upper) (6, 3) physical
    bounds (fx, fz [N], L0 [m]) of every such solution over the cell;
    ``contraction`` = max |K| / r (< 1 when certified)."""

    centre: tuple[float, float]
    half_width: float
    certified: bool
    u0: np.ndarray
    tangent: np.ndarray
    radius: np.ndarray
    box: tuple[np.ndarray, np.ndarray] | None
    contraction: float
    #: |v| bounds (18,) of the solution (the Krawczyk image, inside ``radius``).
    enclosure: np.ndarray | None = None
    #: Radii (18,) within which the solution is unique (``radius`` or wider).
    unique_radius: np.ndarray | None = None
    #: Krawczyk iterations (trial radii) used.
    iterations: int = 0


class _Geometry:
    """Per cable, in ball arithmetic over a set of horizontal positions: the
    chord rho, the unit vector u, du_a/dp_b and d2u_a/dp_b dp_c."""

    def __init__(self, robot: Robot, lever: np.ndarray, px, py):
        from flint import arb

        one, zero = arb(1), arb(0)
        delta = (lambda a, b: one if a == b else zero)
        self.rho, self.u, self.du, self.ddu = [], [], [], []
        for i in range(N_CABLES):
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
        return [[lever_maps[i][k][0] * vectors[i][0] + lever_maps[i][k][1] * vectors[i][1] for i in range(N_CABLES)]
                for k in range(6)]


def _lever_map(lever_i):
    """The fx column of the wrench is this 6 x 2 map of the cable's horizontal
    unit vector: -(u, r x u) with u = (ux, uy, 0) (ik.wrench_columns)."""
    from flint import arb

    rx, ry, rz = (arb(float(v)) for v in lever_i)
    z, one = arb(0), arb(1)
    return [[-one, z], [z, -one], [z, z], [z, rz], [-rz, z], [ry, -rx]]


def _hessian_enclosure(hessians, box, at_centre, third, moves, w, ea):
    """The closure Hessians (2 x 3 x 3) over ``box`` (fx, fz, L0 balls about a
    centre c where they are ``at_centre``), the intersection of their direct
    enclosure and the centred form H(c) + sum_m T_m (u - c)_m, with ``third``
    the third derivatives T enclosed over the box (or a box holding it).

    ``moves`` = (a, b, v): u - c = a xi_x + b xi_y + v, with a, b (3,) real
    directions (the tangent's) and xi_x, xi_y, v (3,) balls; the centred form is
    taken as (sum_m T_m a_m) xi_x + (sum_m T_m b_m) xi_y + sum_m T_m v_m, which
    keeps the three unknowns moving together along the tangent (an interval per
    unknown would let each move alone).  On small boxes it is much narrower than
    the direct enclosure, which loses the dependencies of the Irvine formulas."""
    from flint import arb

    direct = hessians(*box, w, ea)
    (a, b, v), (xi_x, xi_y) = moves
    out = []
    for r in range(2):
        plane = []
        for j in range(3):
            line = []
            for k in range(3):
                t = third[r][j][k]
                along_x = sum((t[m] * a[m] for m in range(3)), arb(0))
                along_y = sum((t[m] * b[m] for m in range(3)), arb(0))
                centred = (at_centre[r][j][k] + along_x * xi_x + along_y * xi_y
                           + sum((t[m] * v[m] for m in range(3)), arb(0)))
                d = direct[r][j][k]
                # Either may be unbounded on a wide box (an interval divisor
                # holding 0 gives nan): keep the one that is finite.
                line.append(d.intersection(centred) if d.is_finite() and centred.is_finite()
                            else (d if d.is_finite() else centred))
            plane.append(line)
        out.append(plane)
    return out


def certify_cell(robot: Robot, position, rotation, y0: np.ndarray, half_width: float) -> CellCertificate:
    """The parametric Krawczyk test (module docstring) of the square cell of
    ``half_width`` [m] about ``position`` (x, y, z) [m], with the platform's
    ``rotation`` (3 x 3), from the IK solution ``y0`` (6, 3) at its centre."""
    from flint import arb, arb_mat

    _, values, gradients, hessians, thirds = closure_functions(third=True, fast=True)
    one_sign = closure_functions(third=True, same_sign=True, fast=True)
    scales = Scales.of(robot)
    f_s, l_s, m_s = arb(scales.force), arb(scales.length), arb(scales.moment)
    col = (f_s, f_s, l_s)
    col_f = np.array([scales.force, scales.force, scales.length])
    row = (f_s, f_s, f_s, m_s, m_s, m_s)
    w, ea = arb(robot.cable_weight), arb(robot.stiffness)
    position = np.asarray(position, dtype=float)
    lever = (np.asarray(rotation, dtype=float) @ robot.attachments.T).T
    maps = [_lever_map(lever[i]) for i in range(N_CABLES)]
    z_b = [arb(float(position[2])) + arb(float(lever[i, 2])) - arb(float(robot.winches[i, 2])) for i in range(N_CABLES)]
    # fz columns of the wrench: (0, 0, -1, -ry, rx, 0), constant
    fz_col = [[arb(v) for v in (0.0, 0.0, -1.0, -float(lever[i, 1]), float(lever[i, 0]), 0.0)] for i in range(N_CABLES)]
    y0 = np.asarray(y0, dtype=float)
    u0 = (y0 / col_f).ravel()
    hw = float(half_width)
    xi = (arb(0, hw), arb(0, hw))

    def failed(contraction=math.inf, tangent=np.zeros((18, 2)), iterations=0):
        return CellCertificate((float(position[0]), float(position[1])), hw, False, u0, tangent,
                               np.full(18, np.nan), None, contraction, iterations=iterations)

    at = _Geometry(robot, lever, arb(float(position[0])), arb(float(position[1])))
    cell = _Geometry(robot, lever, arb(float(position[0]), hw), arb(float(position[1]), hw))
    if any(r.lower() <= 0 for r in cell.rho):
        return failed()

    # G(u0, p0) and J0 = G_u(u0, p0), scaled.
    g0 = arb_mat(18, 1)
    j0 = arb_mat(18, 18)
    m0 = at.fx_column(maps, at.u)
    for i in range(N_CABLES):
        b = [arb(float(v)) for v in y0[i]]
        x, z = values(*b, w, ea)
        g0[2 * i, 0] = (x - at.rho[i]) / l_s
        g0[2 * i + 1, 0] = (z - z_b[i]) / l_s
        grad = gradients(*b, w, ea)
        for r in range(2):
            for j in range(3):
                j0[2 * i + r, 3 * i + j] = grad[r][j] * col[j] / l_s
    for k in range(6):
        total = arb(-robot.platform_weight) if k == 2 else arb(0)
        for i in range(N_CABLES):
            total += m0[k][i] * arb(float(y0[i, 0])) + fz_col[i][k] * arb(float(y0[i, 1]))
            j0[12 + k, 3 * i] = m0[k][i] * f_s / row[k]
            j0[12 + k, 3 * i + 1] = fz_col[i][k] * f_s / row[k]
        g0[12 + k, 0] = total / row[k]
    # G_p(u0, p0): closure rows -d rho / dp = -u; wrench rows (d fx column / dp) fx.
    g_p = arb_mat(18, 2)
    for a in range(2):
        m_a = at.fx_column(maps, [[at.du[i][0][a], at.du[i][1][a]] for i in range(N_CABLES)])
        for i in range(N_CABLES):
            g_p[2 * i, a] = -at.u[i][a] / l_s
        for k in range(6):
            g_p[12 + k, a] = sum((m_a[k][i] * arb(float(y0[i, 0])) for i in range(N_CABLES)), arb(0)) / row[k]
    j0_f = np.array([[float(j0[r, c].mid()) for c in range(18)] for r in range(18)])
    try:
        a_f = np.linalg.inv(j0_f)
    except np.linalg.LinAlgError:
        return failed()
    tangent = -a_f @ np.array([[float(g_p[r, c].mid()) for c in range(2)] for r in range(18)])
    if not (np.all(np.isfinite(a_f)) and np.all(np.isfinite(tangent))):
        return failed()
    a = arb_mat(a_f.tolist())
    s = [[arb(float(tangent[m, c])) for c in range(2)] for m in range(18)]
    d = j0 * arb_mat(tangent.tolist()) + g_p

    def box_of(radius):
        return [arb(float(u0[m])) + s[m][0] * xi[0] + s[m][1] * xi[1] + arb(0, float(radius[m])) for m in range(18)]

    centres = [[arb(float(v)) for v in y0[i]] for i in range(N_CABLES)]
    at_centres = [hessians(*c, w, ea) for c in centres]
    third_cache: dict = {}  # per cable, the third derivatives over the current wider box

    def hessians_over(radius, wider=None):
        """Scaled closure Hessians per cable over the box of ``radius``, with
        third derivatives enclosed over the box of radii ``wider`` (holding it;
        default: the box itself); None where the box reaches fx <= 0 or L0 <= 0
        or an enclosure is not finite."""
        box = box_of(radius)
        outer_box = box if wider is None else box_of(wider)
        out = []
        for i in range(N_CABLES):
            phys = [box[3 * i + j] * col[j] for j in range(3)]
            outer = [outer_box[3 * i + j] * col[j] for j in range(3)]
            if outer[0].lower() <= 0 or outer[2].lower() <= 0:
                return None
            form_h, form_t = hessians, thirds
            va = outer[1] - w * outer[2]
            if (outer[1] < 0 and va < 0) or (outer[1] > 0 and va > 0):  # x without the asinh difference
                form_h, form_t = one_sign[3], one_sign[4]
            moves = ([s[3 * i + j][0] * col[j] for j in range(3)], [s[3 * i + j][1] * col[j] for j in range(3)],
                     [arb(0, float(radius[3 * i + j])) * col[j] for j in range(3)])
            try:
                if wider is None or i not in third_cache:
                    third_cache[i] = form_t(*outer, w, ea)
                h = _hessian_enclosure(form_h, phys, at_centres[i], third_cache[i], (moves, xi), w, ea)
            except (ZeroDivisionError, ValueError):
                return None
            block = [[[h[r][j][k] * col[j] * col[k] / l_s for k in range(3)] for j in range(3)] for r in range(2)]
            if not all(v.is_finite() for plane in block for line in plane for v in line):
                return None
            out.append(block)
        return out

    # A Phi(0, Xi): second-order Taylor form in xi over the predictor's box.
    box0 = box_of(np.zeros(18))
    h0 = hessians_over(np.zeros(18))
    if h0 is None:
        return failed(tangent=tangent)
    m_cell = [cell.fx_column(maps, [[cell.du[i][0][c], cell.du[i][1][c]] for i in range(N_CABLES)]) for c in range(2)]
    second = {}
    for p_a, p_b in ((0, 0), (0, 1), (1, 1)):
        v = arb_mat(18, 1)
        m_ab = cell.fx_column(maps, [[cell.ddu[i][0][p_a][p_b], cell.ddu[i][1][p_a][p_b]] for i in range(N_CABLES)])
        for i in range(N_CABLES):
            for r in range(2):
                total = arb(0)
                for j in range(3):
                    for k in range(3):
                        total += h0[i][r][j][k] * s[3 * i + j][p_a] * s[3 * i + k][p_b]
                if r == 0:  # minus the chord's second derivative
                    total -= ((1 if p_a == p_b else 0) - cell.u[i][p_a] * cell.u[i][p_b]) / cell.rho[i] / l_s
                v[2 * i + r, 0] = total
        for k in range(6):
            total = arb(0)
            for i in range(N_CABLES):
                total += (m_ab[k][i] * box0[3 * i]
                          + m_cell[p_a][k][i] * s[3 * i][p_b] + m_cell[p_b][k][i] * s[3 * i][p_a]) * f_s
            v[12 + k, 0] = total / row[k]
        second[(p_a, p_b)] = a * v
    square = arb(0).union(arb(hw) ** 2)
    cross = arb(0, 1) * arb(hw) ** 2
    a_d, residual = a * d, a * g0
    for m in range(18):
        # xi_x^2 and xi_y^2 vary independently: each term is enclosed on its own
        # (their sum times [0, h^2] would miss values when the two differ in sign).
        residual[m, 0] += (a_d[m, 0] * xi[0] + a_d[m, 1] * xi[1] + second[(0, 0)][m, 0] * square / 2
                           + second[(1, 1)][m, 0] * square / 2 + second[(0, 1)][m, 0] * cross)
    size = np.array([_up(abs(residual[m, 0])) for m in range(18)])
    if not np.all(np.isfinite(size)):
        return failed(tangent=tangent)

    identity = arb_mat(18, 18, [1 if r == c else 0 for r in range(18) for c in range(18)])
    c0 = identity - a * j0

    def contraction_parts(envelope, wider=None):
        """I - A J0 - (A P_x) xi_x - (A P_y) xi_y over the box of radii
        ``envelope``, and the closure Hessians there (None where not finite);
        ``wider``: as for hessians_over."""
        h = hessians_over(envelope, wider)
        if h is None:
            return None, None
        along = [arb_mat(18, 18), arb_mat(18, 18)]
        for i in range(N_CABLES):
            for r in range(2):
                for j in range(3):
                    for c in range(2):
                        along[c][2 * i + r, 3 * i + j] = sum((h[i][r][j][k] * s[3 * i + k][c] for k in range(3)), arb(0))
        for c in range(2):
            for k in range(6):
                for i in range(N_CABLES):
                    along[c][12 + k, 3 * i] = m_cell[c][k][i] * f_s / row[k]
        return c0 - (a * along[0]) * xi[0] - (a * along[1]) * xi[1], h

    def contraction_over(base, h, radius):
        """The Krawczyk matrix I - A Phi_v over the box of ``radius`` (within the
        envelope whose Hessians ``h`` are)."""
        q_v = arb_mat(18, 18)
        spread = [arb(0, float(r)) for r in radius]
        for i in range(N_CABLES):
            for r in range(2):
                for j in range(3):
                    q_v[2 * i + r, 3 * i + j] = sum((h[i][r][j][k] * spread[3 * i + k] for k in range(3)), arb(0))
        return base - a * q_v, spread

    radius = 2.0 * size + 1e-300
    contraction = math.inf
    for iteration in range(ITERATIONS):
        third_cache.clear()  # the third derivatives over the uniqueness box, for both tests
        wide = UNIQUE * radius
        base, h = contraction_parts(radius, wide)
        if h is None:
            break
        contract, spread = contraction_over(base, h, radius)
        k_op = contract * arb_mat([[v] for v in spread]) - residual
        size = np.array([_up(abs(k_op[m, 0])) for m in range(18)])
        if not np.all(np.isfinite(size)):
            break
        contraction = float(np.max(size / radius))
        if np.all(size < radius):
            # Uniqueness over a box UNIQUE times wider: every matrix of A Phi_v
            # there is regular when |C| r < r (a weighted norm below 1).
            unique = radius
            wide_base, wide_h = contraction_parts(wide, wide)
            if wide_h is not None:
                whole, _ = contraction_over(wide_base, wide_h, wide)
                magnitude = np.array([[_up(abs(whole[r, c])) for c in range(18)] for r in range(18)])
                if np.all(magnitude @ wide < wide):
                    unique = wide
            box = box_of(radius)
            lower = np.array([_down(b * col[m % 3]) for m, b in enumerate(box)]).reshape(6, 3)
            upper = np.array([_up(b * col[m % 3]) for m, b in enumerate(box)]).reshape(6, 3)
            return CellCertificate((float(position[0]), float(position[1])), hw, True, u0, tangent, radius,
                                   (lower, upper), contraction, size, unique, iteration + 1)
        radius = np.maximum(radius, INFLATION * size)
    return failed(contraction, tangent, ITERATIONS)


def _interval(lower: float, upper: float):
    from flint import arb

    return arb(float(lower)).union(arb(float(upper)))


def margin_bounds(robot: Robot, code: int, limits: np.ndarray, box: tuple[np.ndarray, np.ndarray],
                  z_b: np.ndarray) -> tuple[float, float]:
    """(lower, upper) bounds of the built-in condition ``code``'s margin
    (conditions.margin_of: positive where violated) over every solution in
    ``box`` = (lower, upper) (6, 3) fx, fz [N], L0 [m], for cables whose platform
    ends sit ``z_b`` (6,) [m] from their winches; ``limits`` as
    conditions.limits_vector.  (-inf, -inf) for a condition that is off."""
    from flint import arb

    w = arb(robot.cable_weight)
    ea = arb(robot.stiffness)
    lo, hi = box
    fx = [_interval(lo[i, 0], hi[i, 0]) for i in range(N_CABLES)]
    fz = [_interval(lo[i, 1], hi[i, 1]) for i in range(N_CABLES)]
    l0 = [_interval(lo[i, 2], hi[i, 2]) for i in range(N_CABLES)]

    def ends(i):  # tensions at the winch and at the platform
        return ((fx[i] ** 2 + (fz[i] - w * l0[i]) ** 2).sqrt(), (fx[i] ** 2 + fz[i] ** 2).sqrt())

    def sags(i):
        """Whether some solution of the box has its zero of V(s) on the cable
        (0 <= fz <= w L0), and the box restricted to that range of fz."""
        top = min(hi[i, 1], _up(w * l0[i]))
        if top < max(lo[i, 1], 0.0):
            return None
        return _interval(max(lo[i, 1], 0.0), top)

    def hull(values):
        ends = [_ends(v) for v in values]
        return (min(e[0] for e in ends), max(e[1] for e in ends))

    def max_of(pairs):
        return (max(p[0] for p in pairs), max(p[1] for p in pairs))

    def min_of(pairs):
        return (min(p[0] for p in pairs), min(p[1] for p in pairs))

    if code == 1:  # largest tension over the limit, as a fraction of it
        limit = arb(float(limits[0]))
        return max_of([hull([t / limit - 1 for t in ends(i)]) for i in range(N_CABLES)])
    if code == 2:  # depth of the lowest cable point below the ground [m]
        lowest = []
        for i in range(N_CABLES):
            values = []
            if lo[i, 1] < 0.0 or hi[i, 1] > _down(w * l0[i]):  # some solution does not sag: an end is lowest
                values.append(arb(min(0.0, float(z_b[i]))))
            fz_sag = sags(i)
            if fz_sag is not None:
                va = fz_sag - w * l0[i]
                ta = (fx[i] ** 2 + va ** 2).sqrt()
                s = l0[i] - fz_sag / w
                values.append((fz_sag * s + w * (s * s / 2 - l0[i] * s)) / ea - va * va / (w * (fx[i] + ta)))
            low = hull(values)
            lowest.append((low[0] + float(robot.winches[i, 2]), low[1] + float(robot.winches[i, 2])))
        low = min_of(lowest)
        # margin = ground - lowest, rounded outward
        return (float(np.nextafter(limits[1] - low[1], -math.inf)), float(np.nextafter(limits[1] - low[0], math.inf)))
    if code == 3:  # smallest tension under the minimum, as a fraction of it
        if not limits[2] > 0.0:
            return (-math.inf, -math.inf)
        least = []
        for i in range(N_CABLES):
            values = list(ends(i))
            if sags(i) is not None:
                values.append(fx[i])
            least.append(hull(values))
        low = min_of(least)
        minimum = float(limits[2])
        return (_down(1 - arb(low[1]) / arb(minimum)), _up(1 - arb(low[0]) / arb(minimum)))
    if code == 4:  # largest excursion of a rest length out of its bounds [m]
        pairs = []
        for i in range(N_CABLES):
            if not math.isnan(limits[3]):
                pairs.append((_down(arb(float(limits[3])) - l0[i]), _up(arb(float(limits[3])) - l0[i])))
            if not math.isnan(limits[4]):
                pairs.append((_down(l0[i] - arb(float(limits[4]))), _up(l0[i] - arb(float(limits[4])))))
        return max_of(pairs) if pairs else (-math.inf, -math.inf)
    raise ValueError(f"margin_bounds: unknown condition code {code}")


def escape_bounds(robot: Robot, centre, half_width: float, rotation: np.ndarray,
                  box: tuple[np.ndarray, np.ndarray], z_b: np.ndarray) -> tuple[float, float]:
    """(lower, upper) bounds, over every solution in ``box`` at every pose of the
    cell (``centre`` (x, y) [m], ``half_width`` [m]), of max over the cables of
    L0 / (ratio chord) - 1 and fraction weight / fx - 1 (the robot's escape
    bound; a criterion switched off counts -inf): a margin with the sign of
    ik_kernel.escape_margin (positive: escaped)."""
    from flint import arb

    lever = (rotation @ robot.attachments.T).T
    geometry = _Geometry(robot, lever, arb(float(centre[0]), half_width), arb(float(centre[1]), half_width))
    lo, hi = box
    with_ratio, with_fraction = math.isfinite(robot.escape_rest_ratio), robot.escape_fx_fraction > 0.0
    ratio, fraction = arb(robot.escape_rest_ratio if with_ratio else 1.0), arb(robot.escape_fx_fraction)
    fraction = fraction * arb(robot.platform_weight)
    bounds = [(-math.inf, -math.inf)]
    for i in range(N_CABLES):
        chord = (geometry.rho[i] ** 2 + arb(float(z_b[i])) ** 2).sqrt()
        if with_ratio:
            bounds.append(_ends(_interval(lo[i, 2], hi[i, 2]) / (ratio * chord) - 1))
        if with_fraction:
            bounds.append(_ends(fraction / _interval(lo[i, 0], hi[i, 0]) - 1))  # indeterminate where fx's holds 0
    return (max(b[0] for b in bounds), max(b[1] for b in bounds))


# --- The cells of a cross-section --------------------------------------------

#: Default bisection depth of undecided cells (a 5 cm grid cell down to 6.25 mm).
DEFAULT_DEPTH = 3
#: Largest bisection depth a request may ask for.
MAX_DEPTH = 8
#: Statuses of a leaf cell.
IN, OUT, UNDECIDED = "in", "out", "undecided"
#: Poses solved per batched Newton call while the section's interior is solved.
INTERIOR_BATCH = 2000
#: With workers, grid cells go to the processes in chunks of this many; below
#: PARALLEL_MIN grid cells no process is started.
PARALLEL_CHUNK = 64
PARALLEL_MIN = 256


@dataclass
class Leaf:
    """A cell that is not bisected further: centre (x, y) [m], half-width [m],
    ``depth`` (0 for a grid cell), ``status`` (in / out / undecided), ``why``
    (the condition that certifies it out, or what left it undecided) and its
    certificate (None when its centre has no solution)."""

    x: float
    y: float
    half_width: float
    depth: int
    status: str
    why: str
    certificate: CellCertificate | None

    def as_dict(self) -> dict:
        return {"x": self.x, "y": self.y, "half_width": self.half_width, "depth": self.depth,
                "status": self.status, "why": self.why}


def _classify(robot: Robot, codes, custom: bool, limits: np.ndarray, cert: CellCertificate, z_b,
              rotation: np.ndarray) -> tuple[str, str]:
    """in / out / undecided, and why, for a certified cell; the escape bound is
    always on."""
    names = {code: name for name, code in MARGIN_CODES.items()}
    undecided = []
    low, high = escape_bounds(robot, cert.centre, cert.half_width, rotation, cert.box, z_b)
    if low > 0.0:
        return OUT, "no_solution"  # every solution of the cell has escaped
    if not high < 0.0:
        undecided.append("the escape bound")
    for code in codes:
        low, high = margin_bounds(robot, code, limits, cert.box, z_b)
        if low > 0.0:
            return OUT, names[code]
        if not high < 0.0:
            undecided.append(names[code])
    if custom:
        undecided.append("a custom condition (no enclosure)")
    if undecided:
        return UNDECIDED, "margin of " + ", ".join(undecided) + " of both signs over the cell"
    return IN, ""


def _interior(section, alpha: float) -> list[tuple[int, int]]:
    """Grid poses strictly inside the closed chains (holes excluded), that are
    not border poses: (i, j) grid indices from the start pose."""
    import shapely

    chains = [c for c in section.polygons.chains if c.closed and len(c.vertices) >= 3] if section.polygons else []
    if not chains:
        return []
    region = None
    for c in chains:
        polygon = shapely.Polygon(c.vertices).buffer(0)
        region = polygon if region is None else region.symmetric_difference(polygon)
    x0, y0 = section.start
    x_min, y_min, x_max, y_max = region.bounds
    i = np.arange(math.floor((x_min - x0) / alpha), math.ceil((x_max - x0) / alpha) + 1)
    j = np.arange(math.floor((y_min - y0) / alpha), math.ceil((y_max - y0) / alpha) + 1)
    ii, jj = np.meshgrid(i, j, indexing="ij")
    inside = shapely.contains_xy(region, x0 + ii * alpha, y0 + jj * alpha)
    return list(zip(ii[inside].tolist(), jj[inside].tolist()))


def _solve_interior(robot: Robot, section, rotation, keys, known: dict, cancel) -> dict:
    """IK solutions of the interior grid poses ``keys``, by waves of Newton each
    seeded from a solved 4-neighbour (``known``: (i, j) -> (6, 3), extended in
    place).  Poses where Newton fails are left out."""
    x0, y0 = section.start
    alpha, z = section.alpha, section.altitude
    todo = set(keys) - set(known)
    while todo:
        if cancel is not None and cancel():
            break
        wave = []
        for key in todo:
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                seed = known.get((key[0] + di, key[1] + dj))
                if seed is not None:
                    wave.append((key, seed))
                    break
            if len(wave) >= INTERIOR_BATCH:
                break
        if not wave:
            break
        positions = np.array([[x0 + k[0] * alpha, y0 + k[1] * alpha, z] for k, _ in wave])
        result = newton(robot, pose_geometry(robot, positions, rotation), np.array([s for _, s in wave]))
        for (key, _), ok, y in zip(wave, result.converged, result.y):
            todo.discard(key)
            if ok:
                known[key] = y
    return known


class _LeafIndex:
    """Which leaf holds a point: leaves keyed by depth and integer position on
    the grid of cells of their depth (cells of depth d are alpha / 2^d wide)."""

    def __init__(self, leaves: list[Leaf], origin: tuple[float, float], alpha: float, depth: int):
        self.leaves, self.depth = leaves, depth
        self.unit = alpha / 2 ** depth
        self.x_left, self.y_low = origin[0] - alpha / 2, origin[1] - alpha / 2
        self.index = {}
        for n, leaf in enumerate(leaves):
            size = 2 ** (depth - leaf.depth)
            ix = round((leaf.x - leaf.half_width - self.x_left) / self.unit) // size
            iy = round((leaf.y - leaf.half_width - self.y_low) / self.unit) // size
            self.index[(leaf.depth, ix, iy)] = n

    def containing(self, qx: float, qy: float) -> int | None:
        """The leaf whose cell holds (qx, qy) (a point off every side)."""
        for d in range(self.depth + 1):
            size = self.unit * 2 ** (self.depth - d)
            n = self.index.get((d, math.floor((qx - self.x_left) / size), math.floor((qy - self.y_low) / size)))
            if n is not None:
                return n
        return None

    def touching(self, qx: float, qy: float) -> set[int]:
        """The leaves whose closed cells hold (qx, qy), a point that may be on
        their sides or corners."""
        e = self.unit / 4
        found = (self.containing(qx + sx * e, qy + sy * e) for sx in (-1, 1) for sy in (-1, 1))
        return {n for n in found if n is not None}

    def adjacent_pairs(self):
        """Pairs (a, b, (q1, q2)) of leaves sharing a side, with the shared
        segment's end points, each pair once (found from its smaller leaf)."""
        pairs = {}
        for n, leaf in enumerate(self.leaves):
            h = leaf.half_width
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                m = self.containing(leaf.x + dx * (h + self.unit / 2), leaf.y + dy * (h + self.unit / 2))
                if m is None or self.leaves[m].half_width < h:
                    continue
                key = (min(n, m), max(n, m))
                if key not in pairs:
                    pairs[key] = [(leaf.x + dx * h + dy * s * h, leaf.y + dy * h + dx * s * h) for s in (-1, 1)]
        return [(a, b, ends) for (a, b), ends in pairs.items()]


def continuous(a: CellCertificate, b: CellCertificate, ends) -> bool:
    """Whether the solutions of two certified cells are one branch along their
    shared side (end points ``ends``): at every pose of the side, one cell's
    solution enclosure lies inside the box where the other's solution is unique,
    so the two are the same solution.  The offset of the two predictors is affine
    along the side, so its end points decide."""
    def inside(c, d):
        for q in ends:
            xi_c = np.array([q[0] - c.centre[0], q[1] - c.centre[1]])
            xi_d = np.array([q[0] - d.centre[0], q[1] - d.centre[1]])
            offset = np.abs(c.u0 + c.tangent @ xi_c - d.u0 - d.tangent @ xi_d)
            if not np.all(offset + c.enclosure < d.unique_radius * (1 - 1e-12)):
                return False
        return True

    return a.certified and b.certified and (inside(a, b) or inside(b, a))


def _anchors(robot: Robot, section, rotation, index: _LeafIndex, pose_certificates) -> list[int]:
    """Leaves (indices) certified in whose solution at an in border pose p_k
    (inside or on the side of the leaf) is the section's solution y_k: the ball
    of y_k's Kantorovich certificate (scaled, infinity norm r0) lies inside the
    leaf's uniqueness box at p_k."""
    scales = Scales.of(robot)
    col = np.tile([scales.force, scales.force, scales.length], N_CABLES)
    found = set()
    for k in range(len(section.x)):
        if not (section.inside[k] and section.own_solution[k]):
            continue
        p = np.array([section.x[k], section.y[k]])
        candidates = [n for n in index.touching(*p) if index.leaves[n].status == IN]
        if not candidates:
            continue
        c = pose_certificates[k] if pose_certificates is not None else None
        if c is None:
            c = certify(robot, (p[0], p[1], section.altitude), rotation, section.solutions[k])
        if not c.certified:
            continue
        u_k = section.solutions[k].ravel() / col
        for n in candidates:
            cert = index.leaves[n].certificate
            centre = cert.u0 + cert.tangent @ (p - np.array(cert.centre))
            if np.all(np.abs(u_k - centre) + c.r0 < cert.unique_radius * (1 - 1e-12)):
                found.add(n)
    return sorted(found)


@dataclass(frozen=True)
class _Task:
    """What every cell of one section shares (sent once to each worker)."""

    robot: Robot
    rotation: np.ndarray
    z: float
    depth: int
    codes: tuple
    custom: bool
    limits: np.ndarray
    z_b: np.ndarray
    #: time.monotonic() past which no cell is tested (the request's time
    #: budget; the clock is the machine's, the same in every worker process).
    deadline: float | None = None


def _tree(task: _Task, cell, cancel=None) -> tuple[list[Leaf], int]:
    """The leaves of one grid cell (depth, x, y, half-width, solution or None,
    seed), bisected depth first while undecided, and the number of cells tested."""
    stack, leaves, tested = [cell], [], 0
    while stack:
        why = stop_reason(cancel, task.deadline)
        if why:
            leaves.extend(Leaf(cx, cy, hw, d, UNDECIDED, why, None) for d, cx, cy, hw, _, _ in stack)
            break
        d, cx, cy, hw, y, seed = stack.pop()
        if y is None:
            solved = newton(task.robot, pose_geometry(task.robot, [[cx, cy, task.z]], task.rotation), seed[None])
            y = solved.y[0] if solved.converged[0] else None
        cert = None
        if y is None:
            status, why = UNDECIDED, "no IK solution at the centre"
        else:
            cert = certify_cell(task.robot, (cx, cy, task.z), task.rotation, y, hw)
            if cert.certified:
                status, why = _classify(task.robot, task.codes, task.custom, task.limits, cert, task.z_b,
                                        task.rotation)
            else:
                status, why = UNDECIDED, "Krawczyk test failed"
        tested += 1
        if status == UNDECIDED and d < task.depth:
            q = hw / 2
            start = y if y is not None else seed
            stack.extend((d + 1, cx + sx * q, cy + sy * q, q, None, start) for sx in (1, -1) for sy in (1, -1))
        else:
            leaves.append(Leaf(float(cx), float(cy), float(hw), d, status, why, cert))
    return leaves, tested


def _trees(task: _Task, cells) -> list[tuple[list[Leaf], int]]:
    """A worker's share: the trees of several grid cells."""
    return [_tree(task, cell) for cell in cells]


def _run(task: _Task, cells: list, workers: int, progress, cancel):
    """The trees of every grid cell, inline or on ``workers`` processes (spawned:
    safe from a process that runs ROS threads).  Returns (leaves, cells tested,
    truncated); grid cells left by a cancel are undecided leaves."""
    import concurrent.futures as cf
    import multiprocessing

    leaves: list[Leaf] = []
    tested, why = 0, ""

    def left(cell, reason):
        d, cx, cy, hw, _, _ = cell
        return Leaf(float(cx), float(cy), float(hw), d, UNDECIDED, reason, None)

    def stopped(found) -> str:
        return next((leaf.why for leaf in found if leaf.why in ("canceled", "time budget")), "")

    if workers <= 1 or len(cells) < PARALLEL_MIN:
        for n, cell in enumerate(cells):
            why = why or stop_reason(cancel, task.deadline)
            if why:
                leaves.extend(left(c, why) for c in cells[n:])
                break
            found, count = _tree(task, cell, cancel)
            leaves.extend(found)
            tested += count
            why = stopped(found)
            if progress is not None:
                progress(n + 1, len(cells))
        return leaves, tested, why
    chunks = [cells[k:k + PARALLEL_CHUNK] for k in range(0, len(cells), PARALLEL_CHUNK)]
    # Leaves in the grid cells' order whatever order the chunks finish in: the
    # result does not depend on the number of workers.
    by_chunk: list[list[Leaf]] = [[] for _ in chunks]

    def take(k: int, trees) -> None:
        nonlocal tested, why
        for found, count in trees:
            by_chunk[k].extend(found)
            tested += count
            why = why or stopped(found)

    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(_trees, task, chunk): k for k, chunk in enumerate(chunks)}
        finished = 0
        pending = set(futures)
        while pending:
            done, pending = cf.wait(pending, timeout=0.25, return_when=cf.FIRST_COMPLETED)
            for future in done:
                take(futures[future], future.result())
                finished += len(chunks[futures[future]])
            if progress is not None and done:
                progress(finished, len(cells))
            why = why or stop_reason(cancel, task.deadline)
            if why and pending:
                # Chunks not started are dropped; running ones stop at their
                # next cell (the deadline) or are waited for (a cancel).
                for future in pending:
                    if future.cancel():
                        by_chunk[futures[future]] = [left(c, why) for c in chunks[futures[future]]]
                pending = {f for f in pending if not f.cancelled()}
                for future in cf.as_completed(pending):
                    take(futures[future], future.result())
                break
    leaves = [leaf for found in by_chunk for leaf in found]
    return leaves, tested, why


def certify_section_cells(robot: Robot, section, limits=None, depth: int = DEFAULT_DEPTH,
                          progress=None, cancel=None, pose_certificates=None, workers: int = 1,
                          deadline: float | None = None) -> dict:
    """Certified cells of a cross-section (module docstring; docs/method.md,
    section 7).  The grid cells (alpha x alpha about each grid pose) of the in
    poses, of the interior poses inside the closed chains and of the out border
    poses are tested; undecided ones are bisected down to ``depth``.  Returns
    {"leaves": [Leaf], "summary": {...}} where the summary holds, in m^2,
    ``certified_area`` (the certified in cells), ``undecided_area``,
    ``certified_out_area``; the ``steps`` between adjacent in cells and how
    many are ``steps_certified`` (one branch across their shared side, see
    :func:`continuous`); the ``components`` of in cells joined by certified
    steps, the ``largest_component_area`` and the ``anchored_area`` of the
    components holding an ``anchor`` (a cell whose solution at one of the
    section's in border poses is the section's own solution there).
    ``pose_certificates``: certify.certify_section's "poses" list, if computed.
    ``workers`` > 1 runs the grid cells on that many processes.  ``progress(done,
    total)`` is called as it goes; a true ``cancel()`` or the ``deadline``
    (time.monotonic()) passed stops: the cells left count as undecided and the
    summary's ``truncated`` and ``truncated_reason`` say so."""
    import time

    if not (isinstance(depth, (int, np.integer)) and 0 <= depth <= MAX_DEPTH):
        raise InputError(f"certify_depth: got {depth!r}, expected an integer from 0 to {MAX_DEPTH}")
    t0 = time.perf_counter()
    limits = Limits() if limits is None else limits
    limit_values = limits_vector(robot, limits)
    codes = [MARGIN_CODES[n] for n in section.conditions if n in MARGIN_CODES]
    custom = any(n not in MARGIN_CODES and n not in ("singular", "no_solution") for n in section.conditions)
    rotation = rpy_to_matrix(section.rpy)
    alpha, z = section.alpha, section.altitude
    x0, y0 = section.start
    lever = (rotation @ robot.attachments.T).T
    z_b = z + lever[:, 2] - robot.winches[:, 2]

    keys = [(round((x - x0) / alpha), round((y - y0) / alpha)) for x, y in zip(section.x, section.y)]
    known = {key: section.solutions[k] for k, key in enumerate(keys) if section.inside[k] and section.own_solution[k]}
    border = set(keys)
    interior = [key for key in _interior(section, alpha) if key not in border]
    known = _solve_interior(robot, section, rotation, interior, known, lambda: bool(stop_reason(cancel, deadline)))
    # (depth, x, y, half-width, solution or None, seed)
    stack = []
    for k, key in enumerate(keys):
        own = section.solutions[k] if section.own_solution[k] else None
        stack.append((0, x0 + key[0] * alpha, y0 + key[1] * alpha, alpha / 2, own, section.solutions[k]))
    for key in interior:
        seed = known.get(key)
        if seed is None:  # Newton failed there: seed from a neighbour
            seed = next((known[(key[0] + a, key[1] + b)] for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1))
                         if (key[0] + a, key[1] + b) in known), None)
            if seed is None:
                continue
        stack.append((0, x0 + key[0] * alpha, y0 + key[1] * alpha, alpha / 2, known.get(key), seed))

    task = _Task(robot, rotation, z, depth, tuple(codes), custom, limit_values, z_b, deadline)
    leaves, done, why = _run(task, stack[::-1], workers, progress, cancel)

    # One branch: steps between certified cells, and the in cells joined to the start's.
    index = _LeafIndex(leaves, (x0, y0), alpha, depth)
    pairs = index.adjacent_pairs()
    links: dict[int, list[int]] = {}
    steps = certified_steps = 0
    for a, b, ends in pairs:
        if leaves[a].status != IN or leaves[b].status != IN:
            continue
        steps += 1
        if continuous(leaves[a].certificate, leaves[b].certificate, ends):
            certified_steps += 1
            links.setdefault(a, []).append(b)
            links.setdefault(b, []).append(a)
    # Components of the in cells joined by certified steps; anchors: in cells
    # whose solution at an in border pose is the section's own there.
    component = {}
    for n in (n for n, leaf in enumerate(leaves) if leaf.status == IN):
        if n in component:
            continue
        component[n] = n
        front = [n]
        while front:
            for m in links.get(front.pop(), ()):
                if m not in component:
                    component[m] = n
                    front.append(m)
    anchors = _anchors(robot, section, rotation, index, pose_certificates)
    anchored = {component[n] for n in anchors}

    def area(selected):
        return float(sum((2 * leaves[n].half_width) ** 2 for n in selected))

    sizes: dict[int, float] = {}
    for n, root in component.items():
        sizes[root] = sizes.get(root, 0.0) + (2 * leaves[n].half_width) ** 2
    summary = {
        "certified_area": area(component),
        "undecided_area": area(n for n, leaf in enumerate(leaves) if leaf.status == UNDECIDED),
        "certified_out_area": area(n for n, leaf in enumerate(leaves) if leaf.status == OUT),
        "largest_component_area": max(sizes.values(), default=0.0),
        "anchored_area": area(n for n, root in component.items() if root in anchored),
        "components": len(sizes), "anchors": len(anchors),
        "steps": steps, "steps_certified": certified_steps,
        "cells": len(leaves), "cells_in": len(component),
        "cells_out": sum(leaf.status == OUT for leaf in leaves),
        "cells_undecided": sum(leaf.status == UNDECIDED for leaf in leaves),
        "cells_tested": done, "depth": int(depth), "interior_poses": len(interior),
        "truncated": bool(why), "truncated_reason": why, "seconds": time.perf_counter() - t0,
    }
    return {"leaves": leaves, "summary": summary}


#: Cells are bisected by default down to this side [m] (the default depth).
DEFAULT_CELL = 0.025


def default_depth(alpha: float) -> int:
    """The bisection depth that takes a grid cell of side ``alpha`` [m] down to
    :data:`DEFAULT_CELL` or below."""
    return int(min(MAX_DEPTH, max(0, math.ceil(math.log2(alpha / DEFAULT_CELL) - 1e-9))))


def add_cells_to_json(data: dict, cells: dict) -> dict:
    """The section's JSON with the top-level ``certified_area``,
    ``undecided_area``, ``certified_out_area`` [m^2], the ``cell_certification``
    summary and the leaves as ``cells`` {x, y, half_width [m], depth, status}."""
    summary = cells["summary"]
    for key in ("certified_area", "undecided_area", "certified_out_area"):
        data[key] = summary[key]
    data["cell_certification"] = summary
    leaves = cells["leaves"]
    data["cells"] = {
        "x": [leaf.x for leaf in leaves], "y": [leaf.y for leaf in leaves],
        "half_width": [leaf.half_width for leaf in leaves], "depth": [leaf.depth for leaf in leaves],
        "status": [leaf.status for leaf in leaves],
    }
    return data
