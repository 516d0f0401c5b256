"""Cross-section propagation: bracketing of conditions, convergence in alpha,
inner components, bounded work, determinism."""

import math
from dataclasses import replace

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree

from cdpr_workspace.kinematics import ik
from cdpr_workspace.section.border import SectionError, SectionRequest, cross_section
from cdpr_workspace.model.conditions import Condition, Limits, Solutions
from cdpr_workspace.model.pose import rpy_to_matrix

Z, START = 2.0, (3.0, 8.0)


def request(alpha, conditions=("tension", "ground"), **kw):
    return SectionRequest(altitude=Z, alpha=alpha, start=START, conditions=conditions, **kw)


@pytest.fixture(scope="module")
def case3(robot):
    return cross_section(robot, request(0.05))


@pytest.fixture(scope="module")
def case3_coarse(robot):
    return cross_section(robot, request(0.1))


def quantities(robot, x, y, solution):
    positions = np.array([[x, y, Z]])
    geometry = ik.pose_geometry(robot, positions)
    return Solutions.of(robot, positions, solution[None], geometry), geometry


def neighbour_pairs(section):
    """(in index, out index) of border poses that are grid neighbours."""
    points = np.c_[section.x, section.y]
    tree = cKDTree(points)
    pairs = []
    for i in np.flatnonzero(section.inside):
        for j in tree.query_ball_point(points[i], section.alpha * 1.5):
            if not section.inside[j]:
                pairs.append((i, j))
    return pairs


def test_every_in_out_pair_brackets_its_condition(robot, case3):
    pairs = neighbour_pairs(case3)
    assert len(pairs) > 500
    checked = set()
    for i, j in pairs:
        if i not in checked:
            checked.add(i)
            s, geometry = quantities(robot, case3.x[i], case3.y[i], case3.solutions[i])
            r_c, eq = ik.residual(robot, geometry, case3.solutions[i][None])
            assert ik.scaled_residual(robot, r_c, eq)[0] < 1e-8
            assert s.max_tension.max() <= robot.max_tension
            assert s.lowest_point_z.min() >= robot.ground_altitude
        name = case3.condition[j]
        if name in ("singular", "no_solution"):
            # A failed pose keeps no solution: it hands no seed on (the
            # propagation's rule, docs/method.md section 5).
            assert not case3.own_solution[j] and np.all(np.isnan(case3.solutions[j]))
            assert np.all(np.isnan(case3.solution_xy[j]))
            continue
        s, geometry = quantities(robot, case3.x[j], case3.y[j], case3.solutions[j])
        if name == "ground":
            assert case3.own_solution[j]
            assert s.lowest_point_z.min() < robot.ground_altitude
        else:
            assert name == "tension" and s.max_tension.max() > robot.max_tension


def test_labels_of_case_3(case3):
    counts = case3.count_by_condition()
    assert counts["ground"] > counts.get("no_solution", 0)
    assert set(counts) <= {"none", "singular", "no_solution", "tension", "ground"}
    assert not case3.truncated


def test_halving_alpha_moves_the_border_by_about_alpha(case3, case3_coarse):
    fine = np.c_[case3.x, case3.y][case3.inside]
    coarse = np.c_[case3_coarse.x, case3_coarse.y][case3_coarse.inside]
    d_fine_to_coarse = cKDTree(coarse).query(fine)[0]
    d_coarse_to_fine = cKDTree(fine).query(coarse)[0]
    assert np.percentile(d_fine_to_coarse, 99) <= 0.1 + 1e-9
    assert np.percentile(d_coarse_to_fine, 99) <= 0.1 + 1e-9
    assert max(d_fine_to_coarse.max(), d_coarse_to_fine.max()) <= 0.25
    # The border is a curve: about twice as many border poses at half the step.
    assert 1.6 < len(case3.x) / len(case3_coarse.x) < 2.4


def test_per_cable_maxima_over_the_in_border_poses(robot, case3):
    s = case3.solutions[case3.inside]
    w = robot.cable_weight
    np.testing.assert_allclose(case3.max_tension_at_winch, np.hypot(s[..., 0], s[..., 1] - w * s[..., 2]).max(0))
    np.testing.assert_allclose(case3.max_rest_length, s[..., 2].max(0))
    assert np.all(case3.max_tension_at_winch < robot.max_tension)


