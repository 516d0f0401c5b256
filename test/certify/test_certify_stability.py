"""The stability margin bounded at certified poses (certify/stiffness.py) against
independent evidence: the margin of -dW/dX by central differences of the
wrench, each cable's forces re-solved from its closure at its rest length
(test.support.stiffness, not the stiffness formula), and the smallest
eigenvalue of sampled members of a ball matrix by LAPACK."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_workspace import load_robot, solve_ik
from cdpr_workspace.certify.poses import add_to_json, certify, certify_section
from cdpr_workspace.certify.stiffness import smallest_eigenvalue_bounds, stability_bounds
from cdpr_workspace.model.stability import scaled_stiffness
from cdpr_workspace.section.border import SectionRequest, cross_section

from test.support.robots import cogiro_with
from test.support.stiffness import stiffness_by_differences, tripod


def _margin(robot, k):
    ks = scaled_stiffness(robot, k)
    return -np.linalg.eigvalsh(0.5 * (ks + ks.T))[0] / (robot.platform_weight / robot.platform_size)


@pytest.mark.parametrize("which, position, stable, width", [
    ("marionet", (2.0, 7.0, 2.0), True, 1e-3), ("marionet", (1.5, 9.0, 2.0), True, 1e-3),
    ("cogiro", (7.5, 5.5, 2.5), True, 1e-3), ("cogiro", (6.55, 0.05, 5.0), False, 0.1)])
def test_the_bounds_hold_the_finite_difference_margin_and_decide_its_sign(which, position, stable, width):
    """At certified solutions of MARIONET-CRANE and CoGiRo-size-8 (one of them
    an unstable equilibrium near CoGiRo's top pulleys): the margin of K by
    central differences lies within the bounds (widened by the differences'
    own error, 1e-6 of K's largest entry over m g / l), the bounds are narrower
    than ``width`` (1e-3; 0.1 at the unstable pose, whose certificate's radius
    is 3e-10 instead of 1e-12), and they certify the sign the differences give."""
    robot = load_robot() if which == "marionet" else cogiro_with()
    (solution, *_) = solve_ik(robot, position)
    y = solution.unknowns
    cert = certify(robot, position, np.eye(3), y)
    assert cert.certified
    low, high = stability_bounds(robot, position, np.eye(3), y, cert)
    k = stiffness_by_differences(robot, np.asarray(position, dtype=float), np.eye(3), y)
    slack = 1e-6 * np.abs(scaled_stiffness(robot, k)).max() / (robot.platform_weight / robot.platform_size)
    margin = _margin(robot, k)
    assert low - slack <= margin <= high + slack, (low, margin, high, slack)
    assert high - low < width and (high < 0.0 if stable else low > 0.0)


def test_the_eigenvalue_bounds_hold_every_sampled_member_of_a_ball_matrix():
    """20 symmetric ball matrices (entries 1e-3 to 1e5, radii 1e-9 to 1e-5 of
    them): the smallest eigenvalue of 30 members drawn in each (numpy's
    eigvalsh) lies within the bounds; a matrix with an entry of no finite
    enclosure bounds nothing."""
    from flint import arb, arb_mat

    rng = np.random.default_rng(11)
    for _ in range(20):
        q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
        mid = q @ np.diag(10.0 ** rng.uniform(-3, 5, 6) * rng.choice([-1, 1], 6)) @ q.T
        mid = 0.5 * (mid + mid.T)
        rad = np.abs(mid) * 10.0 ** rng.uniform(-9, -5)
        rad = 0.5 * (rad + rad.T)
        a = arb_mat([[arb(float(mid[r, c]), float(rad[r, c])) for c in range(6)] for r in range(6)])
        low, high = smallest_eigenvalue_bounds(a)
        assert np.isfinite(low) and low <= high
        for _ in range(30):
            e = rng.uniform(-1, 1, (6, 6)) * rad
            member = mid + 0.5 * (e + e.T)
            assert low <= np.linalg.eigvalsh(member)[0] <= high
    entries = [[arb(1.0 if r == c else 0.0) for c in range(6)] for r in range(6)]
    entries[2][2] = arb(1.0) / arb(0, 1e-3)  # a division by a ball holding 0: no finite enclosure
    assert smallest_eigenvalue_bounds(arb_mat(entries)) == (-np.inf, np.inf)


def test_a_sections_certificates_say_which_in_poses_are_stable():
    """CoGiRo-size-8 at z = 5 m with stability, 0.5 m grid: every certified in
    border pose carries its margin's bounds, most are certified stable, the
    summary counts them, and each decided sign is that of the pose's margin by
    central differences; without stability the certificates carry none."""
    robot = cogiro_with()
    request = SectionRequest(altitude=5.0, alpha=0.5, start=(7.5, 5.5), conditions=("tension", "ground", "stability"))
    section = cross_section(robot, request)
    certificates = certify_section(robot, section, vertices=False)
    certified = [(k, c) for k, c in enumerate(certificates.poses) if c is not None and c.certified]
    assert len(certified) > 20 and all(c.stability is not None for _, c in certified)
    assert certificates.summary.in_poses_certified_stable == sum(c.stable is True for _, c in certified)
    assert certificates.summary.in_poses_certified_stable >= 0.8 * len(certified)
    for k, c in certified[::4]:
        if c.stable is None:
            continue
        position = np.array([section.x[k], section.y[k], 5.0])
        margin = _margin(robot, stiffness_by_differences(robot, position, np.eye(3), section.solutions[k]))
        assert (margin < 0) == c.stable, (position, c.stability, margin)
    data = add_to_json({"points": [{} for _ in section.x]}, certificates)
    point = data["points"][certified[0][0]]["certificate"]
    assert "stability_margin" in point and point["stable"] in (True, False, None)
    plain = cross_section(robot, SectionRequest(altitude=5.0, alpha=0.5, start=(7.5, 5.5), conditions=("tension",)))
    assert all(c is None or c.stability is None for c in certify_section(robot, plain, vertices=False).poses)
    assert certify_section(robot, plain, vertices=False).summary.in_poses_certified_stable is None


@pytest.mark.parametrize("attachment_z, stable", [(0.8, True), (-0.8, False)])
def test_a_cranes_bounds_hold_its_free_angles_and_decide_the_tripods_stability(attachment_z, stable):
    """The tripod crane of test_stability.py (3 cables; its orientation free):
    with its attachment points above G its equilibrium under the centre is
    certified stable, below G certified unstable (as the release there shows),
    and the bounds, with the free angles as balls of the certificate's radius,
    hold the margin of K by central differences at the solved orientation."""
    from cdpr_workspace.kinematics.crane import solve_ik as solve_crane_ik
    from cdpr_workspace.model.pose import rpy_to_matrix

    robot = tripod(attachment_z)
    position = np.array([0.0, 0.0, 5.0])
    (solution,) = solve_crane_ik(robot, position, (0.0, 0.0, 0.0))
    y = np.r_[solution.unknowns, np.asarray(solution.rpy, dtype=float)[None]]
    cert = certify(robot, position, np.eye(3), y)
    assert cert.certified
    low, high = stability_bounds(robot, position, None, y, cert)
    rotation = rpy_to_matrix(solution.rpy)
    k = stiffness_by_differences(robot, position, rotation, solution.unknowns)
    slack = 1e-6 * np.abs(scaled_stiffness(robot, k)).max() / (robot.platform_weight / robot.platform_size)
    assert low - slack <= _margin(robot, k) <= high + slack, (low, _margin(robot, k), high)
    assert high - low < 0.1 and (high < 0.0 if stable else low > 0.0)  # measured: 0.018 and 0.056
