"""Bounds of the interference margin over certified cells (certify/clearance.py).

Checked against independent evidence at poses sampled in each cell (corners
and random ones), each solved apart by MINPACK on the numpy residual
(test.support.members), with the cables' curves from the numpy closure
(interference.cable_curves):

- every sampled curve point lies in its piece's enclosure, and the enclosure
  is not much larger than the sampled points' extent;
- a pair's bounds hold the distance of a dense search (10^5 points per curve,
  scipy's KD-tree), an obstacle's bounds the signed distance of a dense search
  refined by scipy's Brent (test.support.solids), the body's bounds the
  departure written here on its own;
- a section's cells with the mast: poses drawn in its in cells are clear of
  the mast by the dense search, poses drawn in its cells out by interference
  are not.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.spatial import cKDTree

from cdpr_workspace import solve_ik
from cdpr_workspace.certify.bounds import IN, OUT, classify
from cdpr_workspace.certify.cells import certify_section_cells
from cdpr_workspace.certify.clearance import CellCables, departure_bounds, obstacle_bounds, pair_bounds
from cdpr_workspace.certify.krawczyk import certify_cell
from cdpr_workspace.model.conditions import MARGIN_CODES, Limits, limits_vector
from cdpr_workspace.model.interference import cable_curves
from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.members import cell_member
from test.support.robots import cogiro_with, robot_dict
from test.support.solids import dense_distance

MAST = {"name": "mast", "cylinder": {"center": [190.0, 800.0], "radius": 25.0, "z": [0.0, 260.0]}}  # cm


def _mast_robot():
    data = yaml.safe_load(share_file("config", "marionet_crane.yaml").read_text())
    return robot_from_dict(dict(data, obstacles=[MAST]), "marionet_crane_with_mast.yaml")


def _crossed():
    """MARIONET-CRANE with a 10 cm clearance and the platform points of cables
    1 and 2 exchanged, so that the two cross above the platform (as in
    test_interference.py)."""
    data = robot_dict(clearance=0.1)
    a = data["attachments"]
    a[0], a[1] = a[1], a[0]
    return robot_from_dict(data)


def _cell(robot, centre, z, half_width):
    """A certified cell about (centre, z), its cables' enclosures and 10 poses
    of it (4 corners, 6 random) with their solutions solved apart."""
    p0 = np.array([*centre, z])
    (first, *_) = solve_ik(robot, p0)
    cert = certify_cell(robot, p0, np.eye(3), first.unknowns, half_width)
    assert cert.certified
    z_b = z + robot.attachments[:, 2] - robot.winches[:, 2]
    rng = np.random.default_rng(17)
    offsets = np.r_[half_width * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]),
                    rng.uniform(-half_width, half_width, (6, 2))]
    poses = [np.r_[p0[:2] + xi, z] for xi in offsets]
    solved = [(p, cable_curves(robot, p, np.eye(3), cell_member(robot, cert, p))) for p in poses]
    return cert, CellCables(robot, cert, np.eye(3), z_b), solved


def _pieces(cables, i, level, k, solved, count=30):
    """The enclosure of cable i's piece and the sampled poses' points on it."""
    lo, hi = cables.piece(i, level, k).box
    sigma = np.linspace(k / 2 ** level, (k + 1) / 2 ** level, count)
    points = np.concatenate([curves[i].points(sigma * curves[i].rest_length) for _, curves in solved])
    return lo, hi, points


@pytest.mark.parametrize("which", ["marionet", "cogiro"])
def test_the_pieces_enclosures_hold_the_sampled_curves(which):
    """Every point of every cable at every sampled pose lies in its piece's
    enclosure (whole cables, eighths, 1/128ths), for six cables and for
    CoGiRo-size-8's member on the cell's slice.  A 1/128 piece's enclosure
    exceeds the points' extent by less than 4 cell widths: the forces' spread
    over the cell (0.5 to 2.6 % in fx for case 3), enclosed in a box, would
    move a cable's middle by centimetres."""
    robot, centre, z = ((load_robot(), (2.0, 7.0), 2.0) if which == "marionet"
                        else (cogiro_with(), (7.5, 5.5), 2.5))
    hw = 0.00625
    _, cables, solved = _cell(robot, centre, z, hw)
    for i in range(robot.n_cables):
        for level, k in [(0, 0), (3, 0), (3, 3), (3, 7), (7, 0), (7, 64), (7, 127)]:
            lo, hi, points = _pieces(cables, i, level, k, solved)
            assert np.all(points >= lo) and np.all(points <= hi), (i, level, k)
            if level == 7:
                excess = (hi - lo) - (points.max(axis=0) - points.min(axis=0))
                assert np.all(excess < 4 * 2 * hw), (i, k, excess)


