"""Certified cells of a cross-section: a parametric Krawczyk test over a square of
poses, in ball arithmetic (docs/method.md, section 7).

A cell is the square of half-width h about a pose p0 = (x0, y0) at the section's
altitude and orientation; xi = p - p0 ranges over Xi = [-h, h]^2.  From the IK
solution u0 at p0 (scaled unknowns u = (fx / F, fz / F, L0 / L) per cable, the
scaled equations G of certify.poses; the test is componentwise, so the choice
of scales changes it only by rounding) and the branch's tangent S = -J0^-1 G_p
(a float 3n x 2 matrix, any value is valid), the solution at p is sought as

    u(p) = u0 + S xi + v,   v in V = [-r, r]  (3n radii).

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

A redundant robot (n > 6 cables) has 2n + 6 equations in 3n unknowns: n - 6
rows N^T (u - u0 - S xi) = 0 fix a member of the family at every pose of the
cell.  N is an orthonormal basis of the null space of a scaled Jacobian
(poses.family_basis of the cell's own, unless one is passed), and S is any
tangent (by default the one with N^T S = 0; cells.py passes the reported
member's, d u* / dp).  The rows are linear in v,
zero in Phi(0, Xi), and leave every second derivative unchanged, so the test
is the six-cable one on a square system: a certified cell has, at every pose,
a true solution of the 2n + 6 equations (unique on its slice), which is what
"in" needs.  With N^T (u - u0 - S xi) = t, t in [-tau, tau]^(n - 6), the
residual gains A_N t; the largest tau for which the image still lies inside a
box PATCH times the radii (``offset_radius``) shows one solution for every
(p, t): the members on those slices form one connected patch, which
cells.continuous uses to join neighbouring cells.

The radii start at twice the bound of |A Phi(0, Xi)| and are inflated by 1.5 up
to :data:`ITERATIONS` times (a trial whose |K| / r passes :data:`HOPELESS` ends
the test).  The closure's Hessians and third derivatives over a box are the
intersection of both forms of x where both hold (formulas.closure_meets).  Every
quantity, geometry included, is a ball of
python-flint's arb (outward rounding); only A and S are floats, which the
theorem allows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kinematics.ik import Scales
from ..model.robot import Robot
from .balls import Geometry, down, lever_map, meet, up
from .formulas import closure_functions, closure_meets
from .kantorovich import cable_balls
from .poses import family_basis

#: Krawczyk iterations (radius inflations) per cell: on MARIONET-CRANE every
#: success came at the first or second (150 random poses, 3 half-widths).
ITERATIONS = 3
#: A trial whose contraction |K| / r exceeds this ends the test: measured on 40
#: cells of case 3 at and at twice the largest half-width that certifies,
#: every success came after a first trial of at most 2.54, and no trial above
#: 3 was followed by one.
HOPELESS = 3.0
#: Inflation factor of the radii between iterations.
INFLATION = 1.5
#: A certified cell's solution is then shown unique over a box this many times
#: wider, when the test allows (for the continuity of neighbouring cells).
UNIQUE = 2.0
#: A redundant robot's patch of slices is shown over a box this many times the
#: radii (measured on CoGiRo-size-8, 50 cm grid, 12.5 cm cells: 274 of 364
#: steps one branch at 4, 258 at 2, 245 at 8, where the Hessians widen).
PATCH = 4.0


@dataclass(frozen=True)
class CellCertificate:
    """The Krawczyk test of one cell.  ``certified``: every pose p of the cell has
    exactly one solution u = u0 + S (p - p0) + v with |v| <= ``radius``
    (componentwise, scaled unknowns); ``box`` = (lower, upper) (n, 3) physical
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
    #: |v| bounds (3n,) of the solution (the Krawczyk image, inside ``radius``).
    enclosure: np.ndarray | None = None
    #: Radii (3n,) within which the solution is unique (``radius`` or wider).
    unique_radius: np.ndarray | None = None
    #: Krawczyk iterations (trial radii) used.
    iterations: int = 0
    #: min over cables of fx / (|dfx/dx| + |dfx/dy|) at the centre [m], from
    #: the tangent: how far the slackest cable's horizontal tension would
    #: vanish at its present rate; the half-widths that certify are 2 to 8 %
    #: of it (docs/method.md, section 7).  nan where the tangent is unknown.
    slack_scale: float = math.nan
    #: A redundant robot's (n > 6): N (3n, n - 6), the basis of the rows that
    #: fix the member, N^T (u - u0 - S xi) = t; None for six cables.
    slice_basis: np.ndarray | None = None
    #: ... and the largest |t| (every component) for which every pose of the
    #: cell has exactly one solution with v in ``unique_radius`` on the slice
    #: of offset t: the members there form one connected patch (0: not shown).
    offset_radius: float = 0.0


