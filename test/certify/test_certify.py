"""Certified IK solutions (Kantorovich in ball arithmetic, cdpr_workspace/certify/poses.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import root

from cdpr_workspace.kinematics import ik
from cdpr_workspace import solve_ik
from cdpr_workspace.section.border import SectionRequest, cross_section
from cdpr_workspace.certify.formulas import CLOSURE_VARIANTS
from cdpr_workspace.certify.poses import certify

Z = 2.0


def test_the_ball_arithmetic_rounds_outward():
    """A known-hard enclosure: exp(pi sqrt(163)) = 262537412640768743.99999999999925...
    lies 7.5e-13 below an integer. At 53 bits the ball must contain the value
    computed at 300 bits, while plain double arithmetic misses it by thousands."""
    from flint import arb, ctx

    low = (arb.pi() * arb(163).sqrt()).exp()
    old = ctx.prec
    try:
        ctx.prec = 300
        exact = (arb.pi() * arb(163).sqrt()).exp()
        assert low.contains(exact) and not exact.contains(arb(262537412640768744))
    finally:
        ctx.prec = old
    double = math.exp(math.pi * math.sqrt(163))
    assert abs(double - 262537412640768744) > 100  # 480: what the ball guards against
    assert low.rad() > 0


def test_start_pose_is_certified_and_holds_the_reference_solution(robot):
    (first, *_) = solve_ik(robot, [3.0, 8.0, Z])
    y0 = np.c_[first.fx, first.fz, first.rest_length]
    c = certify(robot, [3.0, 8.0, Z], np.eye(3), y0)
    assert c.certified and c.h <= 0.5 and 0 < c.r0 < c.r1
    # An independent solve (MINPACK on ik.residual) from 1e-4 away converges
    # into the certified ball.
    geometry = ik.pose_geometry(robot, [[3.0, 8.0, Z]])
    scales = ik.Scales.of(robot)
    col = np.tile([scales.force, scales.force, scales.length], 6)

    def g(u):
        r_c, eq = ik.residual(robot, geometry, (u * col).reshape(1, 6, 3))
        return np.r_[r_c.ravel() / scales.length, eq[0, :3] / scales.force, eq[0, 3:] / scales.moment]

    u0 = y0.ravel() / col
    found = root(g, u0 * (1 + 1e-4), method="hybr", options={"xtol": 1e-14})
    assert np.max(np.abs(g(found.x))) < 1e-12
    assert np.max(np.abs(found.x - u0)) <= c.r0


def test_a_pose_at_a_fold_is_not_certified(robot):
    """The vertices of case 3's singular run sit at a fold: h > 1/2 there, never a
    false certificate; the in poses well inside are certified."""
    s = cross_section(robot, SectionRequest(altitude=Z, alpha=0.02, start=(3.0, 8.0),
                                            conditions=("tension", "ground")))
    (chain,) = s.polygons.chains
    singular = [k for k, label in enumerate(chain.labels) if label == "singular"]
    assert singular
    for k in singular:
        c = certify(robot, [*chain.vertices[k], Z], np.eye(3), s.polygons.vertex_solutions[k])
        assert not c.certified and c.h > 0.5
    inside = np.flatnonzero(s.inside & s.own_solution)[::10]
    certified = sum(certify(robot, [s.x[k], s.y[k], Z], np.eye(3), s.solutions[k]).certified for k in inside)
    assert certified >= 0.8 * len(inside)  # measured: 94 % of case 3's in border poses at 5 cm


def test_a_wrong_solution_is_not_certified(robot):
    (first, *_) = solve_ik(robot, [3.0, 8.0, Z])
    y0 = np.c_[first.fx, first.fz, first.rest_length]
    c = certify(robot, [3.0, 8.0, Z], np.eye(3), y0 * (1 + 1e-3))
    assert not c.certified and c.eta > 1e-4


def test_the_figure_marks_the_uncertified_in_poses(robot, tmp_path):
    from cdpr_workspace.certify.poses import certify_section
    from cdpr_workspace.report.plotting import plot_section

    from test.support.figures import legend_texts

    s = cross_section(robot, SectionRequest(altitude=Z, alpha=0.1, start=(3.0, 8.0), conditions=("ground",)))
    certificates = certify_section(robot, s, vertices=False)
    summary = certificates.summary.as_dict()
    captured = legend_texts(lambda: plot_section(s, robot, tmp_path / "c.png", certificates=certificates))
    assert f"in, certified ({summary['in_poses_certified']})" in captured
    uncertified = summary["in_poses"] - summary["in_poses_certified"]
    assert (f"in, not certified ({uncertified})" in captured) == (uncertified > 0)


def test_the_cached_closure_sources_are_sympys_derivation():
    """What `make setup` keeps (certify.CLOSURE_CACHE) is what sympy derives
    now; a request never waits for sympy (its 30-60 s were most of a first
    certification)."""
    import warnings

    from cdpr_workspace.certify.formulas import _derive_geometry, _derive_sources, closure_sources, geometry_sources

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a cache miss warns: it must not happen after make setup
        cached = closure_sources(False, False, False)
        geometry = geometry_sources()
    assert cached == _derive_sources(False, False, False)
    assert geometry == _derive_geometry()


#: (fx, fz, L0) per cable: taut (fz > w L0), sagging (0 < fz < w L0), hanging
#: below its winch (fz < 0), and a light, long, slack one.
CABLE_STATES = [(1000.0, 500.0, 10.0), (200.0, 3.0, 12.0), (300.0, -40.0, 8.0), (5.0, 1.0, 40.0)]


@pytest.mark.parametrize("third, same_sign, fast", CLOSURE_VARIANTS)
def test_the_certifications_closure_is_the_cable_models(robot, third, same_sign, fast):
    """The Irvine closure is written twice, on purpose: model/cable.py in its
    cancellation-free floating-point form (what every solver runs), and here in
    sympy, whose exact derivatives the certificates evaluate in ball arithmetic.
    They must be one formula: values and gradients agree to 1e-10 relative at
    taut, sagging, hanging and slack cables, and the Hessians equal a central
    difference of cable.py's gradient (the same-sign variant only where fz and
    fz - w L0 have one sign, the only place it is used)."""
    from flint import arb

    from cdpr_workspace.certify.formulas import closure_functions
    from cdpr_workspace.model.cable import closure_scalar

    _, values, gradients, hessians = closure_functions(third, same_sign, fast)[:4]
    w, ea = robot.cable_weight, robot.stiffness
    tested = 0
    for fx, fz, l0 in CABLE_STATES:
        if same_sign and not fz * (fz - w * l0) > 0:
            continue
        tested += 1
        balls = [arb(v) for v in (fx, fz, l0, w, ea)]
        x, z, x_fx, mixed, x_l, z_fz, z_l = closure_scalar(fx, fz, l0, w, ea)
        got = [float(v.mid()) for v in values(*balls)]
        assert got == pytest.approx([x, z], rel=1e-10, abs=1e-12)
        grad = [[float(v.mid()) for v in row] for row in gradients(*balls)]
        assert grad[0] == pytest.approx([x_fx, mixed, x_l], rel=1e-9, abs=1e-14)
        assert grad[1] == pytest.approx([mixed, z_fz, z_l], rel=1e-9, abs=1e-14)
        hess = [[[float(v.mid()) for v in line] for line in plane] for plane in hessians(*balls)]
        point = np.array([fx, fz, l0])
        for k in range(3):
            step = np.zeros(3)
            step[k] = 1e-5 * max(abs(point[k]), 1.0)
            up = closure_scalar(*(point + step), w, ea)
            down = closure_scalar(*(point - step), w, ea)
            for r, (a, b, c) in enumerate(((2, 3, 4), (3, 5, 6))):
                column = [(up[m] - down[m]) / (2 * step[k]) for m in (a, b, c)]
                scale = max(abs(v) for v in column) + 1e-12
                assert np.allclose([hess[r][j][k] for j in range(3)], column, rtol=1e-5, atol=1e-6 * scale)
    assert tested >= 2
