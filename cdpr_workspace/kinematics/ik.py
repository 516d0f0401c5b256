"""Inverse kinematics of a 6-cable robot with sagging cables (docs/method.md, section 3).

Unknowns of a pose: per cable (fx, fz, rest_length), stored as an array of shape
``(n_poses, 6, 3)``.  Equations: 12 closure equations (:func:`cable.closure` equals
the pose's geometry) and 6 equilibrium equations of the platform.

The Newton step exploits the structure of the 18x18 Jacobian.  The closure block
of cable i is a 2x3 matrix C_i of full rank; its null vector n_i = (row 1) x (row 2)
spans the directions that keep cable i closed to first order.  Writing the step of
cable i as d_i = p_i + t_i n_i, with p_i the least-norm solution of C_i d_i = -r_i,
leaves a 6x6 linear system K t = b for the equilibrium, where column i of K is the
wrench of n_i.  In the basis Y_i = [C_i^+, n_i] of each cable's unknowns,
J blockdiag(Y_i) is block triangular with blocks I (12x12) and K, so
det(J) = det(K) / prod(det Y_i) and J is singular exactly when K is (given every
C_i has rank 2).  K is "the reduced IK Jacobian" of the singularity test.  One step costs closed-form 2x3 algebra per cable and one batched
6x6 solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import cable
from ..model.config_file import ConfigError
from ..model.pose import PoseError, as_position, as_rotation, wrench_rows
from ..model.robot import Robot
from . import ik_kernel as _kernel

# Convergence: largest scaled residual (closure in metres, forces in units of the
# platform weight, moments in units of weight x platform size).
TOLERANCE = 1e-9
# A pose whose scaled reduced Jacobian has a (Frobenius) condition number above
# this is treated as singular.
SINGULAR_CONDITION = 1e8
# Horizontal distance under which B is taken to be straight below A [m].
DEGENERATE_DISTANCE = 1e-9

FX, FZ, L0 = 0, 1, 2
# Largest change of log(fx) or log(L0) in one Newton step.
MAX_LOG_STEP = 3.0
# Step halvings of Newton from a far seed (first solution, search).
FAR_BACKTRACKS = 12
# The escape bound: docs/method.md, section 4.


@dataclass(frozen=True)
class Geometry:
    """Pose-dependent data of the IK equations, for ``n_poses`` poses.

    ``x_b``, ``z_b``: (n, 6) coordinates of B_i in the plane of cable i [m].
    ``u``: (n, 6, 2) horizontal unit vectors from A_i towards B_i.
    ``lever``: (n, 6, 3) R b_i, from G to B_i in the world frame [m].
    ``degenerate``: (n,) B_i straight below A_i for some cable.
    """

    x_b: np.ndarray
    z_b: np.ndarray
    u: np.ndarray
    lever: np.ndarray
    degenerate: np.ndarray

    def __len__(self) -> int:
        return self.x_b.shape[0]

    def take(self, index) -> "Geometry":
        return Geometry(*(a[index] for a in (self.x_b, self.z_b, self.u, self.lever, self.degenerate)))


def pose_geometry(robot: Robot, positions, rotations=None) -> Geometry:
    """Geometry of poses with G at ``positions`` (n, 3) [m], rotations (n, 3, 3) or (3, 3)."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    if rotations is None:
        lever = np.broadcast_to(robot.attachments, (positions.shape[0], robot.n_cables, 3))
    else:
        rotations = np.asarray(rotations, dtype=float)
        lever = np.einsum("...jk,ik->...ij", rotations, robot.attachments)
        lever = np.broadcast_to(lever, (positions.shape[0], robot.n_cables, 3))
    b_world = positions[:, None, :] + lever
    d = b_world - robot.winches[None, :, :]
    x_b = np.hypot(d[..., 0], d[..., 1])
    degenerate = np.any(x_b < DEGENERATE_DISTANCE, axis=1)
    safe = np.where(x_b < DEGENERATE_DISTANCE, 1.0, x_b)
    u = d[..., :2] / safe[..., None]
    return Geometry(x_b, d[..., 2], u, np.ascontiguousarray(lever), degenerate)