def _hessian_enclosure(hessians, box, at_centre, third, moves, w, ea):
    """The closure Hessians (2 x 3 x 3) over ``box`` (fx, fz, L0 balls about a
    centre c where they are ``at_centre``), the intersection of their direct
    enclosure (``hessians``, a function of the box) and the centred form
    H(c) + sum_m T_m (u - c)_m, with ``third`` the third derivatives T enclosed
    over the box (or a box holding it).

    ``moves`` = (a, b, v): u - c = a xi_x + b xi_y + v, with a, b (3,) real
    directions (the tangent's) and xi_x, xi_y, v (3,) balls; the centred form is
    taken as (sum_m T_m a_m) xi_x + (sum_m T_m b_m) xi_y + sum_m T_m v_m, which
    keeps the three unknowns moving together along the tangent (an interval per
    unknown would let each move alone).  On small boxes it is much narrower than
    the direct enclosure, which loses the dependencies of the Irvine formulas."""
    from flint import arb_mat

    direct = hessians(*box, w, ea)
    (a, b, v), (xi_x, xi_y) = moves
    # The derivatives along a, b and v of the 12 distinct entries (r, j <= k),
    # as one ball-matrix product: rows (r, j, k), columns m, times (a b v).
    rows = [(r, j, k) for r in range(2) for j in range(3) for k in range(j, 3)]
    t = arb_mat([[third[r][j][k][m] for m in range(3)] for r, j, k in rows])
    along = t * arb_mat([[a[m], b[m], v[m]] for m in range(3)])
    out = [[[None] * 3 for _ in range(3)] for _ in range(2)]
    for n, (r, j, k) in enumerate(rows):
        centred = at_centre[r][j][k] + along[n, 0] * xi_x + along[n, 1] * xi_y + along[n, 2]
        # (either may be unbounded on a wide box: the finite one is kept)
        out[r][j][k] = out[r][k][j] = meet(direct[r][j][k], centred)
    return out