def components(section, mask):
    points = np.c_[section.x, section.y][mask]
    tree = cKDTree(points)
    label = -np.ones(len(points), dtype=int)
    n = 0
    for start in range(len(points)):
        if label[start] >= 0:
            continue
        stack = [start]
        label[start] = n
        while stack:
            k = stack.pop()
            for j in tree.query_ball_point(points[k], section.alpha * 1.5):
                if label[j] < 0:
                    label[j] = n
                    stack.append(j)
        n += 1
    return points, label, n


def test_a_removed_disc_gives_an_inner_border_component(robot):
    centre, radius = np.array([2.0, 8.0]), 0.3

    def in_disc(robot, limits, solutions):
        return np.hypot(*(solutions.positions[:, :2] - centre).T) < radius

    disc = Condition("disc", "synthetic hole (test)", in_disc)
    section = cross_section(robot, request(0.02, conditions=("ground", disc)))
    assert "disc" in section.conditions
    points, label, n = components(section, np.ones(len(section.x), dtype=bool))
    assert n >= 2
    distance = np.hypot(*(points - centre).T)
    ring = [c for c in range(n) if np.all(np.abs(distance[label == c] - radius) < 0.05)]
    assert len(ring) == 1
    ring_points = points[label == ring[0]]
    # A closed ring all around the disc.
    angles = np.arctan2(*(ring_points - centre).T[::-1])
    assert np.histogram(angles, bins=36, range=(-np.pi, np.pi))[0].min() > 0
    assert np.all(section.condition[np.abs(np.hypot(section.x - 2, section.y - 8) - radius) < 0.05][
        ~section.inside[np.abs(np.hypot(section.x - 2, section.y - 8) - radius) < 0.05]] == "disc")


def test_pose_budget_truncates(robot):
    section = cross_section(robot, request(0.02, max_poses=300))
    assert section.truncated and "pose budget" in section.stats["truncated_reason"]
    assert section.stats["poses_solved"] <= 300


def test_time_budget_truncates(robot):
    section = cross_section(robot, request(0.01, conditions=(), time_budget=0.05))
    assert section.truncated and "time budget" in section.stats["truncated_reason"]


def test_bounding_region_is_respected(robot):
    region = (2.0, 3.3, 6.5, 9.0)
    section = cross_section(robot, request(0.05, region=region))
    assert section.truncated and "region" in section.stats["truncated_reason"]
    assert "region" in set(section.condition)
    assert section.x.min() >= region[0] - 0.05 - 1e-9 and section.x.max() <= region[1] + 0.05 + 1e-9
    assert section.y.min() >= region[2] - 0.05 - 1e-9 and section.y.max() <= region[3] + 0.05 + 1e-9


def test_same_request_same_result(robot, case3):
    again = cross_section(robot, request(0.05))
    np.testing.assert_array_equal(again.x, case3.x)
    np.testing.assert_array_equal(again.y, case3.y)
    np.testing.assert_array_equal(again.condition, case3.condition)
    np.testing.assert_array_equal(again.solutions, case3.solutions)


def test_rest_length_and_min_tension_conditions(robot):
    limits = Limits(max_rest_length=16.5, min_tension=5.0)
    section = cross_section(robot, request(0.05, conditions=("rest_length", "min_tension"), limits=limits))
    counts = section.count_by_condition()
    assert counts.get("rest_length", 0) > 0 and counts.get("min_tension", 0) > 0
    for j in np.flatnonzero(section.condition == "rest_length"):
        assert section.solutions[j][:, 2].max() > 16.5
    for i in np.flatnonzero(section.inside):
        assert section.solutions[i][:, 2].max() <= 16.5


def test_orientation_other_than_identity(robot):
    from cdpr_workspace.model.pose import rpy_to_matrix

    section = cross_section(robot, request(0.05, rotation=rpy_to_matrix([0.0, 0.0, 0.2])))
    assert len(section.x) > 100 and section.inside.any()
    assert section.rpy[2] == pytest.approx(0.2)


@pytest.mark.parametrize(
    "changes,needle",
    [
        (dict(alpha=0.0), "alpha: got 0.0"),
        (dict(alpha=float("nan")), "alpha"),
        (dict(alpha=1e-5), "alpha: 1e-05 m over the region"),
        (dict(start=(40.0, 40.0)), "start: (40.0, 40.0) lies outside the region"),
        (dict(start=(0.0, 19.0)), "start: "),
        (dict(conditions=("tension", "wind")), "unknown condition 'wind'"),
        (dict(altitude=float("inf")), "altitude"),
        (dict(max_poses=0), "max_poses"),
        (dict(region=(3, 2, 0, 10)), "region"),
    ],
)
def test_bad_requests_name_the_field(robot, changes, needle):
    data = dict(altitude=Z, alpha=0.05, start=START, conditions=("ground",))
    data.update(changes)
    with pytest.raises(SectionError) as error:
        cross_section(robot, SectionRequest(**data))
    assert needle in str(error.value)


