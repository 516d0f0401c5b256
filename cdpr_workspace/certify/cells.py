"""Certified cells of a cross-section (docs/method.md, section 7): the grid
cells about its in poses, its interior poses and its out border poses, each
tested by the Krawczyk test of krawczyk.py and classified by the bounds of
bounds.py, bisected while undecided; then which certified in cells are one
branch (steps certified across shared sides) and joined to the section's own
solutions (anchors).

For a redundant robot (n > 6) each cell certifies the member of the family on
its own slice (krawczyk.py), and two cells' slices differ: a step or an anchor
is one branch when the other solution also lies on one of the cell's slices
of a certified offset (:func:`on_slices`), whose members form one connected
patch."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..kinematics.ik import Scales, newton, pose_geometry
from ..model.conditions import MARGIN_CODES, REGION, Limits, limits_vector
from ..model.pose import rpy_to_matrix
from ..model.robot import Robot
from .bounds import IN, OUT, UNDECIDED, classify
from .krawczyk import CellCertificate, certify_cell
from .poses import Summary, certify, stop_reason

#: Default bisection depth of undecided cells (a 5 cm grid cell down to 6.25 mm).
DEFAULT_DEPTH = 3
#: Largest bisection depth a request may ask for.
MAX_DEPTH = 8
#: Poses solved per batched Newton call while the section's interior is solved.
INTERIOR_BATCH = 2000
#: With workers, the cells of a level go to the processes in chunks of this
#: many; a level of fewer than PARALLEL_MIN cells is tested inline.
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


def border_region(section):
    """The region inside the section's closed chains (holes excluded), as a
    shapely geometry; None without a closed chain."""
    import shapely

    chains = [c for c in section.polygons.chains if c.closed and len(c.vertices) >= 3] if section.polygons else []
    region = None
    for c in chains:
        polygon = shapely.Polygon(c.vertices).buffer(0)
        region = polygon if region is None else region.symmetric_difference(polygon)
    return region


def _interior(section, alpha: float) -> list[tuple[int, int]]:
    """Grid poses strictly inside the closed chains (holes excluded), that are
    not border poses: (i, j) grid indices from the start pose."""
    import shapely

    region = border_region(section)
    if region is None:
        return []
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
    along the side, so its end points decide.  A redundant robot's (n > 6):
    the other cell's slices must hold it too, its offset N^T (u - prediction)
    within their ``offset_radius``; then it is the other cell's member on one
    of them, joined to the cell's own through that cell's patch (a box of
    offsets: connected)."""
    def inside(c, d):
        for q in ends:
            xi_c = np.array([q[0] - c.centre[0], q[1] - c.centre[1]])
            xi_d = np.array([q[0] - d.centre[0], q[1] - d.centre[1]])
            offset = c.u0 + c.tangent @ xi_c - d.u0 - d.tangent @ xi_d
            if not np.all(np.abs(offset) + c.enclosure < d.unique_radius * (1 - 1e-12)):
                return False
            if not on_slices_shared(c, d, offset):
                return False
        return True

    return a.certified and b.certified and (inside(a, b) or inside(b, a))


def on_slices(d: CellCertificate, offset: np.ndarray, spread) -> bool:
    """Whether every point within ``spread`` (componentwise) of ``offset`` (from
    d's prediction, scaled unknowns) lies on one of d's slices of a certified
    offset (always for six cables, which have none)."""
    if d.slice_basis is None:
        return True
    reach = np.abs(d.slice_basis.T @ offset) + np.abs(d.slice_basis).T @ (np.zeros_like(offset) + spread)
    return bool(np.all(reach < d.offset_radius * (1 - 1e-12)))


def on_slices_shared(c: CellCertificate, d: CellCertificate, offset: np.ndarray) -> bool:
    """on_slices for c's solution u, which lies on c's slice: N_c^T (u - p_c) = 0
    (p_c its predictor), so u - p_c = P (u - p_c) with P = I - N_c N_c^T, and
    its offset on d's slices is N_d^T ``offset`` + (P N_d)^T (u - p_c), the
    second within |P N_d|^T times c's enclosure (plus 1e-12 for P's rounding):
    small where the two cells' bases nearly agree."""
    if d.slice_basis is None:
        return True
    n_c, n_d = c.slice_basis, d.slice_basis
    away = np.abs(n_d - n_c @ (n_c.T @ n_d)) + 1e-12
    reach = np.abs(n_d.T @ offset) + away.T @ c.enclosure
    return bool(np.all(reach < d.offset_radius * (1 - 1e-12)))