class _CellTest:
    """The parametric Krawczyk test of one cell (module docstring), step by
    step: the system at the centre, the tangent, the enclosures of A Phi(0, Xi)
    and of I - A Phi_v, then the radii's inflations."""

    def __init__(self, robot: Robot, position, rotation, y0: np.ndarray, half_width: float, basis=None,
                 tangent=None):
        self.fixed_basis, self.fixed_tangent = basis, tangent
        from flint import arb

        _, self.values, self.gradients, self.hessians, self.thirds = closure_functions(third=True, fast=True)
        self.both = closure_meets(fast=True)  # both forms of x, intersected
        scales = Scales.of(robot)
        self.f_s, self.l_s, m_s = arb(scales.force), arb(scales.length), arb(scales.moment)
        self.col = (self.f_s, self.f_s, self.l_s)
        self.row = (self.f_s, self.f_s, self.f_s, m_s, m_s, m_s)
        self.w, self.ea = cable_balls(robot)  # per cable
        self.robot = robot
        self.n = n = robot.n_cables
        self.m = 3 * n  # unknowns, and rows: 2n closures, 6 equilibrium, n - 6 fixing the family (n > 6)
        self.position = np.asarray(position, dtype=float)
        lever = (np.asarray(rotation, dtype=float) @ robot.attachments.T).T
        self.maps = [lever_map(lever[i]) for i in range(n)]
        self.z_b = [arb(float(self.position[2])) + arb(float(lever[i, 2])) - arb(float(robot.winches[i, 2]))
                    for i in range(n)]
        # fz columns of the wrench: (0, 0, -1, -ry, rx, 0), constant
        self.fz_col = [[arb(v) for v in (0.0, 0.0, -1.0, -float(lever[i, 1]), float(lever[i, 0]), 0.0)]
                       for i in range(n)]
        self.y0 = np.asarray(y0, dtype=float)
        self.u0 = (self.y0 / np.array([scales.force, scales.force, scales.length])).ravel()
        self.hw = float(half_width)
        self.xi = (arb(0, self.hw), arb(0, self.hw))
        px, py = float(self.position[0]), float(self.position[1])
        self.at = Geometry(robot, lever, arb(px), arb(py))
        self.cell = Geometry(robot, lever, arb(px, self.hw), arb(py, self.hw))
        self.third_cache: dict = {}  # per cable, the third derivatives over the current wider box

    def failed(self, contraction=math.inf, tangent=None, iterations=0) -> CellCertificate:
        scale = math.nan if tangent is None else self.slack_scale
        tangent = np.zeros((self.m, 2)) if tangent is None else tangent
        return CellCertificate((float(self.position[0]), float(self.position[1])), self.hw, False, self.u0, tangent,
                               np.full(self.m, np.nan), None, contraction, iterations=iterations, slack_scale=scale)

    def centre_system(self):
        """G(u0, p0), J0 = G_u(u0, p0) and G_p(u0, p0), scaled, as arb_mat: the
        closure rows' G_p is -d rho / dp = -u, the wrench rows' (d fx column /
        dp) fx.  A redundant robot's n - 6 last rows fix the family's member:
        N^T (u - u0 - S xi) = 0 (N: poses.family_basis of the first 2n + 6
        rows), zero at u0 and constant in u, so their G and G_p rows are 0."""
        from flint import arb, arb_mat

        at, y0, l_s, f_s, col, row, n, m = self.at, self.y0, self.l_s, self.f_s, self.col, self.row, self.n, self.m
        g0 = arb_mat(m, 1)
        j0 = arb_mat(m, m)
        m0 = at.fx_column(self.maps, at.u)
        for i in range(n):
            b = [arb(float(v)) for v in y0[i]]
            x, z = self.values(*b, self.w[i], self.ea[i])
            g0[2 * i, 0] = (x - at.rho[i]) / l_s
            g0[2 * i + 1, 0] = (z - self.z_b[i]) / l_s
            grad = self.gradients(*b, self.w[i], self.ea[i])
            for r in range(2):
                for j in range(3):
                    j0[2 * i + r, 3 * i + j] = grad[r][j] * col[j] / l_s
        for k in range(6):
            total = arb(-self.robot.platform_weight) if k == 2 else arb(0)
            for i in range(n):
                total += m0[k][i] * arb(float(y0[i, 0])) + self.fz_col[i][k] * arb(float(y0[i, 1]))
                j0[2 * n + k, 3 * i] = m0[k][i] * f_s / row[k]
                j0[2 * n + k, 3 * i + 1] = self.fz_col[i][k] * f_s / row[k]
            g0[2 * n + k, 0] = total / row[k]
        self.basis = None
        if n > 6:
            basis = self.basis = self.fixed_basis if self.fixed_basis is not None else family_basis(
                np.array([[float(j0[r, c].mid()) for c in range(m)] for r in range(2 * n + 6)]))
            for r in range(n - 6):
                for c in range(m):
                    j0[2 * n + 6 + r, c] = arb(float(basis[c, r]))
        g_p = arb_mat(m, 2)
        for a in range(2):
            m_a = at.fx_column(self.maps, [[at.du[i][0][a], at.du[i][1][a]] for i in range(n)])
            for i in range(n):
                g_p[2 * i, a] = -at.u[i][a] / l_s
            for k in range(6):
                g_p[2 * n + k, a] = sum((m_a[k][i] * arb(float(y0[i, 0])) for i in range(n)), arb(0)) / row[k]
        return g0, j0, g_p

    def box_of(self, radius):
        """The scaled unknowns' box u0 + S Xi + [-radius, radius]."""
        from flint import arb

        s, xi = self.s, self.xi
        return [arb(float(self.u0[m])) + s[m][0] * xi[0] + s[m][1] * xi[1] + arb(0, float(radius[m]))
                for m in range(self.m)]

    def hessians_over(self, radius, wider=None):
        """Scaled closure Hessians per cable over the box of ``radius``, with
        third derivatives enclosed over the box of radii ``wider`` (holding it;
        default: the box itself); None where the box reaches fx <= 0 or L0 <= 0
        or an enclosure is not finite."""
        from flint import arb

        col, s = self.col, self.s
        box = self.box_of(radius)
        outer_box = box if wider is None else self.box_of(wider)
        out = []
        for i in range(self.n):
            w, ea = self.w[i], self.ea[i]
            phys = [box[3 * i + j] * col[j] for j in range(3)]
            outer = [outer_box[3 * i + j] * col[j] for j in range(3)]
            if outer[0].lower() <= 0 or outer[2].lower() <= 0:
                return None
            forms_h, forms_t = self.hessians, self.thirds
            va = outer[1] - w * outer[2]
            if (outer[1] < 0 and va < 0) or (outer[1] > 0 and va > 0):  # x without the asinh difference too
                # Each form is tighter somewhere: the one-sign form for light
                # cables (the difference loses about (box width) / w), the
                # difference for a heavy sagging one (measured: 1.5 to 30 times
                # narrower Hessians for a cable of fx 4.7 N under 6.7 N of its
                # weight); both enclose, so their intersection does.
                forms_h, forms_t = self.both
            moves = ([s[3 * i + j][0] * col[j] for j in range(3)], [s[3 * i + j][1] * col[j] for j in range(3)],
                     [arb(0, float(radius[3 * i + j])) * col[j] for j in range(3)])
            try:
                if wider is None or i not in self.third_cache:
                    self.third_cache[i] = forms_t(*outer, w, ea)
                h = _hessian_enclosure(forms_h, phys, self.at_centres[i], self.third_cache[i], (moves, self.xi), w, ea)
            except (ZeroDivisionError, ValueError):
                return None
            block = [[[h[r][j][k] * col[j] * col[k] / self.l_s for k in range(3)] for j in range(3)] for r in range(2)]
            if not all(v.is_finite() for plane in block for line in plane for v in line):
                return None
            out.append(block)
        return out

    def residual(self, h0, d, g0):
        """A Phi(0, Xi) by the second-order Taylor form in xi over the
        predictor's box (``h0`` its closure Hessians, ``d`` = J0 S + G_p)."""
        from flint import arb, arb_mat

        cell, s, maps, l_s, f_s, a, hw = self.cell, self.s, self.maps, self.l_s, self.f_s, self.a, self.hw
        n = self.n
        box0 = self.box_of(np.zeros(self.m))
        second = {}
        for p_a, p_b in ((0, 0), (0, 1), (1, 1)):
            v = arb_mat(self.m, 1)  # (a redundant robot's rows fixing the member are linear: 0)
            m_ab = cell.fx_column(maps, [[cell.ddu[i][0][p_a][p_b], cell.ddu[i][1][p_a][p_b]] for i in range(n)])
            for i in range(n):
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
                for i in range(n):
                    total += (m_ab[k][i] * box0[3 * i]
                              + self.m_cell[p_a][k][i] * s[3 * i][p_b] + self.m_cell[p_b][k][i] * s[3 * i][p_a]) * f_s
                v[2 * n + k, 0] = total / self.row[k]
            second[(p_a, p_b)] = a * v
        square = arb(0).union(arb(hw) ** 2)
        cross = arb(0, 1) * arb(hw) ** 2
        a_d, residual = a * d, a * g0
        for m in range(self.m):
            # xi_x^2 and xi_y^2 vary independently: each term is enclosed on its own
            # (their sum times [0, h^2] would miss values when the two differ in sign).
            residual[m, 0] += (a_d[m, 0] * self.xi[0] + a_d[m, 1] * self.xi[1] + second[(0, 0)][m, 0] * square / 2
                               + second[(1, 1)][m, 0] * square / 2 + second[(0, 1)][m, 0] * cross)
        return residual

    def contraction_parts(self, envelope, wider=None):
        """I - A J0 - (A P_x) xi_x - (A P_y) xi_y over the box of radii
        ``envelope``, and the closure Hessians there (None where not finite);
        ``wider``: as for hessians_over."""
        from flint import arb, arb_mat

        h = self.hessians_over(envelope, wider)
        if h is None:
            return None, None
        s, n = self.s, self.n
        along = [arb_mat(self.m, self.m), arb_mat(self.m, self.m)]
        for i in range(n):
            for r in range(2):
                for j in range(3):
                    for c in range(2):
                        along[c][2 * i + r, 3 * i + j] = sum((h[i][r][j][k] * s[3 * i + k][c] for k in range(3)), arb(0))
        for c in range(2):
            for k in range(6):
                for i in range(n):
                    along[c][2 * n + k, 3 * i] = self.m_cell[c][k][i] * self.f_s / self.row[k]
        return self.c0 - (self.a * along[0]) * self.xi[0] - (self.a * along[1]) * self.xi[1], h

    def contraction_over(self, base, h, radius):
        """The Krawczyk matrix I - A Phi_v over the box of ``radius`` (within the
        envelope whose Hessians ``h`` are)."""
        from flint import arb, arb_mat

        q_v = arb_mat(self.m, self.m)
        spread = [arb(0, float(r)) for r in radius]
        for i in range(self.n):
            for r in range(2):
                for j in range(3):
                    q_v[2 * i + r, 3 * i + j] = sum((h[i][r][j][k] * spread[3 * i + k] for k in range(3)), arb(0))
        return base - self.a * q_v, spread

    def prepare(self) -> CellCertificate | None:
        """The centre's system, A, the tangent S and the residual's enclosure;
        a failed certificate where one of them is not finite."""
        from flint import arb, arb_mat

        if any(r.lower() <= 0 for r in self.cell.rho):
            return self.failed()
        g0, j0, g_p = self.centre_system()
        m = self.m
        j0_f = np.array([[float(j0[r, c].mid()) for c in range(m)] for r in range(m)])
        try:
            a_f = np.linalg.inv(j0_f)
        except np.linalg.LinAlgError:
            return self.failed()
        self.tangent = -a_f @ np.array([[float(g_p[r, c].mid()) for c in range(2)] for r in range(m)])
        if self.fixed_tangent is not None and self.n > 6:
            self.tangent = np.asarray(self.fixed_tangent, dtype=float)
        if not (np.all(np.isfinite(a_f)) and np.all(np.isfinite(self.tangent))):
            return self.failed()
        rate = np.abs(self.tangent[0::3]).sum(axis=1) * float(self.f_s.mid())  # |grad fx| [N/m] per cable
        self.slack_scale = float(np.min(self.y0[:, 0] / np.maximum(rate, 1e-300)))
        self.a = arb_mat(a_f.tolist())
        self.s = [[arb(float(self.tangent[k, c])) for c in range(2)] for k in range(m)]
        d = j0 * arb_mat(self.tangent.tolist()) + g_p
        for r in range(2 * self.n + 6, m):  # N^T (u - u0 - S xi) = N^T v: no term in xi
            for c in range(2):
                d[r, c] = 0
        self.at_centres = [self.hessians(*[arb(float(v)) for v in self.y0[i]], self.w[i], self.ea[i])
                           for i in range(self.n)]
        h0 = self.hessians_over(np.zeros(m))
        if h0 is None:
            return self.failed(tangent=self.tangent)
        cell, maps = self.cell, self.maps
        self.m_cell = [cell.fx_column(maps, [[cell.du[i][0][c], cell.du[i][1][c]] for i in range(self.n)])
                       for c in range(2)]
        self.residual_k = self.residual(h0, d, g0)
        self.size = np.array([up(abs(self.residual_k[k, 0])) for k in range(m)])
        if not np.all(np.isfinite(self.size)):
            return self.failed(tangent=self.tangent)
        identity = arb_mat(m, m, [1 if r == c else 0 for r in range(m) for c in range(m)])
        self.c0 = identity - self.a * j0
        return None

    def certificate(self, radius, size, contraction, iterations: int) -> CellCertificate:
        """The certificate of a contracting ``radius`` (Krawczyk image ``size``):
        uniqueness over a box UNIQUE times wider when every matrix of A Phi_v
        there is regular (|C| r < r, a weighted norm below 1), and the physical
        box of the solutions."""
        unique = radius
        offset = 0.0
        wide = UNIQUE * radius
        wide_base, wide_h = self.contraction_parts(wide, wide)
        if wide_h is not None:
            whole, _ = self.contraction_over(wide_base, wide_h, wide)
            magnitude = np.array([[up(abs(whole[r, c])) for c in range(self.m)] for r in range(self.m)])
            if np.all(magnitude @ wide < wide):
                unique = wide
                if self.basis is not None:
                    offset = self.patch(radius)
        box = self.box_of(radius)
        lower = np.array([down(b * self.col[m % 3]) for m, b in enumerate(box)]).reshape(self.n, 3)
        upper = np.array([up(b * self.col[m % 3]) for m, b in enumerate(box)]).reshape(self.n, 3)
        return CellCertificate((float(self.position[0]), float(self.position[1])), self.hw, True, self.u0,
                               self.tangent, radius, (lower, upper), contraction, size, unique, iterations,
                               self.slack_scale, self.basis, offset)

    def patch(self, radius) -> float:
        """The largest certified slice offset (offset_radius) over the box
        PATCH times ``radius`` (0: none)."""
        wide = PATCH * radius
        base, h = self.contraction_parts(wide, wide)
        if h is None:
            return 0.0
        whole, _ = self.contraction_over(base, h, wide)
        magnitude = np.array([[up(abs(whole[r, c])) for c in range(self.m)] for r in range(self.m)])
        return self.offset_radius(magnitude @ wide, wide)

    def offset_radius(self, spread, wide) -> float:
        """A redundant robot's largest slice offset tau (certificate's
        ``offset_radius``): with the rows N^T v = t, t in [-tau, tau]^(n - 6),
        A Phi(0, Xi) gains A_N t, so the Krawczyk image over the wide box is
        within size + |A_N| tau + |C| wide (``spread``, upper bounds), and lying
        inside ``wide`` it proves a unique solution for every (p, t).  Half the
        largest tau that passes, for the floating-point sums; 0 for six cables
        or where none passes."""
        if self.basis is None:
            return 0.0
        slack = wide - self.size - spread
        if not np.all(slack > 0.0):
            return 0.0
        columns = range(2 * self.n + 6, self.m)
        weight = np.array([sum(up(abs(self.a[r, c])) for c in columns) for r in range(self.m)])
        return float(0.5 * np.min(slack / np.maximum(weight, 1e-300)))

    def run(self) -> CellCertificate:
        """Radii from twice the residual's bound, inflated by INFLATION up to
        ITERATIONS times until K lies inside them (or a trial's contraction
        passes HOPELESS)."""
        from flint import arb_mat

        failed = self.prepare()
        if failed is not None:
            return failed
        radius = 2.0 * self.size + 1e-300
        contraction = math.inf
        for iteration in range(ITERATIONS):
            self.third_cache.clear()  # the third derivatives over the uniqueness box, for both tests
            base, h = self.contraction_parts(radius, UNIQUE * radius)
            if h is None:
                break
            contract, spread = self.contraction_over(base, h, radius)
            k_op = contract * arb_mat([[v] for v in spread]) - self.residual_k
            size = np.array([up(abs(k_op[m, 0])) for m in range(self.m)])
            if not np.all(np.isfinite(size)):
                break
            contraction = float(np.max(size / radius))
            if np.all(size < radius):
                return self.certificate(radius, size, contraction, iteration + 1)
            if contraction > HOPELESS:
                return self.failed(contraction, self.tangent, iteration + 1)
            radius = np.maximum(radius, INFLATION * size)
        return self.failed(contraction, self.tangent, ITERATIONS)


def certify_cell(robot: Robot, position, rotation, y0: np.ndarray, half_width: float,
                 basis: np.ndarray | None = None, tangent: np.ndarray | None = None) -> CellCertificate:
    """The parametric Krawczyk test (module docstring) of the square cell of
    ``half_width`` [m] about ``position`` (x, y, z) [m], with the platform's
    ``rotation`` (3 x 3), from the IK solution ``y0`` (n, 3) at its centre (6 to
    12 cables; for n > 6 the member of the family is fixed by n - 6 rows, as
    _CellTest.centre_system says, of ``basis`` (3n, n - 6; None: the cell's
    own), along ``tangent`` (3n, 2, scaled; None: the one within the slice))."""
    return _CellTest(robot, position, rotation, y0, half_width, basis, tangent).run()
