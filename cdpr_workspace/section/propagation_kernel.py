"""Compiled border propagation (docs/method.md, section 5), on a sparse grid.

The algorithm, in the paper's words, as the functions below implement it:

1. Grid: the poses (x, y) = start + alpha (i, j) of the bounding region, padded
   by one ring of cells that count as out with condition ``region``.  A cell is
   stored only once the propagation touches it: an open-addressing hash table
   maps its id (i - i_lo) * ny + (j - j_lo) to a slot of flat arrays (status,
   primary condition, condition mask, kept solution, own-solution and examined
   flags), so memory follows the border's length, not the section's area.
2. Solving a pose (:func:`solve_pose`): Newton from the solution of its own
   of an adjacent pose (a failed pose hands none on); it must converge on the
   seed's branch (same sign of the determinant of the reduced Jacobian).  When the pose beyond the seed on the
   same line has a solution of its own on that branch, Newton first starts from
   the linear extrapolation of the two (:func:`predict`), whose solution is kept
   when Newton corrected the prediction by less than the prediction moved from
   the seed; otherwise (a larger correction is a jump to another solution, or
   Newton did not converge) Newton starts from the seed as without prediction.
   Where that does not reach the seed's branch, a continuation retry in
   RETRY_SUBSTEPS sub-steps from the seed's pose; a retry that fails is
   labelled ``singular`` when the branch folded on the way (a sign change, or
   the condition number grew FOLD_GROWTH times), else ``no_solution``.  A
   converged pose with a condition number above SINGULAR_CONDITION is
   ``singular``.  A pose that fails is retried from its other in neighbours'
   solutions on other branches (SEED_DISTINCT) before it is declared out; a
   pose with no solved neighbour waits (:func:`_solve_cells`).
3. A solved pose is *in* when no optional condition holds (built-in margins from
   :func:`conditions.margin_of`; custom conditions are evaluated by the caller
   between the two halves of a wave).
4. Initialisation (:func:`march`): from the start pose, step along +x, -x, +y,
   -y (one batch per step) until the status flips; both poses of every flip go
   to the work list L.
5. Propagation, in waves (:func:`run_waves`): the unexamined poses of L form a
   wave; every unknown pose of their alpha sets (8 neighbours) is solved, each
   seeded by a neighbour's own solution chosen before its round of the wave
   starts (orthogonal neighbours first), so a wave's result does not depend on
   the order of its poses, nor on the number of threads that solve them
   (:func:`_solve_parallel`).  The wave's *alpha parts of the border*
   (poses whose alpha set holds both in and out poses) are stored, and their
   unexamined alpha sets make the next wave.  Padding cells met there are
   reported (condition ``region``), never solved.

The kernels return to Python between chunks of work (CHUNK_POSES solved poses),
when the arrays need to grow, and when the pose budget is reached; Python checks
the time budget, the caller's cancel and reports progress there.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..compiled.jit import claim, kernel, prange
from ..kinematics.continuation import RobotData
from ..kinematics.crane_kernel import crane_geometry, newton_crane, solution_rows
from ..kinematics.continuation_kernel import request_workspace
from ..kinematics.ik_kernel import STIFFNESS, escape_margin, newton_pose, pose_geometry_scalar, seed_only_into
from ..model.conditions import violated_bits

#: The robot and the section's plane as the propagation's kernels take them:
#: RobotData's slots (same names), then ``altitude``, the z of the platform's
#: reference point [m], and ``lever`` (6, 3), the attachment points turned by
#: the section's orientation, R b_i [m].  Flat, not nested: numba's parallel
#: regions take tuples of arrays and scalars only.
SectionData = NamedTuple("SectionData", [*RobotData.__annotations__.items(), ("altitude", float),
                                         ("lever", np.ndarray)])


class Labels(NamedTuple):
    """How a failed pose is labelled (docs/method.md, section 5)."""

    singular: int  # condition bit of "singular"
    no_solution: int  # condition bit of "no_solution"
    retry_substeps: int  # sub-steps of the continuation retry from the seed
    fold_growth: float  # condition-number growth over the seed's that labels a failure singular
    singular_condition: float  # condition number from which a solution is singular


class Cells(NamedTuple):
    """The grid's stored cells, one slot each (border._SparseGrid grows them)."""

    status: np.ndarray  # int8: UNKNOWN, IN, OUT
    primary: np.ndarray  # int16: primary condition bit of an out cell (-1: none)
    mask: np.ndarray  # int64: every condition bit violated
    kept: np.ndarray  # int64: the cell's solution in the Store (-1: none)
    own: np.ndarray  # bool: the solution was computed at this cell
    examined: np.ndarray  # bool
    padding: np.ndarray  # bool: the ring around the bounding region
    mark: np.ndarray  # int64: scratch of the waves