def wrench_columns(geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Equilibrium matrix, as (m_fx, m_fz), each of shape (n, 6, 6) [row, cable]:
    m_fx[:, :, i] is the wrench on the platform (force, moment about G) per newton
    of fx_i, m_fz[:, :, i] per newton of fz_i.

    The force of cable i on the platform is f_i = -(fx_i u_i + fz_i e_z), applied
    at B_i (model.pose.wrench_rows).
    """
    return wrench_rows(geometry.u, geometry.lever)


@dataclass(frozen=True)
class Scales:
    """Scales that make the 18 equations and unknowns dimensionless."""

    force: float  # N
    moment: float  # N m
    length: float = 1.0  # m

    @classmethod
    def of(cls, robot: Robot) -> "Scales":
        return cls(force=robot.platform_weight, moment=robot.platform_weight * robot.platform_size)


def _equilibrium(robot: Robot, m_fx, m_fz, fx, fz) -> np.ndarray:
    eq = (m_fx * fx[:, None, :]).sum(axis=2) + (m_fz * fz[:, None, :]).sum(axis=2)
    eq[:, 2] -= robot.platform_weight
    return eq


def residual(robot: Robot, geometry: Geometry, y: np.ndarray, w=None, ea=None):
    """Residuals of the 18 equations at unknowns ``y`` (n, 6, 3).

    Returns (closure (n, 6, 2) [m], equilibrium (n, 6) [N, N m]).
    """
    w = robot.cable_weights if w is None else w
    ea = robot.stiffnesses if ea is None else ea
    c = cable.closure(y[..., FX], y[..., FZ], y[..., L0], w, ea)
    m_fx, m_fz = wrench_columns(geometry)
    closure_residual = np.stack([c.x - geometry.x_b, c.z - geometry.z_b], axis=-1)
    return closure_residual, _equilibrium(robot, m_fx, m_fz, y[..., FX], y[..., FZ])


def scaled_residual(robot: Robot, closure_residual, equilibrium) -> np.ndarray:
    """Largest dimensionless residual of each pose, shape (n,): closure in metres,
    forces in platform weights, moments in weight x platform size."""
    scales = Scales.of(robot)
    r_c = np.abs(closure_residual).reshape(len(closure_residual), -1).max(axis=1) / scales.length
    r_f = np.abs(equilibrium[:, :3]).max(axis=1) / scales.force
    r_m = np.abs(equilibrium[:, 3:]).max(axis=1) / scales.moment
    return np.maximum(r_c, np.maximum(r_f, r_m))


def jacobian(robot: Robot, geometry: Geometry, y: np.ndarray, w=None, ea=None) -> np.ndarray:
    """Full Jacobian of the 2c + 6 equations in the 3c unknowns of c cables,
    shape (n, 2c + 6, 3c) (18 x 18 for six cables), rows (x_1, z_1, ..., x_c,
    z_c, 6 wrench components), columns (fx_1, fz_1, L0_1, ..., fx_c, fz_c, L0_c)."""
    w = robot.cable_weights if w is None else w
    ea = robot.stiffnesses if ea is None else ea
    c = cable.closure(y[..., FX], y[..., FZ], y[..., L0], w, ea)
    dx, dz = c.dx, c.dz
    m_fx, m_fz = wrench_columns(geometry)
    c_n = robot.n_cables
    jac = np.zeros((y.shape[0], 2 * c_n + 6, 3 * c_n))
    for i in range(c_n):
        jac[:, 2 * i, 3 * i : 3 * i + 3] = dx[:, i]
        jac[:, 2 * i + 1, 3 * i : 3 * i + 3] = dz[:, i]
        jac[:, 2 * c_n:, 3 * i] = m_fx[:, :, i]
        jac[:, 2 * c_n:, 3 * i + 1] = m_fz[:, :, i]
    return jac


def condition_number(robot: Robot, geometry: Geometry, y: np.ndarray):
    """(condition number, sign of det) of the scaled reduced IK Jacobian at y (n, 6, 3).

    Rows of K are scaled to dimensionless forces and moments, the null vectors to
    unit length in (fx/force, fz/force, L0/length).  kappa_F = |K|_F |K^-1|_F lies
    between kappa_2 and 6 kappa_2 and needs one 6x6 LU instead of an SVD.  The
    sign of det K is constant along a solution branch between singularities: a
    change of sign between neighbouring poses means the branch was left through
    a singularity.  Infinite condition (and sign 0) where K is singular.
    """
    scales = Scales.of(robot)
    m_fx, m_fz = wrench_columns(geometry)
    y = np.ascontiguousarray(y, dtype=float).reshape(-1, robot.n_cables, 3)
    cond, sign = np.empty(len(y)), np.empty(len(y))
    _kernel.condition_batch(m_fx, m_fz, y, robot.cable_weights, robot.stiffnesses,
                            scales.force, scales.moment, scales.length, cond, sign)
    return cond, sign


@dataclass
class NewtonResult:
    """Outcome of a batched Newton solve over n poses.

    ``y``: (n, 6, 3) last iterate; ``converged``: (n,) bool; ``iterations``: (n,);
    ``residual``: (n,) largest scaled residual; ``condition``: (n,) condition number
    of the scaled reduced Jacobian at ``y`` (inf where singular or not converged);
    ``determinant_sign``: (n,) sign of its determinant (0 where not converged).
    """

    y: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    condition: np.ndarray
    determinant_sign: np.ndarray

    @property
    def singular(self) -> np.ndarray:
        """Converged, but with a near-singular Jacobian (condition > SINGULAR_CONDITION)."""
        return self.converged & ~(self.condition < SINGULAR_CONDITION)

    def take(self, index) -> "NewtonResult":
        return NewtonResult(
            self.y[index],
            self.converged[index],
            self.iterations[index],
            self.residual[index],
            self.condition[index],
            self.determinant_sign[index],
        )


def newton(
    robot: Robot,
    geometry: Geometry,
    y0: np.ndarray,
    *,
    max_iterations: int = 25,
    tolerance: float = TOLERANCE,
    w: float | np.ndarray | None = None,
    ea: float | np.ndarray | None = None,
    stall_after: int | None = None,
    backtracks: int = 0,
) -> NewtonResult:
    """Batched Newton-Raphson on the 18 IK equations of ``len(geometry)`` poses.

    ``y0``: (n, 6, 3) starting unknowns (fx [N], fz [N], rest length [m]), usually
    the solution of a neighbouring pose.  Converged when the largest scaled
    residual is below ``tolerance``.  Newton runs in (log fx, fz, log L0): fx and
    L0 stay positive (a cable cannot push; a rest length is positive) and a slack
    cable whose rest length doubles is followed in a few steps.  With
    ``backtracks`` > 0 (for seeds far from a solution), a step that does not lower
    the largest scaled residual is halved, up to that many times; seeded by a
    close neighbour, full steps are what follows a slack cable onto its long
    branch, so the default is 0.  ``w``, ``ea`` override the robot's cable weights
    per metre [N/m] and stiffnesses [N], one for all or one per cable (continuation).  ``stall_after``: from that
    iteration on, a pose whose residual did not at least halve in the last
    iteration is given up (Newton seeded by a close neighbour converges
    quadratically or not at all).
    """
    scales = Scales.of(robot)
    w = robot.cable_weights if w is None else np.broadcast_to(np.asarray(w, dtype=float), (robot.n_cables,)).copy()
    ea = robot.stiffnesses if ea is None else np.broadcast_to(np.asarray(ea, dtype=float), (robot.n_cables,)).copy()
    y = np.array(y0, dtype=float).reshape(-1, robot.n_cables, 3)
    n = y.shape[0]
    m_fx, m_fz = wrench_columns(geometry)
    active = ~geometry.degenerate & np.all(y[..., FX] > 0, axis=1) & np.all(y[..., L0] > 0, axis=1)
    converged = np.zeros(n, dtype=np.bool_)
    iterations = np.zeros(n, dtype=np.int64)
    res, condition, sign = np.full(n, np.inf), np.full(n, np.inf), np.zeros(n)
    _kernel.newton_batch(
        np.ascontiguousarray(geometry.x_b), np.ascontiguousarray(geometry.z_b), m_fx, m_fz,
        robot.platform_weight, y, active, w, ea, tolerance, int(max_iterations),
        -1 if stall_after is None else int(stall_after), int(backtracks), MAX_LOG_STEP,
        scales.force, scales.moment, scales.length, *distribution_limits(robot), distribution_sharpness(robot),
        converged, iterations, res, condition, sign,
    )
    return NewtonResult(y, converged, iterations, res, condition, sign)


# --------------------------------------------------------------------------------
# A first solution at a pose with no neighbour, and the search for all solutions.


def straight_wrench(geometry: Geometry) -> np.ndarray:
    """(poses, 6, n) wrench on the platform per newton of tension of each
    straight cable (fx = tau x_b / chord, fz = tau z_b / chord)."""
    chord = np.sqrt(geometry.x_b**2 + geometry.z_b**2)
    m_fx, m_fz = wrench_columns(geometry)
    return (m_fx * geometry.x_b[:, None, :] + m_fz * geometry.z_b[:, None, :]) / chord[:, None, :]


def rigid_statics(robot: Robot, geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Tensions of rigid massless cables, from the 6x6 wrench matrix.

    Returns (tensions (n, 6) [N], feasible (n,)): feasible when the wrench matrix is
    invertible and every tension is positive.
    """
    per_tension = straight_wrench(geometry)
    rhs = np.zeros((len(geometry), 6))
    rhs[:, 2] = robot.platform_weight
    if robot.redundant:
        return _rigid_distribution(robot, per_tension, rhs)
    try:  # all at once; one singular matrix makes numpy refuse the batch
        tensions = np.linalg.solve(per_tension, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        tensions = np.full((len(geometry), robot.n_cables), np.nan)
        for j in range(len(geometry)):
            try:
                tensions[j] = np.linalg.solve(per_tension[j], rhs[j])
            except np.linalg.LinAlgError:
                pass
    feasible = np.all(np.isfinite(tensions), axis=1) & np.all(tensions > 0, axis=1)
    return tensions, feasible


def distribution_limits(robot: Robot) -> tuple[np.ndarray, float]:
    """(each cable's largest tension (n,), floor of fx) [N] between which the
    tension distribution of a redundant robot centres its cables
    (docs/method.md, section 11): the cables' max_tension and the escape
    bound's fx."""
    return robot.max_tensions, robot.escape_fx_fraction * robot.platform_weight


def _rigid_distribution(robot: Robot, per_tension: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rigid massless statics of a redundant robot: the tensions that maximise the
    smallest normalised margin s (tau_i - floor >= s t_max_i, t_max_i - tau_i >=
    s t_max_i) among those that hold the platform, a linear program per pose
    (scipy's HiGHS), the rigid limit of the distribution.  Feasible when s > 0."""
    t_max, floor = distribution_limits(robot)
    tensions = np.full((len(rhs), robot.n_cables), np.nan)
    feasible = np.zeros(len(rhs), dtype=bool)
    for p in range(len(rhs)):
        found = _max_min_tensions(per_tension[p], rhs[p], t_max, floor)
        if found is not None:
            tensions[p] = found[0]
            feasible[p] = found[1] > 0.0
    return tensions, feasible


def _max_min_tensions(per_tension: np.ndarray, rhs: np.ndarray, t_max: np.ndarray, floor: float):
    """(tensions [N], s) of the linear program max s subject to per_tension tau =
    rhs, tau_i - floor >= s t_max_i, t_max_i - tau_i >= s t_max_i, t_max (n,)
    each cable's limit (scipy's HiGHS); None where it has no solution."""
    from scipy.optimize import linprog

    n_c = per_tension.shape[1]
    if not np.all(np.isfinite(per_tension)):
        return None
    # Unknowns (tau / T, s), T the largest limit; maximise s.  Each cable's
    # rows are its margins over T: (tau_i - floor) / T >= s t_max_i / T and
    # (t_max_i - tau_i) / T >= s t_max_i / T.
    scale = float(np.max(t_max))
    share = np.asarray(t_max, dtype=float) / scale
    cost = np.zeros(n_c + 1)
    cost[-1] = -1.0
    eye = np.eye(n_c)
    upper = np.vstack([np.hstack([-eye, share[:, None]]), np.hstack([eye, share[:, None]])])
    bound = np.concatenate([np.full(n_c, -floor / scale), share])
    lp = linprog(cost, A_ub=upper, b_ub=bound, A_eq=np.hstack([per_tension, np.zeros((6, 1))]), b_eq=rhs / scale,
                 bounds=[(None, None)] * n_c + [(None, 1.0)], method="highs")
    if lp.status != 0:
        return None
    return lp.x[:n_c] * scale, float(lp.x[-1])


#: The soft minimum's sharpness at the start of a redundant robot's tension
#: distribution (docs/method.md, section 11): KAPPA_SCALE over the robot's best
#: smallest margin s* at its reference pose (the rigid linear program), so that
#: 1/kappa is 1 % of the margins the robot works with, within
#: [ik_kernel.KAPPA_START, ik_kernel.KAPPA_MAX / KAPPA_GROWTH] (200 to 3200).
KAPPA_SCALE = 100.0


def distribution_sharpness(robot: Robot, max_tension: float | np.ndarray | None = None,
                           min_tension: float | None = None) -> float:
    """The soft minimum's starting kappa of ``robot``'s tension distribution
    with these limits [N] (None: the robot's, ik.distribution_limits; a
    ``max_tension`` number is every cable's, an (n,) array each cable's own):
    KAPPA_SCALE / s*, s* the largest smallest normalised margin of rigid
    massless cables at the robot's reference pose (its ``cross_section``
    start and altitude, level), clipped to [200, 3200]; 200 where that pose has
    no positive s* and for robots of 6 cables or fewer (whose kernels do not
    read it).  Computed once per robot and limits."""
    t_max, floor = distribution_limits(robot)
    if max_tension is not None:
        t_max = np.broadcast_to(np.asarray(max_tension, dtype=float), (robot.n_cables,))
    floor = float(floor if min_tension is None else min_tension)
    return robot.derived(("distribution_sharpness", tuple(t_max.tolist()), floor),
                         lambda: _sharpness(robot, t_max, floor))


def _sharpness(robot: Robot, t_max: np.ndarray, floor: float) -> float:
    low, high = _kernel.KAPPA_START, _kernel.KAPPA_MAX / _kernel.KAPPA_GROWTH
    kappa = low
    if robot.n_cables > 6 and t_max.min() > 0.0:
        x, y = robot.start_xy
        geometry = pose_geometry(robot, np.array([[x, y, robot.section_altitude]]))
        rhs = np.zeros(6)
        rhs[2] = robot.platform_weight
        found = _max_min_tensions(straight_wrench(geometry)[0], rhs, t_max, floor)
        if found is not None and found[1] > 0.0:
            kappa = float(np.clip(KAPPA_SCALE / found[1], low, high))
    return kappa


def straight_guess(geometry: Geometry, tensions: np.ndarray) -> np.ndarray:
    """Unknowns (n, 6, 3) of straight inextensible cables with the given tensions."""
    chord = np.sqrt(geometry.x_b**2 + geometry.z_b**2)
    return np.stack([tensions * geometry.x_b / chord, tensions * geometry.z_b / chord, chord], axis=-1)


def continuation(
    robot: Robot,
    geometry: Geometry,
    y_start: np.ndarray,
    *,
    start: float = 1e-3,
    max_steps: int = 80,
) -> tuple[NewtonResult, int]:
    """Follow solutions from nearly weightless, nearly rigid cables to the real ones.

    Homotopy parameter lam in (0, 1]: cable weight lam w and stiffness EA / lam.
    Steps grow geometrically while Newton converges and are halved when it fails.
    One pose (geometry of length 1).  Returns (result at lam = 1, Newton iterations
    spent in total).  ``start`` is not smaller because dx/dfx loses its digits
    to cancellation when w L0 / fx drops below about 1e-6.
    """
    w, ea = robot.cable_weights, robot.stiffnesses
    lam, factor = start, 10.0
    y = y_start.copy()
    total = 0
    result = newton(robot, geometry, y, w=lam * w, ea=ea / lam, backtracks=FAR_BACKTRACKS)
    total += int(result.iterations.sum())
    if not result.converged[0]:
        return result, total
    y = result.y
    for _ in range(max_steps):
        if lam >= 1.0:
            break
        trial = min(1.0, lam * factor)
        result = newton(robot, geometry, y, w=trial * w, ea=ea / trial, backtracks=FAR_BACKTRACKS)
        total += int(result.iterations.sum())
        if result.converged[0]:
            lam, y = trial, result.y
            factor = min(factor * 2.0, 10.0)
        else:
            factor = np.sqrt(factor)
            if factor < 1.0 + 1e-4:
                break
    if lam < 1.0:
        result.converged[:] = False
        return result, total
    final = newton(robot, geometry, y, backtracks=FAR_BACKTRACKS)
    return final, total + int(final.iterations.sum())


def first_solution(robot: Robot, geometry: Geometry) -> tuple[NewtonResult, int]:
    """IK solution of one pose with no known neighbour: rigid massless statics, then
    continuation on cable weight and stiffness.  Where the rigid tensions are not
    all positive, the continuation starts from tensions clipped to a tenth of the
    platform weight."""
    tensions, _ = rigid_statics(robot, geometry)
    floor = 0.1 * robot.platform_weight
    tensions = np.where(np.isfinite(tensions), np.maximum(tensions, floor), floor)
    guess = straight_guess(geometry, tensions)
    direct = newton(robot, geometry, guess, backtracks=FAR_BACKTRACKS)
    if direct.converged[0]:
        return direct, int(direct.iterations.sum())
    result, spent = continuation(robot, geometry, guess)
    return result, spent + int(direct.iterations.sum())


def search_solutions(
    robot: Robot,
    geometry: Geometry,
    known: np.ndarray | None = None,
    *,
    n_seeds: int = 600,
    seed: int = 0,
    max_iterations: int = 60,
) -> tuple[NewtonResult, int]:
    """Look for every IK solution of one pose by a batched multi-start Newton.

    Seeds perturb a known solution (or the rigid guess): rest lengths of random
    subsets of cables multiplied by factors up to 100 (the long, slack branches),
    forces by factors in [0.05, 3].  Seeds are reproducible (``seed``).  Returns
    the distinct converged solutions (as one NewtonResult over them) and the
    Newton iterations spent.
    """
    rng = np.random.default_rng(seed)
    if known is None:
        tensions, _ = rigid_statics(robot, geometry)
        floor = 0.1 * robot.platform_weight
        tensions = np.where(np.isfinite(tensions), np.maximum(tensions, floor), floor)
        known = straight_guess(geometry, tensions)
    n_c = robot.n_cables
    base = np.asarray(known, dtype=float).reshape(1, n_c, 3)
    seeds = np.repeat(base, n_seeds, axis=0)
    chosen = rng.random((n_seeds, n_c)) < rng.uniform(0.15, 0.85, (n_seeds, 1))
    stretch = np.exp(rng.uniform(np.log(1.001), np.log(100.0), (n_seeds, n_c)))
    seeds[..., L0] = np.where(chosen, base[..., L0] * stretch, base[..., L0])
    seeds[..., FX] *= np.exp(rng.uniform(np.log(0.05), np.log(3.0), (n_seeds, n_c)))
    seeds[..., FZ] *= np.exp(rng.uniform(np.log(0.05), np.log(3.0), (n_seeds, n_c)))
    seeds[0] = base[0]
    geo = geometry.take(np.zeros(n_seeds, dtype=int))
    result = newton(robot, geo, seeds, max_iterations=max_iterations, backtracks=FAR_BACKTRACKS)
    spent = int(result.iterations.sum())
    distinct: list[int] = []
    for j in np.flatnonzero(result.converged):
        if all(not _same_solution(result.y[j], result.y[k]) for k in distinct):
            distinct.append(j)
    # Shortest cables first: the branch of practical interest leads.
    distinct.sort(key=lambda j: float(result.y[j][:, L0].sum()))
    idx = np.array(distinct, dtype=int)
    return result.take(idx), spent


#: Newton iterations that take a member of a redundant pose's family to a
#: stationary point of its distribution (_families); at CoGiRo-size-8's
#: (7, 5, 3) m the search's members took 8 to 807.
MAXIMISER_ITERATIONS = 1000
#: Relative difference of every rest length (but the escaped cables') under
#: which two stationary members within the tension limits are of one family
#: (_families).
FAMILY_RTOL = 0.1


def _families(robot: Robot, geometry: Geometry, members: np.ndarray) -> NewtonResult:
    """What all_solutions lists for a redundant pose (docs/method.md, section
    11, "n > 6: every solution"): one member per family reached from
    ``members`` (k, n, 3), shortest cables first.

    Each member goes on to a stationary point of the distribution (up to
    MAXIMISER_ITERATIONS); one that does not get there (a cable at the fx
    floor, its rest length kilometres long, where the ascent crawls) is left
    out.  A family is told by which cables are beyond the escape bound and by
    its other rest lengths, which agree to FAMILY_RTOL; members that break
    the tension limits [fx floor, max tension] are one family with the same
    cables escaped (the ascent stops as soon as no member is decided to meet
    them, anywhere on the family).  The member with the largest smallest
    tension margin stands for its family.

    Why: the search's members lie wherever its 60 iterations left them (at
    CoGiRo-size-8's (7, 5, 3) m its 50 were distinct to 1e-6); where a nearly
    slack cable has the smallest margin, Phi is flat to 1e-9 along the other
    cables' internal forces, and the stationary points spread over
    centimetres (75 at frame-8-fully-constrained's (10.85, 4.93, 5.03) m)."""
    geo = geometry.take(np.zeros(len(members), dtype=int))
    polished = newton(robot, geo, members, max_iterations=MAXIMISER_ITERATIONS, backtracks=FAR_BACKTRACKS)
    stationary = polished.converged & (polished.iterations < MAXIMISER_ITERATIONS)
    t_max, floor = distribution_limits(robot)
    q = cable_quantities(robot, geo, polished.y)
    highest = np.maximum(q["tension_at_winch"], q["tension_at_platform"])
    margin = np.minimum(((t_max - highest) / t_max).min(axis=1), ((polished.y[..., FX] - floor) / t_max).min(axis=1))
    rest = polished.y[..., L0]
    x_b, z_b = np.ascontiguousarray(geo.x_b), np.ascontiguousarray(geo.z_b)
    families: dict[tuple, list[list[int]]] = {}
    for j in sorted(np.flatnonzero(stationary), key=lambda j: float(rest[j].sum())):
        escaped = tuple(bool(_kernel.escape_margin(polished.y[j, i:i + 1], x_b[j, i:i + 1], z_b[j, i:i + 1],
                                                   robot.platform_weight, robot.escape_rest_ratio,
                                                   robot.escape_fx_fraction) > 0.0) for i in range(robot.n_cables))
        groups = families.setdefault(escaped, [])
        kept = ~np.array(escaped)
        for group in groups:
            both_out = margin[j] < 0.0 and all(margin[k] < 0.0 for k in group)
            if both_out or np.all(np.abs(rest[j] - rest[group[0]])[kept] <= FAMILY_RTOL * rest[group[0]][kept]):
                group.append(j)
                break
        else:
            groups.append([j])
    chosen = [max(group, key=lambda j: margin[j]) for groups in families.values() for group in groups]
    if not chosen:  # none stationary: the best of those that solve the equations
        chosen = [max(np.flatnonzero(polished.converged), key=lambda j: margin[j])] if polished.converged.any() else []
    chosen.sort(key=lambda j: float(rest[j].sum()))
    return polished.take(np.array(chosen, dtype=int))


def _same_solution(a: np.ndarray, b: np.ndarray, rtol: float = 1e-6) -> bool:
    scale = np.maximum(np.abs(a), np.abs(b)) + np.array([1.0, 1.0, 1e-3])
    return bool(np.all(np.abs(a - b) <= rtol * scale))


# --------------------------------------------------------------------------------
# Public single-pose API.


@dataclass(frozen=True)
class IKSolution:
    """One IK solution of a pose, SI units; arrays of shape (6,), cable order."""

    fx: np.ndarray  # N
    fz: np.ndarray  # N
    rest_length: np.ndarray  # m
    tension_at_winch: np.ndarray  # N
    tension_at_platform: np.ndarray  # N
    lowest_point_z: np.ndarray  # m, world altitude
    residual: float  # largest scaled residual of the 18 equations
    condition_number: float  # of the scaled reduced Jacobian
    iterations: int
    flags: tuple[str, ...]  # e.g. "tension_above_limit", "below_ground", "near_singular", "escaped"
    #: A robot of fewer than six cables (kinematics.crane): the orientation
    #: solved (roll, pitch, yaw) [rad] and the names of its free angles.
    rpy: tuple[float, float, float] | None = None
    free_angles: tuple[str, ...] = ()

    @property
    def unknowns(self) -> np.ndarray:
        """(6, 3) array of (fx, fz, rest_length), the form Newton takes as a seed."""
        return np.stack([self.fx, self.fz, self.rest_length], axis=-1)

    def as_dict(self) -> dict:
        return {
            "fx": self.fx.tolist(),
            "fz": self.fz.tolist(),
            "rest_length": self.rest_length.tolist(),
            "tension_at_winch": self.tension_at_winch.tolist(),
            "tension_at_platform": self.tension_at_platform.tolist(),
            "lowest_point_z": self.lowest_point_z.tolist(),
            "residual": float(self.residual),
            "condition_number": float(self.condition_number),
            "iterations": int(self.iterations),
            "flags": list(self.flags),
        } | ({} if self.rpy is None else {"rpy": list(self.rpy), "free_angles": list(self.free_angles)})


def cable_quantities(robot: Robot, geometry: Geometry, y: np.ndarray) -> dict[str, np.ndarray]:
    """Tensions at both ends and lowest-point altitudes (world) of solutions y (n, 6, 3)."""
    w, ea = robot.cable_weights, robot.stiffnesses
    fx, fz, l0 = y[..., FX], y[..., FZ], y[..., L0]
    return {
        "tension_at_winch": cable.tension_at_winch(fx, fz, l0, w),
        "tension_at_platform": cable.tension_at_platform(fx, fz),
        "lowest_point_z": robot.winches[:, 2] + cable.lowest_point(fx, fz, l0, w, ea, geometry.z_b),
    }


def escape_margin(robot: Robot, geometry: Geometry, y: np.ndarray) -> np.ndarray:
    """(n,) margin of the escape bound of solutions y (n, 6, 3), positive where a
    cable's rest length exceeds the robot's escape ratio times its chord or its fx
    is below its escape fraction of the platform weight: ik_kernel.escape_margin,
    the kernels' own formula, per pose."""
    y = np.ascontiguousarray(y, dtype=float).reshape(-1, robot.n_cables, 3)
    x_b, z_b = np.ascontiguousarray(geometry.x_b), np.ascontiguousarray(geometry.z_b)
    return np.array([_kernel.escape_margin(y[p], x_b[p], z_b[p], robot.platform_weight, robot.escape_rest_ratio,
                                           robot.escape_fx_fraction) for p in range(len(y))])


def solution_flags(robot: Robot, quantities: dict, condition: float, escaped: bool = False) -> list[str]:
    """Workspace conditions a solution violates, from its cable_quantities (one pose),
    condition number and escape bound: tension_above_limit (some cable above its
    own max_tension), below_ground, near_singular, escaped."""
    flags = []
    if np.any(np.maximum(quantities["tension_at_winch"], quantities["tension_at_platform"]) > robot.max_tensions):
        flags.append("tension_above_limit")
    if quantities["lowest_point_z"].min() < robot.ground_altitude:
        flags.append("below_ground")
    if not condition < SINGULAR_CONDITION:
        flags.append("near_singular")
    if escaped:
        flags.append("escaped")
    return flags


def _solutions_of(robot: Robot, geometry: Geometry, result: NewtonResult) -> list[IKSolution]:
    solutions = []
    pose = geometry.take([0])
    for j in np.flatnonzero(result.converged):
        q = cable_quantities(robot, pose, result.y[j : j + 1])
        q = {k: v[0] for k, v in q.items()}
        escaped = bool(escape_margin(robot, pose, result.y[j : j + 1])[0] > 0.0)
        flags = solution_flags(robot, q, result.condition[j], escaped)
        solutions.append(
            IKSolution(
                fx=result.y[j, :, FX].copy(),
                fz=result.y[j, :, FZ].copy(),
                rest_length=result.y[j, :, L0].copy(),
                residual=float(result.residual[j]),
                condition_number=float(result.condition[j]),
                iterations=int(result.iterations[j]),
                flags=tuple(flags),
                **q,
            )
        )
    return solutions


def solve_ik(
    robot: Robot,
    position,
    orientation=None,
    all_solutions: bool = False,
    initial_guess=None,
    search_seeds: int = 600,
) -> list[IKSolution]:
    """IK of one pose: G at ``position`` [m], ``orientation`` None (identity), a 3x3
    matrix, a quaternion (x, y, z, w) or (roll, pitch, yaw) [rad].

    Without ``initial_guess`` ((6, 3) fx, fz, rest length) the first solution comes
    from rigid statics and continuation.  ``all_solutions`` adds a multi-start search
    and returns every distinct solution found, shortest cables first; the search
    also runs, with ``search_seeds`` seeds (0: none), when the straight-cable
    start fails (a slack cable).  An empty list means no solution was reached;
    a degenerate pose (a platform point straight below its winch) raises
    :class:`PoseError`.
    """
    position = as_position(position)
    rotation = as_rotation(orientation)
    if robot.n_cables < 6:
        raise ConfigError(f"robot: {robot.name} has {robot.n_cables} cables, whose free angles this IK does not "
                          "solve: kinematics.crane.solve_ik does (cdpr_workspace.solve_ik is that one)")
    geometry = pose_geometry(robot, position[None, :], rotation)
    if geometry.degenerate[0]:
        raise PoseError("position: a platform point is straight below its winch (degenerate pose)")
    if initial_guess is not None:
        guess = np.asarray(initial_guess, dtype=float).reshape(1, robot.n_cables, 3)
        result = newton(robot, geometry, guess)
        if not result.converged[0]:
            result, _ = first_solution(robot, geometry)
    else:
        result, _ = first_solution(robot, geometry)
    if not all_solutions and (result.converged[0] or not search_seeds):
        return _solutions_of(robot, geometry, result)
    # No solution from the straight-cable start (typically a rigid tension is
    # negative: that cable is slack and hangs on a long branch) or all solutions
    # asked for: multi-start search.
    known = result.y[0] if result.converged[0] else None
    found, _ = search_solutions(robot, geometry, known, n_seeds=search_seeds)
    if not all_solutions:
        return _solutions_of(robot, geometry, found)[:1]
    if robot.redundant:  # one member per family, distinct and sorted already
        return _solutions_of(robot, geometry, _families(robot, geometry,
                                                        np.concatenate([result.y[result.converged], found.y])))
    merged = list(_solutions_of(robot, geometry, result))
    for sol in _solutions_of(robot, geometry, found):
        if all(not _same_solution(sol.unknowns, other.unknowns) for other in merged):
            merged.append(sol)
    merged.sort(key=lambda s: float(s.rest_length.sum()))
    return merged