# -- the compiled propagation against the Python one it replaced --------------------

PAPER_CASES = {1: (), 2: ("tension",), 3: ("tension", "ground")}


def _same_border(a, b):
    """Same border poses with the same status, labels, kept solutions and work."""
    order_a, order_b = np.lexsort((a.y, a.x)), np.lexsort((b.y, b.x))
    np.testing.assert_array_equal(a.x[order_a], b.x[order_b])
    np.testing.assert_array_equal(a.y[order_a], b.y[order_b])
    np.testing.assert_array_equal(a.inside[order_a], b.inside[order_b])
    np.testing.assert_array_equal(a.condition[order_a], b.condition[order_b])
    assert [a.violated[k] for k in order_a] == [b.violated[k] for k in order_b]
    np.testing.assert_allclose(a.solutions[order_a], b.solutions[order_b], rtol=1e-12, atol=1e-12)
    for key in ("poses_solved", "newton_iterations", "truncated", "truncated_reason", "border_poses", "waves",
                "continuation_retries"):
        assert a.stats[key] == b.stats[key], key
    np.testing.assert_allclose(a.max_tension_at_winch, b.max_tension_at_winch, rtol=1e-12)


@pytest.mark.parametrize("alpha", [0.02, 0.01])
@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_compiled_propagation_equals_the_python_reference(robot, case, alpha):
    from test.support.reference_border import reference_cross_section

    req = request(alpha, conditions=PAPER_CASES[case], polygon_tolerance=None)
    _same_border(cross_section(robot, req), reference_cross_section(robot, req))


@pytest.mark.parametrize("changes", [
    dict(max_poses=3000),  # cut by the pose budget in the middle of the propagation
    dict(max_poses=40),  # cut during the march
    dict(region=(2.0, 3.3, 6.5, 9.0)),  # cut by the bounding region
    dict(rotation=rpy_to_matrix([0.05, -0.03, 0.2])),  # a tilted, turned platform
    dict(limits=Limits(max_tension=650.0, ground_altitude=-0.2)),
])
def test_compiled_propagation_equals_the_reference_when_cut_or_changed(robot, changes):
    from test.support.reference_border import reference_cross_section

    req = request(0.05, polygon_tolerance=None, **changes)
    _same_border(cross_section(robot, req), reference_cross_section(robot, req))


def _same_polygons(a, b):
    assert a.stats["polygon_poses_solved"] == b.stats["polygon_poses_solved"]
    assert a.polygons.as_dict() == b.polygons.as_dict()  # vertices as lists of floats, exactly


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one core: numba's pool has one thread")
@pytest.mark.parametrize("case", [1, 3])
def test_the_result_does_not_depend_on_the_threads(robot, case):
    """The poses of a wave and the polygon edges solved on 2 threads give, bit for
    bit, the single-thread result: same border, solutions, counts and polygons."""
    one, two = (cross_section(robot, request(0.02, conditions=PAPER_CASES[case], threads=t)) for t in (1, 2))
    _same_border(one, two)
    np.testing.assert_array_equal(one.solutions, two.solutions)
    _same_polygons(one, two)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one core: numba's pool has one thread")
def test_parallel_sections_from_several_python_threads_at_once(robot):
    """The node and the atlas start sections from several Python threads: the
    parallel kernels run concurrently (a thread-safe layer, never workqueue,
    which would abort the process) and each result equals the serial one."""
    from concurrent.futures import ThreadPoolExecutor

    requests = [request(0.03, conditions=PAPER_CASES[case]) for case in (1, 3, 1, 3)]
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda r: cross_section(robot, r), requests))
    assert numba.threading_layer() in ("omp", "tbb")
    for req, result in zip(requests, results):
        serial = cross_section(robot, replace(req, threads=1))
        _same_border(result, serial)
        _same_polygons(result, serial)


@pytest.mark.parametrize("threads", [0, 3 * 1024, 1.5, True, "2"])
def test_a_bad_thread_count_is_refused_by_name(robot, threads):
    with pytest.raises(SectionError, match="threads: got"):
        cross_section(robot, request(0.1, threads=threads))