class Table(NamedTuple):
    """Open-addressing hash table from a cell's key to its slot."""

    keys: np.ndarray  # int64, EMPTY where free
    slots: np.ndarray  # int64
    slot_cell: np.ndarray  # int64: the key of each slot


class Store(NamedTuple):
    """The IK solutions the propagation keeps (border._Solutions grows them)."""

    y: np.ndarray  # (slots, rows, 3): per cable fx [N], fz [N], L0 [m]; a crane's orientation row (rad) last
    xy: np.ndarray  # (n, 2) the pose each was computed at [m]
    sign: np.ndarray  # (n,) sign of the reduced Jacobian's determinant: the branch
    condition: np.ndarray  # (n,) condition number


class Frame(NamedTuple):
    """The grid: cell (i, j) is the pose (start_x + i alpha, start_y + j alpha);
    a cell's key is (i - i_lo) ny + (j - j_lo)."""

    start_x: float  # [m]
    start_y: float  # [m]
    alpha: float  # grid step [m]
    i_lo: int
    j_lo: int
    ny: int


#: Batches of fewer poses are solved on the calling thread alone.
PARALLEL_MIN = 8
#: A pose that fails from its seed is retried from each further neighbour's own
#: solution that differs from every earlier candidate's by more than this in
#: :func:`distance` (Newton's variables): another branch, e.g. a slack sheet
#: over the taut one (docs/method.md, section 5).
SEED_DISTINCT = 0.5

UNKNOWN, IN, OUT = 0, 1, 2
EMPTY = -1
#: Outcomes of the kernels.
DONE, CHUNK, GROW, BUDGET, PENDING = 0, 1, 2, 3, 4
#: Counters shared with Python (an int64 array).
N_SLOTS, N_SOLUTIONS, SOLVED, ITERATIONS, RETRIES, WAVES, N_WORK, N_BORDER, N_PENDING, WAVE_STAGE = range(10)
N_COUNTERS = 10


# -- the sparse grid: hash table and slots ------------------------------------------


@kernel(refcounts=False)
def _hash(key, mask):
    x = np.uint64(key)
    x ^= x >> np.uint64(33)
    x *= np.uint64(0xFF51AFD7ED558CCD)
    x ^= x >> np.uint64(33)
    return np.int64(x & np.uint64(mask))


@kernel(refcounts=False)
def _probe(table_keys, key):
    """Index of ``key`` in the table, or of the empty entry where it would go."""
    mask = table_keys.size - 1
    h = _hash(key, mask)
    while table_keys[h] != key and table_keys[h] != EMPTY:
        h = (h + 1) & mask
    return h


@kernel(refcounts=False)
def lookup(table_keys, table_slots, key):
    """Slot of cell ``key``, or EMPTY."""
    h = _probe(table_keys, key)
    return table_slots[h] if table_keys[h] == key else EMPTY


@kernel(refcounts=False)
def lookup_many(table_keys, table_slots, keys, out):
    for n in range(keys.size):
        out[n] = lookup(table_keys, table_slots, keys[n])


@kernel(refcounts=False)
def rehash(old_keys, old_slots, table_keys, table_slots):
    """Insert every entry of the old table into a larger, empty one."""
    for n in range(old_keys.size):
        key = old_keys[n]
        if key == EMPTY:
            continue
        h = _probe(table_keys, key)
        table_keys[h] = key
        table_slots[h] = old_slots[n]


@kernel(refcounts=False)
def cell_slot(grid, cells, table, counters, key):
    """Slot of cell ``key``, created (unknown, or out with condition region for a
    padding cell) when it is new.  ``grid`` = (nx, ny, region bit)."""
    table_keys, table_slots, slot_cell = table
    h = _probe(table_keys, key)
    if table_keys[h] == key:
        return table_slots[h]
    slot = counters[N_SLOTS]
    counters[N_SLOTS] += 1
    table_keys[h] = key
    table_slots[h] = slot
    slot_cell[slot] = key
    nx, ny, region_bit = grid[0], grid[1], grid[2]
    i, j = key // ny, key % ny
    status, primary, condition_mask, kept, own, examined, padding, mark = cells
    mark[slot] = 0
    status[slot] = UNKNOWN
    primary[slot] = -1
    condition_mask[slot] = 0
    kept[slot] = -1
    own[slot] = False
    examined[slot] = False
    padding[slot] = i == 0 or j == 0 or i == nx - 1 or j == ny - 1
    if padding[slot]:
        status[slot] = OUT
        primary[slot] = region_bit
        condition_mask[slot] = np.int64(1) << region_bit
    return slot


# -- solving one pose ---------------------------------------------------------------


@kernel(refcounts=False)
def _round9(v):
    """As numpy's round(v, 9): grid coordinates print as they are meant."""
    return np.rint(v * 1e9) / 1e9