def _anchors(robot: Robot, section, rotation, index: _LeafIndex, pose_certificates) -> list[int]:
    """Leaves (indices) certified in whose solution at an in border pose p_k
    (inside or on the side of the leaf) is the section's solution y_k: the ball
    of y_k's Kantorovich certificate (scaled, infinity norm r0) lies inside the
    leaf's uniqueness box at p_k."""
    scales = Scales.of(robot)
    col = np.tile([scales.force, scales.force, scales.length], robot.n_cables)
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
            if (np.all(np.abs(u_k - centre) + c.r0 < cert.unique_radius * (1 - 1e-12))
                    and on_slices(cert, u_k - centre, c.r0)):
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


def _test(task: _Task, item) -> tuple[str, str, CellCertificate | None, np.ndarray | None]:
    """One cell (an item of :func:`_run`): its centre's IK solution (Newton from
    the seed when not known), its Krawczyk test and its classification.
    Returns (status, why, certificate or None, solution at the centre or None)."""
    _, d, cx, cy, hw, y, seed = item
    if y is None:
        solved = newton(task.robot, pose_geometry(task.robot, [[cx, cy, task.z]], task.rotation), seed[None])
        y = solved.y[0] if solved.converged[0] else None
    if y is None:
        return UNDECIDED, "no IK solution at the centre", None, None
    cert = certify_cell(task.robot, (cx, cy, task.z), task.rotation, y, hw,
                        tangent=_member_tangent(task, cx, cy, y))
    if not cert.certified:
        return UNDECIDED, FAILED_REASON, cert, y
    status, why = classify(task.robot, task.codes, task.custom, task.limits, cert, task.z_b, task.rotation)
    return status, why, cert, y


#: Step [m] of the central differences of a redundant robot's reported member.
MEMBER_STEP = 1e-4


def _member_tangent(task: _Task, cx: float, cy: float, y: np.ndarray) -> np.ndarray | None:
    """A redundant robot's d u* / dp at the cell's centre (scaled unknowns, 3n x
    2): central differences of the reported member (Newton from ``y``), so that
    two cells' predictors agree to second order where they meet (their offsets
    on each other's slices stay small); None for six cables or where Newton
    fails."""
    if task.robot.n_cables <= 6:
        return None
    s = Scales.of(task.robot)
    col = np.tile([s.force, s.force, s.length], task.robot.n_cables)
    points = [[cx + MEMBER_STEP, cy, task.z], [cx - MEMBER_STEP, cy, task.z], [cx, cy + MEMBER_STEP, task.z],
              [cx, cy - MEMBER_STEP, task.z]]
    solved = newton(task.robot, pose_geometry(task.robot, points, task.rotation), np.repeat(y[None], 4, axis=0))
    if not np.all(solved.converged):
        return None
    u = solved.y.reshape(4, -1) / col
    return np.c_[(u[0] - u[1]) / (2 * MEMBER_STEP), (u[2] - u[3]) / (2 * MEMBER_STEP)]


def _tests(task: _Task, items) -> list:
    """A worker's share of one level: the tests of several cells, stopping (None
    for the cells left) when the request is canceled or its deadline passes."""
    out = []
    for item in items:
        if stop_reason(None, task.deadline):
            out.extend([None] * (len(items) - len(out)))
            break
        out.append(_test(task, item))
    return out


#: Children of a bisected cell, in the order their leaves are listed.
_CHILDREN = ((-1, -1), (-1, 1), (1, -1), (1, 1))
#: A failed cell is split straight down to the depth where its half-width is
#: at most this fraction of its slack scale (CellCertificate.slack_scale), and
#: not at all when that is below the depth allowed (docs/method.md, section 7).
#: Measured on MARIONET-CRANE, 168 poses 0.01 to 0.5 m inside the case-3
#: border: the largest half-width that certifies is 2.2 to 7.9 % of it (by
#: halvings, so below twice that).  0.1 rather than 0.16: case 3 at 5 cm then
#: certifies 9.784 m^2 instead of 9.790 m^2 with 10 % fewer tests.
SLACK_FRACTION = 0.1
#: Why a cell whose Krawczyk test failed is undecided, and why it is not
#: bisected further when its slack scale says so.
FAILED_REASON = "Krawczyk test failed"
SLACK_REASON = f"{FAILED_REASON}; a cable near slack needs cells below the depth allowed"