def test_custom_conditions_are_evaluated_between_the_halves_of_a_wave(robot):
    from test.support.reference_border import reference_cross_section

    def in_disc(robot, limits, solutions):
        return np.hypot(*(solutions.positions[:, :2] - np.array([2.0, 8.0])).T) < 0.3

    req = request(0.02, conditions=("ground", Condition("disc", "synthetic hole (test)", in_disc)),
                  polygon_tolerance=None)
    _same_border(cross_section(robot, req), reference_cross_section(robot, req))


def test_memory_follows_the_border_not_the_area(robot):
    """Cells stored grow like 1/alpha (the border's length), not 1/alpha^2."""
    stored = {a: cross_section(robot, request(a, polygon_tolerance=None)).stats["cells_stored"]
              for a in (0.04, 0.02, 0.01)}
    assert 1.6 < stored[0.02] / stored[0.04] < 2.4 and 1.6 < stored[0.01] / stored[0.02] < 2.4


def _rest_over_chord_and_fx(robot, section, mask):
    """Per pose of ``mask``: the largest L0 / |A_i B_i| and the smallest fx / (m g)
    of its solution, from the definition (not the kernels' margin)."""
    positions = np.c_[section.x[mask], section.y[mask], np.full(mask.sum(), section.altitude)]
    lever = robot.attachments  # identity orientation
    chord = np.linalg.norm(positions[:, None, :] + lever[None] - robot.winches[None], axis=-1)
    y = section.solutions[mask]
    return (y[..., 2] / chord).max(axis=1), (y[..., 0] / robot.platform_weight).min(axis=1)


def test_the_escape_bound_ends_case_1_branches(robot):
    """Case 1 (no optional condition): every in pose of the border is within the
    escape bound, and the bound is what ends the branch there (rest lengths of
    the border reach it, instead of the tens of kilometres they reached before
    it); case 3 never comes near it."""
    case_1 = cross_section(robot, request(0.02, conditions=()))
    ratio, fx = _rest_over_chord_and_fx(robot, case_1, case_1.inside)
    assert ratio.max() <= robot.escape_rest_ratio and fx.min() >= robot.escape_fx_fraction
    assert ratio.max() > 0.95 * robot.escape_rest_ratio
    assert case_1.stats["border_poses"] > 0 and case_1.polygons.area > 0
    case_3 = cross_section(robot, request(0.02, conditions=("tension", "ground")))
    ratio_3, _ = _rest_over_chord_and_fx(robot, case_3, case_3.inside)
    assert ratio_3.max() < 0.2 * robot.escape_rest_ratio


@pytest.mark.parametrize("ratio", [30.0, math.inf])
def test_the_escape_bound_is_the_robots(robot, ratio):
    """Loosened (30 chords) or switched off, the bound moves the border of case 1
    out: its in poses then carry solutions beyond 10 chords (up to 30, or
    kilometres), each an IK solution of the 18 equations (re-evaluated here);
    within the bound the section is case 1's exactly, poses and labels alike."""
    loose = robot.with_escape_bound(ratio)
    section = cross_section(loose, request(0.05, conditions=()))
    ratio_in, fx = _rest_over_chord_and_fx(robot, section, section.inside)
    assert ratio_in.max() > 10.0 and (ratio_in.max() <= ratio if math.isfinite(ratio) else ratio_in.max() > 1000)
    k = int(np.argmax(ratio_in))
    position = np.array([[section.x[section.inside][k], section.y[section.inside][k], Z]])
    closure, equilibrium = ik.residual(loose, ik.pose_geometry(loose, position), section.solutions[section.inside][k:k + 1])
    assert ik.scaled_residual(loose, closure, equilibrium)[0] < 1e-8
    assert section.to_dict()["escape_bound"] == {"rest_length_ratio": None if math.isinf(ratio) else ratio,
                                                 "fx_fraction": None if math.isinf(ratio) else 1e-6}
    bounded = cross_section(robot.with_escape_bound(10.0), request(0.05, conditions=()))
    default = cross_section(robot, request(0.05, conditions=()))
    assert bounded.to_dict()["points"] == default.to_dict()["points"]
    assert section.polygons.area > (1.2 if math.isfinite(ratio) else 2.0) * default.polygons.area  # 17.6, 28.7 m2


def test_a_start_pose_whose_solution_has_escaped_is_refused(robot):
    with pytest.raises(SectionError, match="start: the solution at .* has escaped"):
        cross_section(robot, SectionRequest(altitude=Z, alpha=0.05, start=(-0.5, 7.0), conditions=()))