@kernel(refcounts=False)
def cell_xy(frame, key):
    """(x, y) of cell ``key``; ``frame`` = (sx, sy, alpha, i_lo, j_lo, ny)."""
    ny = frame.ny
    i = key // ny + frame.i_lo
    j = key % ny + frame.j_lo
    return _round9(frame.start_x + i * frame.alpha), _round9(frame.start_y + j * frame.alpha)


@kernel(refcounts=False)
def _newton_at(model, px, py, y, geo, ws, counters):
    """Newton at (px, py) from ``y`` (n, 3), in place; (converged, condition, sign).
    A crane's ``y`` (n + 1, 3) carries its orientation row (crane_kernel)."""
    x_b, z_b, m_fx, m_fz = geo
    for i in range(model.winches.shape[0]):
        if not (y[i, 0] > 0.0 and y[i, 2] > 0.0):
            return False, math.inf, 0.0
    if model.free.shape[0] > 0:
        converged, it, _, condition, sign = newton_crane(model, px, py, model.altitude, y, geo, ws,
                                                         model.max_iterations, model.stall_after, 0)
    else:
        if pose_geometry_scalar(px, py, model.altitude, model.lever, model.winches, model.degenerate_distance,
                                x_b, z_b, m_fx, m_fz):
            return False, math.inf, 0.0
        converged, it, _, condition, sign = newton_pose(
            x_b, z_b, m_fx, m_fz, model.platform_weight, y, model.cable_weight, model.stiffness, model.tolerance,
            model.max_iterations, model.stall_after, 0, model.max_log_step, model.force_scale, model.moment_scale,
            model.length_scale, ws)
    counters[ITERATIONS] += it
    if converged and escape_margin(y, x_b, z_b, model.platform_weight, model.escape_rest_ratio,
                                   model.escape_fx_fraction) > 0.0:
        return False, math.inf, 0.0  # an escaped solution is no solution of the workspace
    return converged, condition, sign


@kernel(refcounts=False)
def predict(seed_y, far_y, guess, cables):
    """First-order prediction at a pose from the seed's solution ``seed_y`` one
    step away and ``far_y`` two steps away on the same line: linear
    extrapolation in (log fx, fz, log L0), the variables of Newton's steps, and
    in the angles of a crane's orientation row (row ``cables``)."""
    for i in range(guess.shape[0]):
        if i == cables:
            for a in range(3):
                guess[i, a] = 2.0 * seed_y[i, a] - far_y[i, a]
            continue
        guess[i, 0] = seed_y[i, 0] * seed_y[i, 0] / far_y[i, 0]
        guess[i, 1] = 2.0 * seed_y[i, 1] - far_y[i, 1]
        guess[i, 2] = seed_y[i, 2] * seed_y[i, 2] / far_y[i, 2]


@kernel(refcounts=False)
def distance(a, b, force_scale, cables):
    """Largest difference between two solutions (n, 3) in Newton's variables:
    |log fx ratio|, |fz difference| / force_scale, |log L0 ratio|, and for a
    crane's orientation row (row ``cables``) the angles' differences [rad]."""
    d = 0.0
    for i in range(a.shape[0]):
        if i == cables:
            for c in range(3):
                d = max(d, abs(a[i, c] - b[i, c]))
            continue
        d = max(d, abs(math.log(a[i, 0] / b[i, 0])), abs(a[i, 1] - b[i, 1]) / force_scale,
                abs(math.log(a[i, 2] / b[i, 2])))
    return d


@kernel(refcounts=False)
def _copy(src, dst):
    """dst[:, :] = src for two solutions (6, 3), without the temporary copy
    numba makes for a slice assignment (an allocation)."""
    for i in range(src.shape[0]):
        for j in range(3):
            dst[i, j] = src[i, j]


