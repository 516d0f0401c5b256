"""Polygonal border of a cross-section, located far more precisely than alpha
(docs/method.md, section 6).

1. Crossing edges: every grid edge between an in pose and an out pose of the
   border carries one vertex.
2. Marching squares over the border poses orders the vertices: in each grid
   square with in and out corners, segments join the crossing edges so that the
   workspace lies on their left (saddles keep in corners apart: the centre of an
   ambiguous square counts as out).  Segments chain into closed polylines, open
   where the border was cut (bounding region, budgets).  Outer borders then run
   counter-clockwise and holes clockwise, so the signed shoelace area of the
   closed chains is the in area, holes subtracted.
3. Each vertex is the first event of the in end's branch along its edge
   (:func:`locate_events`): the branch is followed toward the out end as a path
   check follows a path (continuation_kernel.edge_events), and the first condition
   crossing (moved onto the limit by regula falsi on its margin), fold
   (``singular``) or end with no fold (``no_solution``) is the vertex, located
   to the tolerance.  Edges the following cannot decide (the branch reaches the
   out end inside; a custom condition; the region's padding) keep
   :func:`locate`: the bracket [in end, out end] shrinks until it is shorter
   than the tolerance, by regula falsi (Illinois) on the out end's condition
   margin where it has one, else by bisection, every trial solved by Newton
   seeded from the in end's solution.  Either way the vertex is an in pose, with
   its IK solution, within the tolerance of the event.

A segment is labelled by the condition of the vertex it starts from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import continuation_kernel as PK
from ..kinematics.ik import SINGULAR_CONDITION
from ..model import conditions as cond
from ..model.conditions import Solutions
from . import propagation_kernel as K

IN, OUT = K.IN, K.OUT
#: Default tolerance on a vertex's position along its edge [m].
TOLERANCE = 1e-3
#: Margins (metres, or fractions of a limit) at the vertex below this are "on" the
#: limit: the continuation's own (a crossing located there is on its limit).
MARGIN_TOLERANCE = PK.MARGIN_TOLERANCE
#: Bisection steps of locate(), at most.
MAX_ITERATIONS = 60


@dataclass(frozen=True)
class BorderChain:
    """One ordered component of the border: ``vertices`` (n, 2) [m], ``labels``
    (condition of each segment, n - 1 of them, or n when closed), ``closed``."""

    vertices: np.ndarray
    labels: tuple[str, ...]
    closed: bool

    @property
    def signed_area(self) -> float:
        """Shoelace area [m^2], positive counter-clockwise; 0 for an open chain."""
        if not self.closed or len(self.vertices) < 3:
            return 0.0
        x, y = self.vertices[:, 0], self.vertices[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))

    def segments(self):
        """(start, end, label) of each segment."""
        v = self.vertices
        n = len(v) if self.closed else len(v) - 1
        for k in range(n):
            yield v[k], v[(k + 1) % len(v)], self.labels[k]

    def segment_lengths(self) -> np.ndarray:
        """Length [m] of each segment, in the order of :meth:`segments`."""
        v = self.vertices
        if len(v) == 0 or (not self.closed and len(v) < 2):
            return np.empty(0)
        ends = np.roll(v, -1, axis=0) if self.closed else v[1:]
        return np.linalg.norm(ends - v[: len(ends)], axis=1)

    def runs(self) -> list[dict]:
        """Maximal runs of consecutive segments with one condition:
        [{"condition", "start", "segments"}], ``start`` the index of the run's
        first segment (segment k joins vertex k to vertex k + 1, modulo the
        vertex count when closed); a closed chain's runs start at a change of
        condition, so none is split at the seam."""
        labels = self.labels
        n = len(labels)
        if n == 0:
            return []
        if self.closed and all(lab == labels[0] for lab in labels):
            return [{"condition": labels[0], "start": 0, "segments": n}]
        start = next(k for k in range(n) if labels[k] != labels[k - 1]) if self.closed else 0
        out, k = [], 0
        while k < n:
            first = (start + k) % n
            m = k
            while m + 1 < n and labels[(start + m + 1) % n] == labels[first]:
                m += 1
            out.append({"condition": labels[first], "start": first, "segments": m - k + 1})
            k = m + 1
        return out

    def as_dict(self) -> dict:
        """The chain whole: ``vertices`` [[x, y], ...] (m), ``closed``, the
        condition of every segment, and its runs."""
        return {"closed": self.closed, "vertices": self.vertices.tolist(),
                "segment_conditions": list(self.labels), "runs": self.runs()}


@dataclass(frozen=True)
class Polyline:
    """The part of a chain bounded by one condition."""

    condition: str
    closed: bool
    vertices: np.ndarray

    def as_dict(self) -> dict:
        return {"condition": self.condition, "closed": self.closed, "vertices": self.vertices.tolist()}


@dataclass(frozen=True)
class PolygonalBorder:
    """Chains, per-condition polylines, area and perimeters of a cross-section.

    ``vertex_solutions`` (n, 6, 3): the IK solution at each vertex, in the order
    of ``np.concatenate([c.vertices for c in chains])``; ``vertex_margin`` the
    margin of its condition there (nan where it has none); a crane's
    ``vertex_orientation`` (n, 3): the (roll, pitch, yaw) [rad] there (None
    for every other robot).
    """

    chains: tuple[BorderChain, ...]
    polylines: tuple[Polyline, ...]
    area: float  # m^2, over closed chains, holes subtracted
    perimeter: dict  # condition -> m
    tolerance: float  # m
    vertex_solutions: np.ndarray
    vertex_margin: np.ndarray
    stats: dict
    vertex_orientation: np.ndarray | None = None

    def as_dict(self) -> dict:
        return {
            "chains": [c.as_dict() for c in self.chains],
            "polygons": [p.as_dict() for p in self.polylines],
            "area": self.area,
            "perimeter": dict(self.perimeter),
            "tolerance": self.tolerance,
            "closed_chains": sum(c.closed for c in self.chains),
            "open_chains": sum(not c.closed for c in self.chains),
        }


def _squares(grid, border: np.ndarray):
    """Lower-left corners of the grid squares touching a border pose whose four
    corners are solved (or padding) and mixed; with their corner statuses."""
    ny = grid.ny
    lower_left = np.unique(np.concatenate([border, border - 1, border - ny, border - ny - 1]))
    i, j = lower_left // ny, lower_left % ny
    lower_left = lower_left[(i >= 0) & (j >= 0) & (i < grid.nx - 1) & (j < ny - 1)]
    corners = lower_left[:, None] + np.array([0, ny, ny + 1, 1])[None, :]  # CCW: 00, 10, 11, 01
    status = grid.status[corners]
    known = np.all(status != 0, axis=1)
    inside = status == IN
    mixed = known & inside.any(axis=1) & ~inside.all(axis=1)
    return lower_left[mixed], corners[mixed], inside[mixed]


def _edge_id(lower_left: np.ndarray, k: int, ny: int) -> np.ndarray:
    """Global id of edge k of squares: 2*cell for the +x edge from cell, 2*cell+1
    for the +y edge from cell (edges 0 bottom, 1 right, 2 top, 3 left)."""
    base = (lower_left, lower_left + ny, lower_left + 1, lower_left)[k]
    return 2 * base + (0, 1, 0, 1)[k]


def _square_segments(inside: tuple[bool, bool, bool, bool]) -> list[tuple[int, int]]:
    """(start edge, end edge) of the segments of a square with these corner
    statuses (CCW from the lower left): a segment starts on each in -> out edge
    and ends on the out -> in edge entering the run of in corners behind it."""
    segments = []
    for k in range(4):
        if inside[k] and not inside[(k + 1) % 4]:
            m = k
            while inside[(m - 1) % 4]:  # walk back over the run of in corners
                m = (m - 1) % 4
            segments.append((k, (m - 1) % 4))
    return segments


#: Segments of each of the 14 mixed corner patterns (bit c: corner c is in).
_SEGMENTS = {p: _square_segments(tuple(bool(p >> c & 1) for c in range(4))) for p in range(1, 15)}


def marching_segments(grid, border: np.ndarray) -> dict[int, int]:
    """Oriented segments as a map: start edge id -> end edge id (in on the left)."""
    lower_left, _, inside = _squares(grid, border)
    pattern = inside.astype(np.int64) @ np.array([1, 2, 4, 8])
    starts, ends = [], []
    for p, segments in _SEGMENTS.items():
        corners = lower_left[pattern == p]
        for k_start, k_end in segments:
            starts.append(_edge_id(corners, k_start, grid.ny))
            ends.append(_edge_id(corners, k_end, grid.ny))
    if not starts:
        return {}
    return dict(zip(np.concatenate(starts).tolist(), np.concatenate(ends).tolist()))


def chains_of(links: dict[int, int]) -> list[tuple[list[int], bool]]:
    """Follow the links into chains of edge ids; (ids, closed)."""
    has_predecessor = set(links.values())
    done: set[int] = set()
    out: list[tuple[list[int], bool]] = []
    # Open chains first: they start at an edge nothing leads to.
    for start in sorted(links):
        if start in has_predecessor or start in done:
            continue
        ids = [start]
        done.add(start)
        while ids[-1] in links:
            nxt = links[ids[-1]]
            ids.append(nxt)
            done.add(nxt)
        out.append((ids, False))
    for start in sorted(links):
        if start in done:
            continue
        ids = [start]
        done.add(start)
        nxt = links[start]
        while nxt != start:
            ids.append(nxt)
            done.add(nxt)
            nxt = links[nxt]
        out.append((ids, True))
    return out


def edge_cells(grid, edge_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two cells of each edge."""
    base = edge_ids // 2
    other = np.where(edge_ids % 2 == 0, base + grid.ny, base + 1)
    return base, other