def _bisections(task: _Task, d: int, hw: float, reason: str, cert) -> int:
    """How many levels an undecided cell of depth ``d`` and half-width ``hw``
    is bisected down at once (0: it is a leaf).  A failed Krawczyk test goes
    straight to the depth where the half-width is at most SLACK_FRACTION times
    the cell's slack scale, the levels above being sure to fail, and stops
    when that depth is past ``task.depth``; any other undecided cell (a
    condition's border across it, no solution at its centre) one level."""
    if d >= task.depth:
        return 0
    scale = math.nan if cert is None else cert.slack_scale
    if reason != FAILED_REASON or not math.isfinite(scale):
        return 1
    largest = SLACK_FRACTION * scale
    levels = max(1, math.ceil(math.log2(hw / largest) - 1e-9)) if largest > 0 else task.depth + 1
    return levels if d + levels <= task.depth else 0


def _descendants(item, levels: int, seed) -> list:
    """The cells ``levels`` bisections below ``item``, each seeded with
    ``seed``, keyed (and so listed) as nested bisections would be."""
    out = [item[:5] + (None, seed)]
    for _ in range(levels):
        out = [(key + (k,), d + 1, cx + sx * hw / 2, cy + sy * hw / 2, hw / 2, None, seed)
               for key, d, cx, cy, hw, _, _ in out for k, (sx, sy) in enumerate(_CHILDREN)]
    return out


def _level(task: _Task, items: list, pool, progress, cancel, done: int, total: int) -> tuple[list, str]:
    """The tests of one level's ``items`` (None for those a stop left), inline
    or on ``pool``, and why it stopped ("" when it did not)."""
    import concurrent.futures as cf

    if pool is None or len(items) < PARALLEL_MIN:
        results, why = [], ""
        for item in items:
            why = why or stop_reason(cancel, task.deadline)
            results.append(None if why else _test(task, item))
            if progress is not None and not why:
                progress(done + len(results), total)
        return results, why
    chunks = [items[k:k + PARALLEL_CHUNK] for k in range(0, len(items), PARALLEL_CHUNK)]
    by_chunk: list = [[None] * len(c) for c in chunks]
    futures = {pool.submit(_tests, task, chunk): k for k, chunk in enumerate(chunks)}
    pending, finished, why = set(futures), 0, ""
    while pending:
        ready, pending = cf.wait(pending, timeout=0.25, return_when=cf.FIRST_COMPLETED)
        for future in ready:
            by_chunk[futures[future]] = future.result()
            finished += len(chunks[futures[future]])
        if progress is not None and ready:
            progress(done + finished, total)
        why = why or stop_reason(cancel, task.deadline)
        if why and pending:
            # Chunks not started are dropped; running ones stop at their next
            # cell (the deadline) or are waited for (a cancel).
            pending = {f for f in pending if not f.cancel()}
            for future in cf.as_completed(pending):
                by_chunk[futures[future]] = future.result()
            break
    return [r for chunk in by_chunk for r in chunk], why