@kernel(refcounts=False)
def solve_pose(model, labels, px, py, guess, predicted, seed_y, seed_xy, seed_sign, seed_condition, y, geo, ws,
               trial, counters):
    """Solve the pose (px, py) from a seed solution; the solution goes to ``y``
    (6, 3), ``trial`` (6, 3) is scratch.

    With ``predicted``, Newton starts from ``guess`` (:func:`predict`); its
    solution is taken when it is on the seed's branch and Newton corrected the
    prediction by less than the prediction moved from the seed's solution (in
    :func:`distance`; a larger correction is a jump to another solution).
    Otherwise, and without prediction, Newton starts from the seed's solution
    ``seed_y``, as it would without prediction; where that does not reach the
    seed's branch, the continuation retry from the seed follows.
    Returns (fine, sign, condition, label): ``fine`` when a regular solution on
    the seed's branch was reached, else ``label`` is the failure's condition bit
    (labels = (singular bit, no_solution bit, substeps, fold growth, singular
    condition)).
    """
    i_singular, i_no_solution = labels.singular, labels.no_solution
    nc = model.winches.shape[0]
    substeps, fold_growth, singular_condition = labels.retry_substeps, labels.fold_growth, labels.singular_condition
    counters[SOLVED] += 1
    good = False
    if predicted:
        _copy(guess, y)
        converged, condition, sign = _newton_at(model, px, py, y, geo, ws, counters)
        good = (converged and sign == seed_sign
                and distance(y, guess, model.force_scale, nc) <= distance(guess, seed_y, model.force_scale, nc))
    if not good:
        _copy(seed_y, y)
        converged, condition, sign = _newton_at(model, px, py, y, geo, ws, counters)
        good = converged and sign == seed_sign
    label = np.int64(-1)
    if not good:
        counters[RETRIES] += 1
        _copy(seed_y, y)
        last_condition = seed_condition
        flipped = False
        alive = True
        for k in range(1, substeps + 1):
            t = k / substeps
            _copy(y, trial)
            c_ok, c_condition, c_sign = _newton_at(model, seed_xy[0] + t * (px - seed_xy[0]),
                                                   seed_xy[1] + t * (py - seed_xy[1]), trial, geo, ws, counters)
            if c_ok and c_sign == seed_sign:
                _copy(trial, y)
                last_condition = c_condition
                condition = c_condition
            else:
                flipped = flipped or c_ok
                alive = False
                break
        good = alive
        sign = seed_sign
        if not alive:
            label = i_singular if (flipped or last_condition >= fold_growth * seed_condition) else i_no_solution
    if good and not condition < singular_condition:
        return False, sign, condition, i_singular
    return good, sign, condition, label


@kernel(refcounts=False)
def condition_mask(model, codes, limits, px, py, y, geo, ws):
    """Bit mask of the built-in optional conditions violated by solution ``y`` at
    (px, py); ``codes[k]`` is the margin code of bit k (0: not a built-in)."""
    x_b, z_b, m_fx, m_fz = geo
    if model.free.shape[0] > 0:  # the pose's own orientation (the crane's lever is per pose)
        crane = ws[21]
        crane_geometry(model, px, py, model.altitude, y[model.winches.shape[0]], geo, crane[7], crane[0])
    else:
        pose_geometry_scalar(px, py, model.altitude, model.lever, model.winches, model.degenerate_distance,
                             x_b, z_b, m_fx, m_fz)
    return violated_bits(codes, limits, y, model.winches, model.cable_weight, model.stiffness, x_b, z_b, m_fx, m_fz,
                         ws[STIFFNESS])


@kernel(refcounts=False)
def _add_counters(local, counters):
    """The threads' counts (one row of ``local`` per thread) of poses solved,
    Newton iterations and retries, added to ``counters``."""
    for k in (SOLVED, ITERATIONS, RETRIES):
        for t in range(local.shape[0]):
            counters[k] += local[t, k]


#: solve_points' ``ground``: no ground's pass; the ground's pass from the
#: tension optimum; the ground's pass alone, from the seed
#: (ik_kernel.seed_only_into).
NO_GROUND_PASS, GROUND_PASS, GROUND_ONLY = 0, 1, 2


@kernel
def solve_points(model, labels, limits, ground, xy, seed_ids, store, out_y, fine, sign, condition, label, counters,
                 threads):
    """:func:`solve_pose` at each (x, y) of ``xy`` (n, 2) from stored solutions
    ``seed_ids``; ``store`` = (y, xy, sign, condition) of the kept solutions;
    ``limits`` the request's (conditions.limits_vector: a redundant robot's
    distribution takes the cables' largest tensions from its end); with
    ``ground`` GROUND_PASS, a redundant robot's distribution runs the ground's
    pass (continuation_kernel.request_workspace), which the waves leave to the
    section's border poses (border._Propagation.lift); with GROUND_ONLY, that
    pass alone from the seed (a lifted neighbour's member: polygons.locate,
    the lift's flood); with NO_GROUND_PASS, not.  On ``threads``
    threads from PARALLEL_MIN poses, each taking the next pose when it is
    free; a pose's result depends on its seed alone."""
    local = np.zeros((threads if xy.shape[0] >= PARALLEL_MIN else 1, N_COUNTERS), dtype=np.int64)
    if local.shape[0] > 1:
        _points_parallel(model, labels, limits, ground, xy, seed_ids, store, out_y, fine, sign, condition, label,
                         local, np.zeros(1, dtype=np.int64))
    else:
        _points_claimed(model, labels, limits, ground, xy, seed_ids, store, out_y, fine, sign, condition, label,
                        local[0], np.zeros(1, dtype=np.int64))
    _add_counters(local, counters)