def _dense_pair(a, b, bound, k=100_000):
    """The smallest distance of 10^5 points on each curve (inf beyond ``bound``
    [m]: a KD-tree is slow to answer far queries)."""
    s, t = np.linspace(0.0, a.rest_length, k), np.linspace(0.0, b.rest_length, k)
    d, _ = cKDTree(b.points(t)).query(a.points(s), distance_upper_bound=bound)
    return float(d.min())


def test_a_crossing_pairs_bounds_hold_its_distance_and_certify_it_out():
    """The crossed robot at (3, 8, 2) m, where cables 1 and 2 cross (the dense
    distance is under 1 mm): the bounds hold the dense distance at every
    sampled pose, the upper one is under the clearance, and the cell is
    certified out by interference."""
    robot = _crossed()
    cert, cables, solved = _cell(robot, (3.0, 8.0), 2.0, 0.005)
    (_, need), = [(p, c) for p, c in zip(*robot.interference_pairs) if tuple(p) == (0, 1)]
    low, high = pair_bounds(cables, 0, 1, need)
    dense = [_dense_pair(curves[0], curves[1], 1.0) for _, curves in solved]
    assert low <= min(dense) and max(dense) <= high < need, (low, dense, high)
    codes = (MARGIN_CODES["tension"], MARGIN_CODES["ground"], MARGIN_CODES["interference"])
    limits = limits_vector(robot, Limits())
    z_b = 2.0 + robot.attachments[:, 2] - robot.winches[:, 2]
    assert classify(robot, codes, False, limits, cert, z_b, np.eye(3)) == (OUT, "interference")


def test_a_near_pairs_bounds_are_tight_and_a_far_one_is_clear_at_once():
    """The robot as built at (3, 8, 2) m: cables 1 and 2 are 0.2 m apart at the
    platform.  Refined as if their clearance were 0.3 m, the bounds hold the
    dense distance at every sampled pose and are within 3 cm of each other;
    with their true clearance (10.4 cm) the pair is shown clear (no upper bound
    needed) and the cell is certified in."""
    robot = robot_from_dict(robot_dict(clearance=0.1))
    cert, cables, solved = _cell(robot, (3.0, 8.0), 2.0, 0.0025)
    dense = [_dense_pair(curves[0], curves[1], 1.0) for _, curves in solved]
    low, high = pair_bounds(cables, 0, 1, 0.3)
    assert low <= min(dense) and max(dense) <= high and high - low < 0.03, (low, dense, high)
    (_, need), = [(p, c) for p, c in zip(*robot.interference_pairs) if tuple(p) == (0, 1)]
    low, high = pair_bounds(cables, 0, 1, need)
    assert need < low <= min(dense) and high == np.inf
    codes = (MARGIN_CODES["tension"], MARGIN_CODES["ground"], MARGIN_CODES["interference"])
    limits = limits_vector(robot, Limits())
    z_b = 2.0 + robot.attachments[:, 2] - robot.winches[:, 2]
    assert classify(robot, codes, False, limits, cert, z_b, np.eye(3)) == (IN, "")