def _run(task: _Task, cells: list, workers: int, progress, cancel, budget: int | None = None):
    """The leaves of every grid cell, bisected level by level: all cells of
    one size are tested (inline or on ``workers`` spawned processes: safe from
    a process that runs ROS threads) before any smaller one, so that a stop or
    the ``budget`` of cell tests leaves a uniform result, and the undecided
    ones are split (:func:`_bisections`) into the queue of a deeper level,
    down to ``task.depth``.
    Returns (leaves in the grid cells' order, each cell's leaves in the order
    of its bisection tree, whatever the number of workers; cells tested, in
    all and per depth; why it stopped: "", "canceled", "time budget" or "cell
    budget")."""
    import concurrent.futures as cf
    import multiprocessing

    queue: dict[int, list] = {}  # the cells to test, by depth
    for n, (d, cx, cy, hw, y, seed) in enumerate(cells):
        queue.setdefault(d, []).append(((n,), d, cx, cy, hw, y, seed))
    leaves: list[tuple[tuple, Leaf]] = []
    tested, why, pool, per_depth = 0, "", None, {}

    def leaf(item, status, reason, cert=None):
        key, d, cx, cy, hw, _, _ = item
        leaves.append((key, Leaf(float(cx), float(cy), float(hw), d, status, reason, cert)))

    try:
        while queue:
            items = queue.pop(min(queue))
            why = why or stop_reason(cancel, task.deadline)
            if why:  # a stop: every cell still queued is an untested leaf
                for item in items + [item for rest in queue.values() for item in rest]:
                    leaf(item, UNDECIDED, why)
                break
            if budget is not None and tested + len(items) > budget:
                for item in items[budget - tested:]:
                    leaf(item, UNDECIDED, "cell budget")
                items, why = items[:budget - tested], "cell budget"
            if pool is None and workers > 1 and len(items) >= PARALLEL_MIN:
                pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
            results, stopped = _level(task, items, pool, progress, cancel, tested,
                                      tested + sum(map(len, queue.values()), len(items)))
            why = why or stopped
            for item, result in zip(items, results):
                if result is None:
                    leaf(item, UNDECIDED, why)
                    continue
                tested += 1
                status, reason, cert, y = result
                key, d, cx, cy, hw, _, seed = item
                per_depth[d] = per_depth.get(d, 0) + 1
                levels = _bisections(task, d, hw, reason, cert) if status == UNDECIDED else 0
                if levels and not why:
                    queue.setdefault(d + levels, []).extend(_descendants(item, levels, y if y is not None else seed))
                elif levels:
                    leaf(item, status, why, cert)  # not bisected: the stop
                elif status == UNDECIDED and d < task.depth:
                    leaf(item, status, SLACK_REASON, cert)
                else:
                    leaf(item, status, reason, cert)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    leaves.sort(key=lambda pair: pair[0])
    return [found for _, found in leaves], tested, per_depth, why


def check_depth(depth) -> int:
    """The bisection depth of a request, checked (InputError naming
    ``certify_depth`` otherwise): every front end's check."""
    if isinstance(depth, bool) or not (isinstance(depth, (int, np.integer)) and 0 <= depth <= MAX_DEPTH):
        raise InputError(f"certify_depth: got {depth!r}, expected 0 to {MAX_DEPTH} (bisections of a cell)")
    return int(depth)


def check_budget(budget) -> int | None:
    """The cell-test budget of a request (None: none), checked (InputError
    naming ``certify_budget`` otherwise)."""
    if budget is None:
        return None
    if isinstance(budget, bool) or not (isinstance(budget, (int, np.integer)) and budget >= 1):
        raise InputError(f"certify_budget: got {budget!r}, expected a whole number of cell tests, at least 1")
    return int(budget)


@dataclass(frozen=True)
class CellSummary(Summary):
    """What the cells of a section came to.  Areas in m^2: ``certified_area``
    (the certified in cells), ``undecided_area``, ``certified_out_area``, the
    ``largest_component_area`` of in cells joined by certified steps and the
    ``anchored_area`` of the components holding an anchor; counts of
    ``components``, ``anchors``, ``steps`` between adjacent in cells and
    ``steps_certified`` (one branch across their shared side, see
    :func:`continuous`), leaf ``cells`` by status, ``cells_tested``, the
    bisection ``depth`` and the ``interior_poses`` solved; ``truncated`` and
    its reason ("canceled", "time budget", "cell budget"), the ``seconds``
    taken and the ``levels`` of the bisection."""

    certified_area: float
    undecided_area: float
    certified_out_area: float
    largest_component_area: float
    anchored_area: float
    components: int
    anchors: int
    steps: int
    steps_certified: int
    cells: int
    cells_in: int
    cells_out: int
    cells_undecided: int
    cells_tested: int
    depth: int
    interior_poses: int
    truncated: bool
    truncated_reason: str
    seconds: float
    #: Per bisection depth: {depth, half_width [m], tested, in, out, undecided}
    #: (the leaves of that depth by status).
    levels: tuple = ()