@kernel
def _points_claimed(model, labels, limits, ground, xy, seed_ids, store, out_y, fine, sign, condition, label, counters,
                    next_pose):
    """:func:`solve_points` at the poses this thread claims from the shared
    ``next_pose`` (:func:`jit.claim`) until none is left."""
    store_y, store_xy, store_sign, store_condition = store
    nc = model.winches.shape[0]
    geo = (np.empty(nc), np.empty(nc), np.empty((6, nc)), np.empty((6, nc)))
    ws = request_workspace(model, limits, ground != NO_GROUND_PASS)
    if ground == GROUND_ONLY:
        seed_only_into(ws)
    trial = np.empty((solution_rows(model), 3))
    while True:
        n = claim(next_pose)
        if n >= xy.shape[0]:
            break
        s = seed_ids[n]
        fine[n], sign[n], condition[n], label[n] = solve_pose(
            model, labels, xy[n, 0], xy[n, 1], store_y[s], False, store_y[s], store_xy[s], store_sign[s],
            store_condition[s], out_y[n], geo, ws, trial, counters)


@kernel(parallel=True)
def _points_parallel(model, labels, limits, ground, xy, seed_ids, store, out_y, fine, sign, condition, label, local,
                     next_pose):
    """:func:`_points_claimed` on local.shape[0] threads, each counting into its
    row of ``local`` (arrays from the caller, as for :func:`_solve_parallel`)."""
    for t in prange(local.shape[0]):
        _points_claimed(model, labels, limits, ground, xy, seed_ids, store, out_y, fine, sign, condition, label,
                        local[t], next_pose)


# -- solving the unknown cells of a batch -------------------------------------------


@kernel
def _solve_claimed(model, labels, codes, limits, xy, seeds, first_in, far, store, out_y, fine, sign, condition, label,
                   mask, counters, next_pose):
    """:func:`solve_pose` and the built-in conditions' mask at the poses of
    ``xy`` (n, 2) this thread claims from the shared ``next_pose``
    (:func:`jit.claim`) until none is left, each from its first seed
    ``seeds[m, 1]`` (``seeds[m, 0]`` candidates: a neighbour's own solution,
    then those of its in neighbours), predicted with ``far[m]`` when that is
    not -1; where that fails, from each further candidate that differs from
    the in candidates before it (SEED_DISTINCT; the first seed counts when it
    is in), the first failure's label kept when every one fails."""
    store_y, store_xy, store_sign, store_condition = store
    nc = model.winches.shape[0]
    geo = (np.empty(nc), np.empty(nc), np.empty((6, nc)), np.empty((6, nc)))
    ws = request_workspace(model, limits, False)
    guess, trial = np.empty((solution_rows(model), 3)), np.empty((solution_rows(model), 3))
    while True:
        m = claim(next_pose)
        if m >= xy.shape[0]:
            break
        if seeds[m, 0] == 0:
            continue
        s = seeds[m, 1]
        if far[m] >= 0:
            predict(store_y[s], store_y[far[m]], guess, nc)
        fine[m], sign[m], condition[m], label[m] = solve_pose(
            model, labels, xy[m, 0], xy[m, 1], guess, far[m] >= 0, store_y[s], store_xy[s], store_sign[s],
            store_condition[s], out_y[m], geo, ws, trial, counters)
        for c in range(2, seeds[m, 0] + 1):
            if fine[m]:
                break
            s = seeds[m, c]
            distinct = True  # from the in candidates tried before it (the first seed when it is in)
            for d in range(1 if first_in[m] else 2, c):
                distinct = distinct and distance(store_y[s], store_y[seeds[m, d]], model.force_scale, nc) > SEED_DISTINCT
            if not distinct:
                continue
            ok, sg, cd, _ = solve_pose(model, labels, xy[m, 0], xy[m, 1], guess, False, store_y[s], store_xy[s],
                                       store_sign[s], store_condition[s], out_y[m], geo, ws, trial, counters)
            if ok:
                fine[m], sign[m], condition[m], label[m] = ok, sg, cd, np.int64(-1)
        if fine[m]:
            mask[m] = condition_mask(model, codes, limits, xy[m, 0], xy[m, 1], out_y[m], geo, ws)


@kernel(parallel=True)
def _solve_parallel(model, labels, codes, limits, xy, seeds, first_in, far, store, out_y, fine, sign, condition, label,
                    mask, local, next_pose):
    """:func:`_solve_claimed` on local.shape[0] threads: each takes the next
    unsolved pose when it is free (poses where Newton fails cost ten times
    more) and counts into its row of ``local``.  A pose's result depends on its
    seeds alone, never on another pose of the call or on the thread that
    solved it, so the results are those of a serial loop, whatever the threads.
    Its arrays come from the caller: allocated here, numba would make parallel
    regions of them (and may read the shared counter before the loop's claims)."""
    for t in prange(local.shape[0]):
        _solve_claimed(model, labels, codes, limits, xy, seeds, first_in, far, store, out_y, fine, sign, condition,
                       label, mask, local[t], next_pose)