def locate(prop, in_cells: np.ndarray, out_cells: np.ndarray, tolerance: float, ground: bool = False):
    """Move the vertex of each (in cell, out cell) edge onto the crossing;
    with ``ground`` (the in end lifted: border._Propagation.lift), by
    bisection (the margin of the returned vertex is then nan), each trial
    solved with the ground's pass alone from the in end's member
    (propagation_kernel.GROUND_ONLY).  That member meets every margin within
    the bracket, so the pass either stays within them (in, after a few
    restoration steps) or gives up near the largest smallest margin (out),
    where from the trial's tension optimum it would climb there first; the
    vertex is labelled at the end (:func:`_label_from_optimum`).

    Returns (xy (n, 2), label index (n,), y (n, 6, 3), margin (n,)).
    """
    g, store = prop.grid, prop.store
    n = len(in_cells)
    a = g.xy(in_cells)
    b = g.xy(out_cells)
    t_in, t_out = np.zeros(n), np.ones(n)
    seed_ids = g.solution[in_cells].copy()
    optimum_ids = np.where(g.own[out_cells], g.solution[out_cells], seed_ids)  # (the out ends' tension optima)
    label = g.primary[out_cells].astype(int)
    # The ground's pass reports another member where it lifts a cable: the
    # margins jump there, and regula falsi on them would creep.  Bisection.
    margin_fns = {} if ground else {k: c.margin for k, c in prop.optional if c.margin is not None}
    m_in = _margins(prop, margin_fns, label, a, store.y[seed_ids])
    m_out = np.full(n, np.nan)
    own_out = g.own[out_cells]
    if np.any(own_out):
        idx = np.flatnonzero(own_out)
        m_out[idx] = _margins(prop, margin_fns, label[idx], b[idx], store.y[g.solution[out_cells[idx]]])
    moved = np.zeros(n, dtype=np.int8)  # Illinois: which end moved last (1 in, 2 out)
    length = np.linalg.norm(b - a, axis=1)
    region = label == len(prop.conditions)  # padding: not solved, vertex stays at the in end
    active = ~region
    for _ in range(MAX_ITERATIONS):
        width = (t_out - t_in) * length
        on_limit = np.isfinite(m_in) & (np.abs(m_in) <= MARGIN_TOLERANCE)
        active &= ~((width <= tolerance) & (on_limit | ~np.isfinite(m_out) | (width <= 1e-3 * tolerance)))
        idx = np.flatnonzero(active)
        # Canceled or out of budget: the vertices stay on their bracket's in end.
        if idx.size == 0 or not prop.work_left(idx.size, "while locating the polygon vertices"):
            break
        prop.report("polygons")
        lo, hi = t_in[idx], t_out[idx]
        falsi = np.isfinite(m_in[idx]) & np.isfinite(m_out[idx]) & (m_out[idx] > m_in[idx])
        with np.errstate(divide="ignore", invalid="ignore"):
            t_f = lo - m_in[idx] * (hi - lo) / (m_out[idx] - m_in[idx])
        guard = 0.01 * (hi - lo)
        t_new = np.where(falsi, np.clip(t_f, lo + guard, hi - guard), 0.5 * (lo + hi))
        xy = a[idx] + t_new[:, None] * (b[idx] - a[idx])
        fine, y, sign, condition, failed = prop.solve_from(xy, seed_ids[idx],
                                                           ground=K.GROUND_ONLY if ground else K.NO_GROUND_PASS)
        mask = np.zeros(idx.size, dtype=np.int64)
        f = np.flatnonzero(fine)
        sols = None  # cable quantities of the fine poses, reused by the margins
        if f.size:
            mask[f], sols = prop._condition_mask(xy[f], y[f])
        inside = fine & (mask == 0)
        in_f = mask[f] == 0  # the inside poses, among the fine ones
        # In: the in end moves, with its solution.
        go_in = idx[inside]
        if go_in.size:
            ids = store.add(y[inside], xy[inside], sign[inside], condition[inside])
            t_in[go_in] = t_new[inside]
            seed_ids[go_in] = ids
            m_in[go_in] = _margins(prop, margin_fns, label[go_in], xy[inside], y[inside], sols.take(in_f))
            stay = go_in[moved[go_in] == 1]  # out end kept twice: halve its margin
            m_out[stay] *= 0.5
            moved[go_in] = 1
        # Out: the out end moves; its condition may change near the crossing.
        out = ~inside
        go_out = idx[out]
        if go_out.size:
            t_out[go_out] = t_new[out]
            new_label = np.where(fine[out], _lowest(mask[out]), failed[out])
            label[go_out] = new_label
            m_out[go_out] = np.nan
            fo = np.flatnonzero(fine[out])
            if fo.size:
                m_out[go_out[fo]] = _margins(prop, margin_fns, new_label[fo], xy[out][fo], y[out][fo],
                                             sols.take(~in_f))
            m_in[go_out] = _margins(prop, margin_fns, label[go_out], a[go_out] + t_in[go_out, None]
                                    * (b[go_out] - a[go_out]), store.y[seed_ids[go_out]])
            stay = go_out[moved[go_out] == 2]  # in end kept twice: halve its margin
            m_in[stay] *= 0.5
            moved[go_out] = 2
    moved_out = np.flatnonzero((t_out < 1.0) & ground)  # (the lifted edges' out ends that are trials)
    if moved_out.size:
        label[moved_out] = _label_from_optimum(prop, a[moved_out] + t_out[moved_out, None] * (b - a)[moved_out],
                                               optimum_ids[moved_out], label[moved_out])
    xy = a + t_in[:, None] * (b - a)
    final_margin = _margins(prop, margin_fns, label, xy, store.y[seed_ids])
    return xy, label, store.y[seed_ids], final_margin


