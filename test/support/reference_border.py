"""Reference for the compiled propagation: the border propagation as it was
written in Python and numpy (one batched Newton call per wave), before
cdpr_workspace/section/propagation_kernel.py replaced it.  test_border compares the
two on the paper's cases: same poses, same statuses, same labels.

Approximate border of a horizontal cross-section of the workspace (docs/method.md, section 5).

The cross-section fixes the altitude of G and the platform orientation; (x, y) is
free, on a grid of step ``alpha`` through the start pose.  The *alpha set* (heart)
of a pose is its 8 grid neighbours; a pose is an *alpha part of the border* when
it and its alpha set hold both in and out poses.

Initialisation marches from the start pose along +x, -x, +y, -y until the status
flips; both poses of each flip go to the work list L.  Propagation takes the
poses of L, keeps those that are alpha parts of the border, and puts their
unexamined alpha sets into L, until L is empty.  L is processed in *waves*: every
pose whose status a wave needs is solved in one batched Newton call, each seeded
with the IK solution of an adjacent pose.  Only poses next to the border are ever
solved.

The grid is stored as flat arrays over a bounding region (default: the horizontal
bounding box of the winches, outside which a suspended robot cannot balance),
padded by one ring of cells that count as out with condition ``region``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cdpr_workspace.model import conditions as cond
from cdpr_workspace.model.cable import tension_at_winch
from cdpr_workspace.model.conditions import Condition, Limits, Solutions
from cdpr_workspace.section import propagation_kernel as K
from cdpr_workspace.kinematics.ik import (SINGULAR_CONDITION, Scales, condition_number, escape_margin, newton, pose_geometry,
                              solve_ik)
from cdpr_workspace.model.pose import MAX_COORDINATE, PoseError, matrix_to_rpy
from cdpr_workspace.section.border import CrossSection, SectionError, SectionRequest, check_request
from cdpr_workspace.model.robot import N_CABLES, Robot

UNKNOWN, IN, OUT = 0, 1, 2
#: Largest grid (cells over the bounding region) a request may allocate:
#: 14 bytes a cell, 280 MB at most.
MAX_CELLS = 20_000_000
#: Sub-steps of the continuation retry from the seed's pose to a pose where plain
#: Newton failed.
RETRY_SUBSTEPS = 4
#: Newton in the propagation: at most this many iterations, and given up from the
#: STALL_AFTER-th on when the residual stops halving.
MAX_ITERATIONS = 12
STALL_AFTER = 4
#: A failed continuation is labelled singular (a fold of the solution branch)
#: when the condition number at its last converged sub-step grew by this factor
#: over the seed's, or the determinant of the reduced Jacobian changed sign.
FOLD_GROWTH = 3.0
#: A progress callback is called at most this often [s] (and once per phase).
PROGRESS_INTERVAL = 0.25
#: ``truncated_reason`` of a propagation stopped by its ``cancel`` callable.
CANCELED = "canceled"

#: Progress report: {"phase": "start" | "march" | "propagation" | "polygons" | "done",
#: "poses_solved", "border_poses", "newton_iterations", "seconds"}.
Progress = Callable[[dict], None]


class _Grid:
    """Flat arrays over the padded grid of a request."""

    def __init__(self, request: SectionRequest, region, n_conditions: int):
        alpha = request.alpha
        sx, sy = request.start
        x_min, x_max, y_min, y_max = region
        # Grid indices relative to the start pose, padded by one ring.
        self.i_lo = math.ceil((x_min - sx) / alpha - 1e-9) - 1
        i_hi = math.floor((x_max - sx) / alpha + 1e-9) + 1
        self.j_lo = math.ceil((y_min - sy) / alpha - 1e-9) - 1
        j_hi = math.floor((y_max - sy) / alpha + 1e-9) + 1
        self.nx, self.ny = i_hi - self.i_lo + 1, j_hi - self.j_lo + 1
        size = self.nx * self.ny
        self.alpha, self.sx, self.sy = alpha, sx, sy
        self.status = np.zeros(size, dtype=np.int8)
        self.primary = np.full(size, -1, dtype=np.int16)
        self.mask = np.zeros(size, dtype=np.int32)  # bit k: names[k] holds (< 32 conditions)
        self.solution = np.full(size, -1, dtype=np.int32)
        self.own = np.zeros(size, dtype=bool)
        self.examined = np.zeros(size, dtype=bool)
        pad = np.zeros((self.nx, self.ny), dtype=bool)
        pad[0, :] = pad[-1, :] = pad[:, 0] = pad[:, -1] = True
        self.padding = pad.ravel()
        region_bit = n_conditions  # the REGION condition comes after the request's
        self.status[self.padding] = OUT
        self.primary[self.padding] = region_bit
        self.mask[self.padding] = 1 << region_bit
        ny = self.ny
        # Alpha set: orthogonal neighbours first (preferred seeds), then diagonal.
        self.offsets = np.array([ny, -ny, 1, -1, ny + 1, ny - 1, -ny + 1, -ny - 1])

    def cell(self, i: int, j: int) -> int:
        return (i - self.i_lo) * self.ny + (j - self.j_lo)

    def xy(self, cells: np.ndarray) -> np.ndarray:
        i = cells // self.ny + self.i_lo
        j = cells % self.ny + self.j_lo
        # Rounded to a nanometre so that grid coordinates print as they are meant.
        return np.round(np.stack([self.sx + i * self.alpha, self.sy + j * self.alpha], axis=-1), 9)

    def neighbours(self, cells: np.ndarray) -> np.ndarray:
        """(n, 8) alpha sets; never called on padding cells, so always in range."""
        return cells[:, None] + self.offsets[None, :]


class _Solutions:
    """Growable store of the IK solutions poses keep."""

    def __init__(self):
        self.y = np.empty((1024, N_CABLES, 3))
        self.xy = np.empty((1024, 2))
        self.sign = np.empty(1024)
        self.condition = np.empty(1024)
        self.n = 0

    def add(self, y, xy, sign, condition) -> np.ndarray:
        k = len(y)
        while self.n + k > len(self.sign):
            for name in ("y", "xy", "sign", "condition"):
                old = getattr(self, name)
                setattr(self, name, np.concatenate([old, np.empty_like(old)]))
        ids = np.arange(self.n, self.n + k)
        self.y[ids], self.xy[ids], self.sign[ids], self.condition[ids] = y, xy, sign, condition
        self.n += k
        return ids


class _Propagation:
    threads = 1  # of the polygons' compiled vertex location

    def __init__(self, robot: Robot, request: SectionRequest, *, progress: Progress | None = None,
                 cancel: Callable[[], bool] | None = None):
        self.robot = robot
        self.request = request
        self._progress = progress
        self._cancel = cancel
        self._last_report = -math.inf
        self.border_poses = 0
        region = check_request(robot, request)
        self.rotation = np.asarray(request.rotation, dtype=float)
        try:
            self.conditions: tuple[Condition, ...] = cond.resolve(request.conditions)
        except cond.ConditionError as error:
            raise SectionError(str(error)) from None
        self.names = tuple(c.name for c in self.conditions) + (cond.REGION.name,)
        self.i_singular = self.names.index("singular")
        self.i_no_solution = self.names.index("no_solution")
        self.optional = [(k, c) for k, c in enumerate(self.conditions) if not c.solver]
        self.grid = _Grid(request, region, len(self.conditions))
        self.store = _Solutions()
        self.solved = 0
        self.iterations = 0
        self.retries = 0
        self.waves = 0
        self.truncated_reason = ""
        self.t0 = time.perf_counter()

    # -- solving ---------------------------------------------------------------

    def _positions(self, xy: np.ndarray) -> np.ndarray:
        return np.c_[xy, np.full(len(xy), self.request.altitude)]

    def _newton(self, xy: np.ndarray, y0: np.ndarray):
        geometry = pose_geometry(self.robot, self._positions(xy), self.rotation)
        result = newton(self.robot, geometry, y0, max_iterations=MAX_ITERATIONS, stall_after=STALL_AFTER)
        self.iterations += int(result.iterations.sum())
        escaped = result.converged & (escape_margin(self.robot, geometry, result.y) > 0.0)
        if escaped.any():  # an escaped solution is no solution of the workspace
            result.converged[escaped] = False
            result.condition[escaped] = np.inf
            result.determinant_sign[escaped] = 0.0
        return result

    def _condition_mask(self, xy: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, Solutions]:
        """Bit mask of the optional conditions violated by solutions y at xy."""
        positions = self._positions(xy)
        geometry = pose_geometry(self.robot, positions, self.rotation)
        sols = Solutions.of(self.robot, positions, y, geometry)
        mask = np.zeros(len(xy), dtype=np.int64)
        for k, c in self.optional:
            mask |= np.asarray(c.violated(self.robot, self.request.limits, sols), dtype=bool).astype(np.int64) << k
        return mask, sols

    def evaluate(self, cells, xy, y, ids):
        """Status of converged, non-singular poses from the optional conditions."""
        g = self.grid
        mask, _ = self._condition_mask(xy, y)
        g.mask[cells] = mask
        g.status[cells] = np.where(mask == 0, IN, OUT)
        g.primary[cells] = np.where(mask == 0, -1, _lowest_bit(mask))
        g.solution[cells] = ids
        g.own[cells] = True

    def solve_from(self, xy: np.ndarray, seed_ids: np.ndarray, guess: np.ndarray, predicted: np.ndarray):
        """Newton at poses ``xy`` (n, 2): from ``guess`` (n, 6, 3) where
        ``predicted``, kept when on the seed's branch with a correction smaller
        than the prediction's step; else from the stored solutions
        ``seed_ids``; retried by continuation where that fails too.  Returns (fine, y, sign, condition, failed_label) over the
        poses: ``fine`` where a regular solution on the seed's branch was
        reached, else the label (index in ``names``) of the failure."""
        store = self.store
        self.solved += len(xy)
        n = len(xy)
        y, sign, condition = np.empty((n, N_CABLES, 3)), np.zeros(n), np.full(n, np.inf)
        good, plain = np.zeros(n, dtype=bool), ~predicted
        idx = np.flatnonzero(predicted)
        if idx.size:
            result = self._newton(xy[idx], guess[idx])
            f_s = Scales.of(self.robot).force
            small = np.array([K.distance(result.y[m], guess[i], f_s, N_CABLES)
                              <= K.distance(guess[i], store.y[seed_ids[i]], f_s, N_CABLES)
                              for m, i in enumerate(idx)], dtype=bool)
            ok = result.converged & (result.determinant_sign == store.sign[seed_ids[idx]]) & small
            good[idx] = ok
            plain[idx] = ~ok
            y[idx], sign[idx], condition[idx] = result.y, result.determinant_sign, result.condition
        idx = np.flatnonzero(plain)
        if idx.size:
            result = self._newton(xy[idx], store.y[seed_ids[idx]])
            good[idx] = result.converged & (result.determinant_sign == store.sign[seed_ids[idx]])
            y[idx], sign[idx], condition[idx] = result.y, result.determinant_sign, result.condition
        failed_label = np.full(len(xy), -1)
        retry = np.flatnonzero(~good)
        if retry.size:
            self.retries += retry.size
            ok, y_r, sign_r, cond_r, label = self._continue(xy[retry], seed_ids[retry])
            good[retry] = ok
            y[retry[ok]], sign[retry[ok]], condition[retry[ok]] = y_r[ok], sign_r[ok], cond_r[ok]
            failed_label[retry] = label
        singular = good & ~(condition < SINGULAR_CONDITION)
        failed_label[singular] = self.i_singular
        return good & ~singular, y, sign, condition, failed_label

    def solve(self, cells: np.ndarray) -> None:
        """Solve unknown, non-padding ``cells``, each from the own solution of a
        neighbour, in rounds: a pose without one waits for the next round, and
        stays unknown once a round solves nothing (a failed neighbour hands no
        seed on)."""
        while cells.size:
            ready = self.grid.own[self.grid.neighbours(cells)].any(axis=1)
            if not ready.any():
                return
            self._solve_round(cells[ready])
            cells = cells[~ready]

    def _solve_round(self, cells: np.ndarray) -> None:
        g, store = self.grid, self.store
        nb = g.neighbours(cells)
        # Seeds: the neighbours' own solutions, orthogonal first.
        has = g.own[nb]
        choice = np.argmax(has * 16 - np.arange(8)[None, :], axis=1)
        seed_cells = nb[np.arange(len(cells)), choice]
        seed_ids = g.solution[seed_cells]
        # First-order prediction from the seed and the pose beyond it on the same
        # line, when both have solutions of their own on one branch: linear in
        # (log fx, fz, log L0).
        guess = store.y[seed_ids].copy()
        far_cells = seed_cells + g.offsets[choice]
        far_ids = g.solution[far_cells]
        line = g.own[seed_cells] & g.own[far_cells] & (store.sign[far_ids] == store.sign[seed_ids])
        near, far = store.y[seed_ids[line]], store.y[far_ids[line]]
        guess[line, :, 0] = near[..., 0] * near[..., 0] / far[..., 0]
        guess[line, :, 1] = 2.0 * near[..., 1] - far[..., 1]
        guess[line, :, 2] = near[..., 2] * near[..., 2] / far[..., 2]
        xy = g.xy(cells)
        fine, y, sign, condition, failed_label = self.solve_from(xy, seed_ids, guess, line)
        # A failure is retried from the own solutions of its other in
        # neighbours on another branch (K.SEED_DISTINCT from every earlier
        # candidate's).
        f_s = Scales.of(self.robot).force
        for i in np.flatnonzero(~fine):
            others = nb[i][has[i] & (g.status[nb[i]] == IN)]
            candidates = np.r_[seed_ids[i], g.solution[others[others != seed_cells[i]]]]
            for c in range(1, len(candidates)):
                if fine[i]:
                    break
                first_in = g.status[seed_cells[i]] == IN
                if not all(K.distance(store.y[candidates[c]], store.y[candidates[d]], f_s, N_CABLES) > K.SEED_DISTINCT
                           for d in range(0 if first_in else 1, c)):
                    continue
                ok, y_c, sign_c, condition_c, _ = self.solve_from(xy[i:i + 1], candidates[c:c + 1], guess[i:i + 1],
                                                                  np.zeros(1, dtype=bool))
                if ok[0]:
                    fine[i], y[i], sign[i], condition[i] = True, y_c[0], sign_c[0], condition_c[0]
        if np.any(fine):
            idx = np.flatnonzero(fine)
            ids = store.add(y[idx], xy[idx], sign[idx], condition[idx])
            self.evaluate(cells[idx], xy[idx], y[idx], ids)
        bad = np.flatnonzero(~fine)
        if bad.size:
            c = cells[bad]
            g.status[c] = OUT
            g.primary[c] = failed_label[bad]
            g.mask[c] = np.int32(1) << failed_label[bad].astype(np.int32)
            g.solution[c] = -1
            g.own[c] = False

    def _continue(self, xy_target: np.ndarray, seed_ids: np.ndarray):
        """Retry by continuation: sub-steps from the seed's pose to the target.

        Returns (ok, y, sign, condition, label for failures) over the targets.
        """
        store = self.store
        start = store.xy[seed_ids]
        y = store.y[seed_ids].copy()
        sign = store.sign[seed_ids].copy()
        seed_condition = store.condition[seed_ids]
        last_condition = seed_condition.copy()
        alive = np.ones(len(seed_ids), dtype=bool)
        flipped = np.zeros(len(seed_ids), dtype=bool)
        condition = np.full(len(seed_ids), np.inf)
        for k in range(1, RETRY_SUBSTEPS + 1):
            idx = np.flatnonzero(alive)
            if idx.size == 0:
                break
            xy = start[idx] + (k / RETRY_SUBSTEPS) * (xy_target[idx] - start[idx])
            result = self._newton(xy, y[idx])
            same = result.determinant_sign == sign[idx]
            ok = result.converged & same
            flipped[idx[result.converged & ~same]] = True
            y[idx[ok]] = result.y[ok]
            last_condition[idx[ok]] = result.condition[ok]
            condition[idx[ok]] = result.condition[ok]
            alive[idx[~ok]] = False
        grew = last_condition >= FOLD_GROWTH * seed_condition
        label = np.where(flipped | grew, self.i_singular, self.i_no_solution)
        return alive, y, sign, condition, label

    # -- the algorithm ---------------------------------------------------------

    def canceled(self) -> bool:
        """True once the caller's cancel callable said so (it is then not asked again)."""
        if self.truncated_reason == CANCELED:
            return True
        if self._cancel is not None and self._cancel():
            self.truncated_reason = CANCELED
            return True
        return False

    def report(self, phase: str, force: bool = False) -> None:
        """Call the progress callback, at most every PROGRESS_INTERVAL seconds."""
        now = time.perf_counter()
        if self._progress is None or not (force or now - self._last_report >= PROGRESS_INTERVAL):
            return
        self._last_report = now
        self._progress({"phase": phase, "poses_solved": self.solved, "border_poses": self.border_poses,
                        "newton_iterations": self.iterations, "seconds": now - self.t0})

    def _budget_left(self, n_next: int) -> bool:
        if self.canceled():
            return False
        if self.solved + n_next > self.request.max_poses:
            self.truncated_reason = f"pose budget of {self.request.max_poses} poses reached"
            return False
        budget = self.request.time_budget
        if budget is not None and time.perf_counter() - self.t0 > budget:
            self.truncated_reason = f"time budget of {budget} s reached"
            return False
        return True

    def start(self) -> int:
        """Solve the start pose the way solve_ik does (statics, continuation, then
        the multi-start search), or from the request's start solution."""
        g = self.grid
        c0 = g.cell(0, 0)
        xy = g.xy(np.array([c0]))
        position = self._positions(xy)[0]
        where = f"({xy[0, 0]}, {xy[0, 1]}, {self.request.altitude}) m"
        try:
            solutions = solve_ik(self.robot, position, self.rotation, initial_guess=self.request.start_solution)
        except PoseError as error:
            raise SectionError(f"start: {error}") from None
        self.solved += 1
        if not solutions:
            raise SectionError(f"start: no IK solution reached at {where}")
        y = solutions[0].unknowns[None]
        self.iterations += solutions[0].iterations
        condition, sign = condition_number(self.robot, pose_geometry(self.robot, position[None], self.rotation), y)
        if not condition[0] < SINGULAR_CONDITION:
            raise SectionError(f"start: the pose {where} is singular")
        ids = self.store.add(y, xy, sign, condition)
        self.evaluate(np.array([c0]), xy, y, ids)
        if g.status[c0] != IN:
            names = [n for k, n in enumerate(self.names) if g.mask[c0] >> k & 1]
            raise SectionError(f"start: the pose {where} is out of the workspace ({', '.join(names)})")
        return c0

    def march(self, c0: int) -> np.ndarray:
        """March along +x, -x, +y, -y (all four in one batch per step) until the
        status flips; returns the flip pairs for L."""
        g = self.grid
        steps = g.offsets[:4]
        current = np.full(4, c0)
        active = np.ones(4, dtype=bool)
        found: list[int] = []
        while np.any(active):
            nxt = current + steps
            unknown = np.flatnonzero(active & (g.status[nxt] == UNKNOWN))
            if unknown.size:
                if not self._budget_left(unknown.size):
                    break
                self.solve(np.unique(nxt[unknown]))
                self.report("march")
            flips = active & (g.status[nxt] != g.status[current])
            for d in np.flatnonzero(flips):
                found += [int(current[d]), int(nxt[d])]
            active &= ~flips
            current = np.where(active, nxt, current)
        return np.array(sorted(set(c for c in found if not g.padding[c])), dtype=np.int64)

    def propagate(self, work: np.ndarray) -> np.ndarray:
        g = self.grid
        border: list[np.ndarray] = []
        while work.size:
            wave = work[~g.examined[work]]
            if wave.size == 0:
                break
            nb = g.neighbours(wave)
            need = np.unique(nb[g.status[nb] == UNKNOWN])
            if not self._budget_left(need.size):
                break
            self.waves += 1
            self.solve(need)
            g.examined[wave[g.status[wave] != UNKNOWN]] = True
            inside = g.status[np.c_[wave, nb]] == IN
            is_border = inside.any(axis=1) & ~inside.all(axis=1) & (g.status[wave] != UNKNOWN)
            border.append(wave[is_border])
            self.border_poses += int(is_border.sum())
            self.report("propagation")
            fresh = nb[is_border].ravel()
            # Padding cells next to the border: where the bounding region cuts it.
            # They are reported (condition "region") but never solved.
            cut = np.unique(fresh[g.padding[fresh] & ~g.examined[fresh]])
            if cut.size:
                g.examined[cut] = True
                border.append(cut)
            fresh = fresh[~g.examined[fresh] & ~g.padding[fresh]]
            work = np.unique(fresh)
        return np.concatenate(border) if border else np.empty(0, dtype=np.int64)

    def run(self) -> CrossSection:
        self.report("start", force=True)
        c0 = self.start()
        work = self.march(c0)
        border = self.propagate(work) if not self.truncated_reason else np.empty(0, dtype=np.int64)
        result = self._result(border)
        if False:  # the reference stops at the border poses
            from cdpr_workspace.section.polygons import polygonal_border

            self.report("polygons", force=True)
            t0 = time.perf_counter()
            tolerance = min(self.request.polygon_tolerance, self.request.alpha / 2)
            result.polygons = polygonal_border(self, border, tolerance)
            result.stats["polygon_seconds"] = time.perf_counter() - t0
            result.stats["polygon_poses_solved"] = result.polygons.stats["poses_solved"]
            result.stats["polygon_vertices"] = result.polygons.stats["vertices"]
            if self.truncated_reason == CANCELED:  # canceled while locating the vertices
                result.stats.update(truncated=True, truncated_reason=CANCELED)
        self.report("done", force=True)
        return result

    def _result(self, border: np.ndarray) -> CrossSection:
        g, store = self.grid, self.store
        xy = g.xy(border)
        inside = g.status[border] == IN
        names = np.array(("none",) + self.names, dtype=object)
        condition = names[g.primary[border].astype(int) + 1]
        violated = [tuple(n for k, n in enumerate(self.names) if m >> k & 1) for m in g.mask[border]]
        has = g.solution[border] >= 0  # region cells have none
        solutions = np.full((border.size, N_CABLES, 3), np.nan)
        solutions[has] = store.y[g.solution[border][has]]
        solution_xy = np.full((border.size, 2), np.nan)
        solution_xy[has] = store.xy[g.solution[border][has]]
        max_t = np.zeros(N_CABLES)
        max_l = np.zeros(N_CABLES)
        if np.any(inside):
            s = solutions[inside]
            w = self.robot.cable_weight
            max_t = tension_at_winch(s[..., 0], s[..., 1], s[..., 2], w).max(axis=0)
            max_l = s[..., 2].max(axis=0)
        # Poses at the bounding region mean the border was cut there.
        hit_region = bool(np.any(condition == cond.REGION.name))
        if hit_region and not self.truncated_reason:
            self.truncated_reason = "the border reaches the bounding region"
        stats = {
            "poses_solved": self.solved,
            "newton_iterations": self.iterations,
            "seconds": time.perf_counter() - self.t0,
            "truncated": bool(self.truncated_reason),
            "truncated_reason": self.truncated_reason,
            "border_poses": int(border.size),
            "waves": self.waves,
            "continuation_retries": self.retries,
        }
        return CrossSection(
            robot=self.robot.name,
            altitude=float(self.request.altitude),
            alpha=float(self.request.alpha),
            rpy=matrix_to_rpy(self.rotation),
            start=(float(self.request.start[0]), float(self.request.start[1])),
            conditions=tuple(c.name for c in self.conditions),
            x=xy[:, 0],
            y=xy[:, 1],
            inside=inside,
            condition=condition.astype(str),
            violated=violated,
            solutions=solutions,
            own_solution=g.own[border],
            solution_xy=solution_xy,
            stats=stats,
            max_tension_at_winch=max_t,
            max_rest_length=max_l,
        )


def _lowest_bit(mask: np.ndarray) -> np.ndarray:
    """Index of the lowest set bit of each positive mask (the primary condition)."""
    mask = np.asarray(mask, dtype=np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        bit = np.log2((mask & -mask).astype(float))
    return np.where(mask > 0, bit, -1).astype(np.int16)


def reference_cross_section(robot: Robot, request: SectionRequest) -> CrossSection:
    """The border as the Python propagation computes it (no polygons)."""
    return _Propagation(robot, request).run()