@kernel
def _solve_cells(model, labels, codes, limits, frame, grid, cells, table, store, counters, todo, n_todo,
                 pending, check_custom, threads):
    """Solve the ``n_todo`` unknown slots in ``todo``, each from the own
    solutions of its neighbours (:func:`_solve_round`), in rounds: a pose with
    no such neighbour waits for the next round (the poses just solved may be
    its neighbours), and stays unknown when a round solves nothing.  With
    ``check_custom``, a fine pose is left out of the status decision and listed
    in ``pending`` (the caller adds the custom conditions' bits to its mask,
    then calls :func:`decide_pending`)."""
    counters[N_PENDING] = 0
    n = n_todo
    while n > 0:
        left = _solve_round(model, labels, codes, limits, frame, cells, table, store, counters, todo, n, pending,
                            check_custom, threads)
        if left == n:
            break
        n = left


@kernel
def _solve_round(model, labels, codes, limits, frame, cells, table, store, counters, todo, n_todo, pending,
                 check_custom, threads):
    """One round of :func:`_solve_cells`: every slot of ``todo[:n_todo]`` with a
    neighbour that has a solution of its own is solved from it (seeds chosen
    before any is solved, the further candidates for a retry), on ``threads``
    threads (:func:`_solve_parallel`, from PARALLEL_MIN poses on), then
    committed in the order of ``todo``, so the stored solutions and statuses do
    not depend on the number of threads.  The others are moved to the front of
    ``todo``; returns their number."""
    status, primary, condition_mask_, kept, own, examined, padding, mark = cells
    table_keys, table_slots, slot_cell = table
    store_y, store_xy, store_sign, store_condition = store
    ny = frame.ny
    offsets = np.array([ny, -ny, 1, -1, ny + 1, ny - 1, -ny + 1, -ny - 1], dtype=np.int64)
    # Per pose: its candidates' count, then the own solution of its first
    # neighbour that has one (orthogonal first; never a failed neighbour's
    # inherited seed), then those of its other in neighbours (for a retry).
    seeds, far = np.zeros((n_todo, 9), dtype=np.int64), np.empty(n_todo, dtype=np.int64)
    xy = np.empty((n_todo, 2))
    slots = np.empty(n_todo, dtype=np.int64)
    first_in = np.zeros(n_todo, dtype=np.bool_)
    n_solve, n_left = 0, 0
    for n in range(n_todo):
        key = slot_cell[todo[n]]
        best, best_k = EMPTY, 0
        m = n_solve
        seeds[m, 0] = 0
        for k in range(8):
            nb = lookup(table_keys, table_slots, key + offsets[k])
            if nb == EMPTY or not own[nb] or not (best == EMPTY or status[nb] == IN):
                continue
            if best == EMPTY:
                best, best_k = nb, k
                first_in[m] = status[nb] == IN
            seeds[m, 0] += 1
            seeds[m, seeds[m, 0]] = kept[nb]
        if best == EMPTY:  # waits for a neighbour with a solution of its own
            todo[n_left] = todo[n]
            n_left += 1
            continue
        slots[m] = todo[n]
        n_solve += 1
        # The pose beyond the seed on the same line, when it has a solution of
        # its own on the seed's branch: the prediction's second point.
        far[m] = -1
        beyond = lookup(table_keys, table_slots, key + 2 * offsets[best_k])
        if beyond != EMPTY and own[beyond] and store_sign[kept[beyond]] == store_sign[kept[best]]:
            far[m] = kept[beyond]
        xy[m, 0], xy[m, 1] = cell_xy(frame, key)
    if n_solve == 0:
        return n_left
    seeds, far, xy, first_in = seeds[:n_solve], far[:n_solve], xy[:n_solve], first_in[:n_solve]
    out_y = np.empty((n_solve, solution_rows(model), 3))
    fine = np.zeros(n_solve, dtype=np.bool_)
    sign, condition = np.empty(n_solve), np.empty(n_solve)
    label, mask = np.empty(n_solve, dtype=np.int64), np.zeros(n_solve, dtype=np.int64)
    local = np.zeros((threads if n_solve >= PARALLEL_MIN else 1, N_COUNTERS), dtype=np.int64)
    if local.shape[0] > 1:
        _solve_parallel(model, labels, codes, limits, xy, seeds, first_in, far, store, out_y, fine, sign, condition,
                        label, mask, local, np.zeros(1, dtype=np.int64))
    else:
        _solve_claimed(model, labels, codes, limits, xy, seeds, first_in, far, store, out_y, fine, sign, condition,
                       label, mask, local[0], np.zeros(1, dtype=np.int64))
    _add_counters(local, counters)
    n_pending = counters[N_PENDING]
    for n in range(n_solve):
        slot = slots[n]
        if fine[n]:
            sid = counters[N_SOLUTIONS]
            counters[N_SOLUTIONS] += 1
            store_y[sid] = out_y[n]
            store_xy[sid, 0], store_xy[sid, 1] = xy[n, 0], xy[n, 1]
            store_sign[sid], store_condition[sid] = sign[n], condition[n]
            kept[slot] = sid
            own[slot] = True
            condition_mask_[slot] = mask[n]
            if check_custom:
                pending[n_pending] = slot
                n_pending += 1
            else:
                _decide(cells, slot)
        else:
            status[slot] = OUT
            primary[slot] = label[n]
            condition_mask_[slot] = np.int64(1) << label[n]
            kept[slot] = -1  # a failed pose hands no seed on
            own[slot] = False
    counters[N_PENDING] = n_pending
    return n_left