def _label_from_optimum(prop, xy: np.ndarray, optimum_ids: np.ndarray, label: np.ndarray) -> np.ndarray:
    """The labels of a lifted edge's vertices whose out end is a bisection
    trial (``xy``): that of the trial's tension optimum, Newton from the out
    cell's solution ``optimum_ids`` without the ground's pass, as the section
    labels its out poses (the pass's member, which left the trial out, is
    another member of the family); ``label`` (the pass's) kept where that
    optimum meets every condition."""
    fine, y, _, _, failed = prop.solve_from(xy, optimum_ids)
    out = np.where(fine, -1, failed)
    f = np.flatnonzero(fine)
    if f.size:
        mask = prop._condition_mask(xy[f], y[f])[0]
        out[f] = np.where(mask == 0, label[f], _lowest(mask))
    return out


#: Edges followed per compiled call (between two budget checks), and the poses
#: of the budget each edge reserves.
EDGE_CHUNK, EDGE_RESERVE = 512, 256


def locate_events(prop, in_cells: np.ndarray, out_cells: np.ndarray, tolerance: float):
    """Each vertex at the first event on its edge, as a path check finds it
    (continuation_kernel.edge_events): the in end's branch is followed toward the out
    end; a condition crossing, a fold (``singular``) or an end of the branch
    with no fold (``no_solution``) is the event, located to the tolerance.
    Edges on which the branch reaches the out end inside (the propagation's
    Newton failed there, continuation does not), the region's padding and
    edges whose out end violates a custom condition keep :func:`locate`'s
    bisection.  So do the edges of a lifted in end (a redundant robot's member
    that keeps a cable off the ground where its tension optimum does not:
    border._Propagation.lift), with the ground's pass, which the following
    does not run (it would at every step beyond such a border, at a cost).
    Same returns as :func:`locate`."""
    g, store = prop.grid, prop.store
    n = len(in_cells)
    a = g.xy(in_cells)
    b = g.xy(out_cells)
    y_in = store.y[g.solution[in_cells]]
    length = np.linalg.norm(b - a, axis=1)
    primary = g.primary[out_cells].astype(int)
    # The region's padding is not solved; a custom condition (Python) is not
    # seen by the compiled following: those edges keep the bisection.
    region = (primary == len(prop.conditions)) | np.isin(primary, [k for k, _ in prop.custom])
    lifted = np.isin(in_cells, prop.lifted_cells()) & ~region
    region |= lifted
    kind = np.full(n, PK.NO_EVENT, dtype=np.int64)
    t_event = np.zeros(n)
    code = np.zeros(n, dtype=np.int64)
    y_event = y_in.copy()
    z = prop.request.altitude
    todo = np.flatnonzero(~region)
    counters = np.zeros(2, dtype=np.int64)
    model = prop.robot_model
    start = 0
    while start < todo.size:
        # Each edge reserves EDGE_RESERVE poses of the budget (an edge takes
        # 10-40), so the pose budget holds within the chunk.
        left = prop.request.max_poses - prop.solved
        m = int(min(EDGE_CHUNK, todo.size - start, max(1, left // EDGE_RESERVE)))
        if not prop.work_left(m * EDGE_RESERVE, "while locating the polygon vertices"):
            break
        idx = todo[start:start + m]
        start += m
        prop.report("polygons")
        before, iterations = counters[PK.N_TRIED], counters[PK.N_ITERATIONS]
        pa, pb = np.c_[a[idx], np.full(idx.size, z)], np.c_[b[idx], np.full(idx.size, z)]
        k_, t_, c_, y_ = (np.zeros(idx.size, dtype=np.int64), np.zeros(idx.size), np.zeros(idx.size, dtype=np.int64),
                          np.ascontiguousarray(y_in[idx]))
        PK.edge_events(model, SINGULAR_CONDITION, pa, pb, prop.rotation, np.ascontiguousarray(y_in[idx]),
                       np.minimum(1.0, tolerance / length[idx]), prop.codes, prop.limits, False, k_, t_, c_, y_,
                       counters, min(prop.threads, idx.size))
        kind[idx], t_event[idx], code[idx], y_event[idx] = k_, t_, c_, y_
        prop.count_solved(int(counters[PK.N_TRIED] - before), int(counters[PK.N_ITERATIONS] - iterations))
    label = np.where(code == PK.SINGULAR, prop.i_singular, np.where(code == PK.NO_SOLUTION, prop.i_no_solution, code))
    xy = a + t_event[:, None] * (b - a)
    rest = np.flatnonzero(((kind == PK.NO_EVENT) | region) & ~lifted)
    if rest.size:
        xy[rest], label[rest], y_event[rest], _ = locate(prop, in_cells[rest], out_cells[rest], tolerance)
    rest = np.flatnonzero(lifted)
    if rest.size:
        xy[rest], label[rest], y_event[rest], _ = locate(prop, in_cells[rest], out_cells[rest], tolerance, True)
    margin_fns = {k: c.margin for k, c in prop.optional if c.margin is not None}
    return xy, label, y_event, _margins(prop, margin_fns, label, xy, y_event)


def _lowest(mask: np.ndarray) -> np.ndarray:
    return cond.lowest_bit(mask).astype(int)


def _margins(prop, margin_fns, label, xy, y, sols: Solutions | None = None) -> np.ndarray:
    """Margin of each pose's labelled condition at solution y (nan where none).

    ``sols``: the poses' cable quantities when the caller has them already.
    """
    out = np.full(len(label), np.nan)
    if len(label) == 0:
        return out
    for k, fn in margin_fns.items():
        pick = np.flatnonzero(label == k)
        if pick.size == 0:
            continue
        if sols is None:
            sols = prop.solutions_at(xy, y)
        out[pick] = np.asarray(fn(prop.robot, prop.request.limits, sols))[pick]
    return out


def polygonal_border(prop, border: np.ndarray, tolerance: float = TOLERANCE) -> PolygonalBorder:
    """Polygonal border of a finished propagation (``border``: its border cells)."""
    g = prop.grid
    links = marching_segments(g, border)
    edges = np.array(sorted(set(links) | set(links.values())), dtype=np.int64)
    c1, c2 = edge_cells(g, edges)
    in_first = g.status[c1] == IN
    in_cells = np.where(in_first, c1, c2)
    out_cells = np.where(in_first, c2, c1)
    solved_before = prop.solved
    xy, label, y, margin = locate_events(prop, in_cells, out_cells, tolerance)
    names = np.array(prop.names, dtype=object)
    chains, polylines = [], []
    order = []
    perimeter: dict[str, float] = {}
    for ids, closed in chains_of(links):
        k = np.searchsorted(edges, ids)  # edges is sorted: the vertex of each edge id
        order.append(k)
        labels = tuple(names[label[k if closed else k[:-1]]].tolist())
        chain = BorderChain(xy[k], labels, closed)
        chains.append(chain)
        for name, length in zip(labels, chain.segment_lengths().tolist()):
            perimeter[name] = perimeter.get(name, 0.0) + length
        polylines.extend(_runs(chain))
    order_all = np.concatenate(order) if order else np.empty(0, dtype=int)
    stats = {"vertices": int(len(edges)), "poses_solved": prop.solved - solved_before}
    return PolygonalBorder(
        chains=tuple(chains),
        polylines=tuple(polylines),
        area=float(sum(c.signed_area for c in chains)),
        perimeter=perimeter,
        tolerance=tolerance,
        vertex_solutions=(y[order_all, : prop.robot.n_cables] if len(order_all)
                          else np.empty((0, prop.robot.n_cables, 3))),
        vertex_orientation=(None if not prop.robot.free_angles
                            else y[order_all, prop.robot.n_cables] if len(order_all) else np.empty((0, 3))),
        vertex_margin=margin[order_all] if len(order_all) else np.empty(0),
        stats=stats,
    )


def _runs(chain: BorderChain) -> list[Polyline]:
    """Split a chain into maximal runs of segments with the same condition."""
    v = chain.vertices
    runs = chain.runs()
    if len(runs) == 1 and chain.closed:
        return [Polyline(runs[0]["condition"], True, v.copy())]
    out = []
    for run in runs:
        idx = [(run["start"] + q) % len(v) for q in range(run["segments"] + 1)]
        out.append(Polyline(run["condition"], False, v[idx]))
    return out