@pytest.mark.parametrize("centre, cable", [((1.0, 9.5), 1), ((1.5, 9.0), 1)])
def test_an_obstacles_bounds_hold_the_dense_signed_distance(centre, cable):
    """A cable passing 8 cm from the mast, and one through it (signed distance
    -4 cm): the bounds, refined where the pieces are within 20 cm of the mast,
    hold the dense signed distance at every sampled pose, within 2 cm of each
    other."""
    robot = _mast_robot()
    (mast,) = robot.obstacles
    _, cables, solved = _cell(robot, centre, 2.0, 0.005)
    low, high = obstacle_bounds(cables, cable, mast.shape, mast.numbers, 0.2)
    dense = [dense_distance(curves[cable], mast) for _, curves in solved]
    assert low <= min(dense) and max(dense) <= high, (low, dense, high)
    assert high - low < 0.02


def _departure(robot, curve, i):
    """Cable i's departure from the body, written apart: the body's size times
    the largest n . d over the faces through its attachment point, d its unit
    direction towards the winch there (platform not turned)."""
    _, tangents = curve.at([curve.rest_length])
    d = -tangents[0] / np.linalg.norm(tangents[0])
    planes = robot.body.planes
    faces = [f for f in range(len(planes)) if abs(planes[f, :3] @ robot.attachments[i] - planes[f, 3]) < 1e-9]
    return robot.body.size * max(planes[f, :3] @ d for f in faces)


def test_the_bodys_departure_bounds_hold_it_near_the_frame():
    """CoGiRo-size-8 near the side x = 0, where its crossed cables come close to
    its body: every cable's departure at every sampled pose (from the curve's
    tangent at the platform, not the forces' formula) lies within its bounds,
    which are within 2 cm of each other."""
    robot = cogiro_with()
    _, cables, solved = _cell(robot, (0.6, 5.0), 2.5, 0.005)
    for i in range(robot.n_cables):
        low, high = departure_bounds(cables, i, np.eye(3))
        values = [_departure(robot, curves[i], i) for _, curves in solved]
        assert low <= min(values) and max(values) <= high, (i, low, values, high)
        assert high - low < 0.02


@pytest.fixture(scope="module")
def mast_cells():
    """Case 3 with the mast, tension, ground and interference, 10 cm grid,
    cells down to 5 cm, on two processes (about 10 s)."""
    robot = _mast_robot()
    request = SectionRequest(altitude=2.0, alpha=0.1, start=robot.start_xy,
                             conditions=("tension", "ground", "interference"))
    section = cross_section(robot, request)
    return robot, section, certify_section_cells(robot, section, depth=1, workers=2)


def test_poses_in_the_mast_sections_cells_keep_their_clearance(mast_cells):
    """30 poses drawn in certified in cells keep every cable clear of the mast
    (dense search), and 20 drawn in cells certified out by interference have
    a cable within its radius plus clearance of it."""
    robot, _, cells = mast_cells
    (mast,) = robot.obstacles
    need = robot.diameters / 2.0 + robot.clearance
    inside = [leaf for leaf in cells.leaves if leaf.status == IN]
    out = [leaf for leaf in cells.leaves if leaf.status == OUT and leaf.why == "interference"]
    assert len(inside) >= 30 and len(out) >= 20
    rng = np.random.default_rng(3)
    for leaves, count, clear in ((inside, 30, True), (out, 20, False)):
        for k in rng.choice(len(leaves), count, replace=False):
            leaf = leaves[k]
            p = np.r_[leaf.x, leaf.y, 2.0] + np.r_[rng.uniform(-leaf.half_width, leaf.half_width, 2), 0.0]
            curves = cable_curves(robot, p, np.eye(3), cell_member(robot, leaf.certificate, p))
            margins = [need[i] - dense_distance(c, mast, k=20_000) for i, c in enumerate(curves)]
            assert (max(margins) < 0) == clear, (leaf, margins)