@kernel(refcounts=False)
def _decide(cells, slot):
    status, primary, condition_mask_ = cells.status, cells.primary, cells.mask
    m = condition_mask_[slot]
    if m == 0:
        status[slot] = IN
        primary[slot] = -1
    else:
        status[slot] = OUT
        b = 0
        while not (m >> b) & 1:
            b += 1
        primary[slot] = b


@kernel(refcounts=False)
def decide_pending(cells, pending, n_pending):
    """Status and primary condition of the pending slots from their (completed) masks."""
    for n in range(n_pending):
        _decide(cells, pending[n])


# -- initialisation: the march ------------------------------------------------------


@kernel
def march(model, labels, codes, limits, frame, grid, cells, table, store, counters, c0, max_poses,
          found, pending, check_custom, state, threads):
    """March along +x, -x, +y, -y from cell ``c0`` until the status flips.

    ``state`` (int64, 9): the four current cells, the four active flags and a
    started flag, so that the march resumes after a PENDING return.  Flip pairs
    go to ``found`` (slots; their number is returned in counters[N_WORK]).
    Returns DONE, GROW, BUDGET or PENDING.
    """
    status, padding = cells.status, cells.padding
    table_keys, table_slots, slot_cell = table
    ny = frame.ny
    steps = np.array([ny, -ny, 1, -1], dtype=np.int64)
    if state[8] == 0:
        for d in range(4):
            state[d] = c0
            state[4 + d] = 1
        state[8] = 1
    elif state[8] == 2:  # resuming after the caller completed the pending masks
        decide_pending(cells, pending, counters[N_PENDING])
        counters[N_PENDING] = 0
        state[8] = 1
        _march_flips(cells, table, counters, state, steps, found)
    todo = np.empty(4, dtype=np.int64)
    while state[4] or state[5] or state[6] or state[7]:
        if counters[N_SLOTS] + 4 > table_keys.size // 2 or counters[N_SLOTS] + 4 > slot_cell.size \
                or counters[N_SOLUTIONS] + 4 > store.y.shape[0]:
            return GROW
        n_todo = 0
        for d in range(4):
            if not state[4 + d]:
                continue
            nxt = cell_slot(grid, cells, table, counters, state[d] + steps[d])
            if status[nxt] == UNKNOWN:
                n_todo = _append_once(todo, n_todo, nxt)
        if n_todo:
            if counters[SOLVED] + n_todo > max_poses:
                return BUDGET
            _solve_cells(model, labels, codes, limits, frame, grid, cells, table, store, counters, todo, n_todo,
                         pending, check_custom, threads)
            if check_custom and counters[N_PENDING] > 0:
                state[8] = 2
                return PENDING
        _march_flips(cells, table, counters, state, steps, found)
    # Flip pairs, without padding cells and repeats.
    n = counters[N_WORK]
    kept = 0
    for a in range(n):
        if not padding[found[a]]:
            kept = _append_once(found, kept, found[a])
    counters[N_WORK] = kept
    return DONE


@kernel(refcounts=False)
def _append_once(array, n, value):
    """Put ``value`` at array[n] unless it is among array[:n]; the new length."""
    for m in range(n):
        if array[m] == value:
            return n
    array[n] = value
    return n + 1


@kernel(refcounts=False)
def _march_flips(cells, table, counters, state, steps, found):
    status = cells.status
    table_keys, table_slots = table.keys, table.slots
    for d in range(4):
        if not state[4 + d]:
            continue
        cur = lookup(table_keys, table_slots, state[d])
        nxt = lookup(table_keys, table_slots, state[d] + steps[d])
        if status[nxt] != status[cur]:
            found[counters[N_WORK]] = cur
            found[counters[N_WORK] + 1] = nxt
            counters[N_WORK] += 2
            state[4 + d] = 0
        else:
            state[d] = state[d] + steps[d]