@dataclass(frozen=True)
class SectionCells:
    """The leaves of every tested grid cell, in the grid's order, and their summary."""

    leaves: list[Leaf]
    summary: CellSummary


def _leaf_area(leaf: Leaf, region) -> float:
    """The area of a leaf's square within the section's bounding ``region``
    (x_min, x_max, y_min, y_max) [m^2]: a cell about a pose on the region's
    edge reaches alpha / 2 beyond it, where the request asked nothing (the
    square is certified all the same).  The whole square when it lies inside
    or no region is known."""
    h = leaf.half_width
    whole = (2 * h) ** 2
    if region is None:
        return whole
    x_min, x_max, y_min, y_max = region
    if x_min <= leaf.x - h and leaf.x + h <= x_max and y_min <= leaf.y - h and leaf.y + h <= y_max:
        return whole
    width = max(0.0, min(leaf.x + h, x_max) - max(leaf.x - h, x_min))
    height = max(0.0, min(leaf.y + h, y_max) - max(leaf.y - h, y_min))
    return width * height


def _grid_cells(robot: Robot, section, rotation, cancel, deadline) -> tuple[list, int]:
    """The grid cells to test, as (depth, x, y, half-width, solution or None,
    seed): every border pose's but the bounding region's padding (poses of
    condition ``region``, outside the region the request asked about, never
    solved), then the interior poses' inside the closed chains (their IK
    solved by waves from the border's own solutions; a pose where Newton
    failed is seeded from a solved 4-neighbour, or left out).  Returns them
    and the number of interior poses."""
    alpha, (x0, y0) = section.alpha, section.start
    keys = [(round((x - x0) / alpha), round((y - y0) / alpha)) for x, y in zip(section.x, section.y)]
    known = {key: section.solutions[k] for k, key in enumerate(keys) if section.inside[k] and section.own_solution[k]}
    border = set(keys)
    interior = [key for key in _interior(section, alpha) if key not in border]
    known = _solve_interior(robot, section, rotation, interior, known, lambda: bool(stop_reason(cancel, deadline)))
    cells = []
    for k, key in enumerate(keys):
        if section.condition[k] == REGION.name:
            continue
        own = section.solutions[k] if section.own_solution[k] else None
        cells.append((0, x0 + key[0] * alpha, y0 + key[1] * alpha, alpha / 2, own, section.solutions[k]))
    for key in interior:
        seed = known.get(key)
        if seed is None:  # Newton failed there: seed from a neighbour
            seed = next((known[(key[0] + a, key[1] + b)] for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1))
                         if (key[0] + a, key[1] + b) in known), None)
            if seed is None:
                continue
        cells.append((0, x0 + key[0] * alpha, y0 + key[1] * alpha, alpha / 2, known.get(key), seed))
    return cells, len(interior)


def _levels(leaves: list[Leaf], per_depth: dict, alpha: float) -> tuple:
    """The bisection's levels: per depth, the cells tested and the leaves of
    that depth by status (CellSummary.levels)."""
    depths = sorted(set(per_depth) | {leaf.depth for leaf in leaves})
    out = []
    for d in depths:
        here = [leaf.status for leaf in leaves if leaf.depth == d]
        out.append({"depth": d, "half_width": alpha / 2 ** (d + 1), "tested": per_depth.get(d, 0),
                    "in": here.count(IN), "out": here.count(OUT), "undecided": here.count(UNDECIDED)})
    return tuple(out)


def _components(leaves: list[Leaf], pairs) -> tuple[dict[int, int], int, int]:
    """The in leaves joined by certified steps: {leaf: its component's root},
    and the numbers of steps between adjacent in leaves and of certified ones."""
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
    return component, steps, certified_steps