# -- the propagation ----------------------------------------------------------------


@kernel
def _wave_border(cells, counters, work, n_wave, wave_nb, border, next_work):
    """The alpha parts of the border among a solved wave's poses, appended to
    ``border``; their unexamined alpha sets go to ``next_work`` (each once), the
    next wave.  Returns how many."""
    status, examined, padding, mark = cells.status, cells.examined, cells.padding, cells.mark
    stamp = 2 * counters[WAVES]
    n_next = 0
    for n in range(n_wave):
        c = work[n]
        if status[c] == UNKNOWN:
            continue  # unsolved (no neighbour had a solution of its own): not a border pose
        any_in = status[c] == IN
        all_in = any_in
        for k in range(8):
            inside = status[wave_nb[n, k]] == IN
            any_in = any_in or inside
            all_in = all_in and inside
        if not (any_in and not all_in):
            continue
        border[counters[N_BORDER]] = c
        counters[N_BORDER] += 1
        for k in range(8):
            nb = wave_nb[n, k]
            if examined[nb]:
                continue
            if padding[nb]:  # where the bounding region cuts the border: reported, never solved
                examined[nb] = True
                border[counters[N_BORDER]] = nb
                counters[N_BORDER] += 1
            elif mark[nb] != stamp:
                mark[nb] = stamp
                next_work[n_next] = nb
                n_next += 1
    return n_next


@kernel
def run_waves(model, labels, codes, limits, frame, grid, cells, table, store, counters, work, next_work, border,
              max_poses, chunk_poses, pending, check_custom, wave_nb, threads):
    """Process waves of the work list until it is empty (DONE), ``chunk_poses``
    poses were solved (CHUNK), an array must grow (GROW), the pose budget would
    be exceeded (BUDGET) or custom conditions must be evaluated (PENDING).

    ``work`` holds counters[N_WORK] slots; border slots are appended to ``border``.
    A wave interrupted by PENDING resumes where it stopped (counters[WAVE_STAGE]).
    """
    status, primary, condition_mask_, kept, own, examined, padding, mark = cells
    table_keys, slot_cell = table.keys, table.slot_cell
    ny = frame.ny
    offsets = np.array([ny, -ny, 1, -1, ny + 1, ny - 1, -ny + 1, -ny - 1], dtype=np.int64)
    solved_at_start = counters[SOLVED]
    while True:
        n_wave = counters[N_WORK]
        if counters[WAVE_STAGE] == 0:
            # Keep the unexamined poses of L; stop when none is left.
            m = 0
            for n in range(n_wave):
                if not examined[work[n]]:
                    work[m] = work[n]
                    m += 1
            n_wave = m
            counters[N_WORK] = m
            if n_wave == 0:
                return DONE
            if counters[SOLVED] - solved_at_start >= chunk_poses:
                return CHUNK
            worst = 9 * n_wave
            if counters[N_SLOTS] + worst > table_keys.size // 2 or counters[N_SLOTS] + worst > slot_cell.size \
                    or counters[N_SOLUTIONS] + worst > store.y.shape[0] \
                    or counters[N_BORDER] + worst > border.size or worst > next_work.size \
                    or n_wave > wave_nb.shape[0]:
                return GROW
            # Alpha sets of the wave, and the unknown poses they hold (each once).
            stamp = 2 * counters[WAVES] + 1
            n_todo = 0
            todo = next_work  # scratch until the next work list is built
            for n in range(n_wave):
                key = slot_cell[work[n]]
                for k in range(8):
                    nb = cell_slot(grid, cells, table, counters, key + offsets[k])
                    wave_nb[n, k] = nb
                    if status[nb] == UNKNOWN and mark[nb] != stamp:
                        mark[nb] = stamp
                        todo[n_todo] = nb
                        n_todo += 1
            if counters[SOLVED] + n_todo > max_poses:
                return BUDGET
            counters[WAVES] += 1
            _solve_cells(model, labels, codes, limits, frame, grid, cells, table, store, counters, todo, n_todo,
                         pending, check_custom, threads)
            if check_custom and counters[N_PENDING] > 0:
                counters[WAVE_STAGE] = 1
                return PENDING
        else:
            decide_pending(cells, pending, counters[N_PENDING])
            counters[N_PENDING] = 0
            counters[WAVE_STAGE] = 0
        for n in range(n_wave):
            if status[work[n]] != UNKNOWN:  # (an unsolved one is examined once it is solved)
                examined[work[n]] = True
        n_next = _wave_border(cells, counters, work, n_wave, wave_nb, border, next_work)
        for n in range(n_next):
            work[n] = next_work[n]
        counters[N_WORK] = n_next