def certify_section_cells(robot: Robot, section, limits=None, depth: int = DEFAULT_DEPTH,
                          progress=None, cancel=None, pose_certificates=None, workers: int = 1,
                          deadline: float | None = None, budget: int | None = None) -> SectionCells:
    """Certified cells of a cross-section (module docstring; docs/method.md,
    section 7).  The grid cells (alpha x alpha about each grid pose) of the in
    poses, of the interior poses inside the closed chains and of the out border
    poses are tested; undecided ones are bisected down to ``depth``.
    ``pose_certificates``: certify.certify_section's poses, if computed.
    ``workers`` > 1 runs the grid cells on that many processes.  ``progress(done,
    total)`` is called as it goes; a true ``cancel()`` or the ``deadline``
    (time.monotonic()) passed stops: the cells left count as undecided and the
    summary's ``truncated`` and ``truncated_reason`` say so; so does a
    ``budget`` of cell tests, spent level by level (docs/method.md, section 7)."""
    import time

    check_depth(depth)
    check_budget(budget)
    t0 = time.perf_counter()
    limits = Limits() if limits is None else limits
    # Stability has a code but no enclosure over a cell: it leaves a cell
    # undecided, as custom conditions do.
    enclosed = [n for n in section.conditions if n in MARGIN_CODES and n != "stability"]
    codes = [MARGIN_CODES[n] for n in enclosed]
    custom = any(n not in enclosed and n not in ("singular", "no_solution") for n in section.conditions)
    rotation = rpy_to_matrix(section.rpy)
    lever = (rotation @ robot.attachments.T).T
    z_b = section.altitude + lever[:, 2] - robot.winches[:, 2]
    cells, interior = _grid_cells(robot, section, rotation, cancel, deadline)
    task = _Task(robot, rotation, section.altitude, depth, tuple(codes), custom, limits_vector(robot, limits), z_b,
                 deadline)
    leaves, done, per_depth, why = _run(task, cells[::-1], workers, progress, cancel, budget)

    def area(selected):
        return float(sum(_leaf_area(leaves[n], section.region) for n in selected))

    index = _LeafIndex(leaves, section.start, section.alpha, depth)
    component, steps, certified_steps = _components(leaves, index.adjacent_pairs())
    anchors = _anchors(robot, section, rotation, index, pose_certificates)
    anchored = {component[n] for n in anchors}
    sizes: dict[int, float] = {}
    for n, root in component.items():
        sizes[root] = sizes.get(root, 0.0) + _leaf_area(leaves[n], section.region)
    summary = CellSummary(
        certified_area=area(component),
        undecided_area=area(n for n, leaf in enumerate(leaves) if leaf.status == UNDECIDED),
        certified_out_area=area(n for n, leaf in enumerate(leaves) if leaf.status == OUT),
        largest_component_area=max(sizes.values(), default=0.0),
        anchored_area=area(n for n, root in component.items() if root in anchored),
        components=len(sizes), anchors=len(anchors), steps=steps, steps_certified=certified_steps,
        cells=len(leaves), cells_in=len(component), cells_out=sum(leaf.status == OUT for leaf in leaves),
        cells_undecided=sum(leaf.status == UNDECIDED for leaf in leaves), cells_tested=done, depth=int(depth),
        interior_poses=interior, truncated=bool(why), truncated_reason=why, seconds=time.perf_counter() - t0,
        levels=_levels(leaves, per_depth, section.alpha))
    return SectionCells(leaves, summary)


#: Cells are bisected by default down to this side [m] (the default depth; at
#: 5 cm: 92 % of case 3 certified in, docs/method.md, section 7).
DEFAULT_CELL = 0.00625


def default_depth(alpha: float) -> int:
    """The bisection depth that takes a grid cell of side ``alpha`` [m] down to
    :data:`DEFAULT_CELL` or below."""
    return int(min(MAX_DEPTH, max(0, math.ceil(math.log2(alpha / DEFAULT_CELL) - 1e-9))))


def add_cells_to_json(data: dict, cells: SectionCells) -> dict:
    """The section's JSON with the top-level ``certified_area``,
    ``undecided_area``, ``certified_out_area`` [m^2], the ``cell_certification``
    summary and the leaves as ``cells`` {x, y, half_width [m], depth, status}."""
    summary = cells.summary.as_dict()
    for key in ("certified_area", "undecided_area", "certified_out_area"):
        data[key] = summary[key]
    data["cell_certification"] = summary
    leaves = cells.leaves
    data["cells"] = {
        "x": [leaf.x for leaf in leaves], "y": [leaf.y for leaf in leaves],
        "half_width": [leaf.half_width for leaf in leaves], "depth": [leaf.depth for leaf in leaves],
        "status": [leaf.status for leaf in leaves],
    }
    return data
