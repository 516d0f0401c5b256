"""Irvine cable model against independent evidence: finite differences, numerical
integration of the profile, dense sampling, and the closed-form limits."""

import numpy as np
import pytest
from scipy.integrate import quad

from cdpr_workspace.model import cable

W = 0.079 * 9.81  # N/m, reference cable
EA = 1e11 * np.pi * 0.002**2  # N

# (fx, fz, L0): taut and hanging, slack and hanging, steep, one that sags below both ends.
CASES = [(300.0, -200.0, 10.0), (5.0, 3.0, 20.0), (1000.0, -5000.0, 12.0), (2.0, 50.0, 100.0)]


@pytest.mark.parametrize("fx,fz,l0", CASES)
def test_derivatives_match_central_differences(fx, fz, l0):
    c = cable.closure(fx, fz, l0, W, EA)
    y = np.array([fx, fz, l0])
    for k in range(3):
        h = 1e-6 * max(1.0, abs(y[k]))
        up, down = y.copy(), y.copy()
        up[k] += h
        down[k] -= h
        cu, cd = cable.closure(*up, W, EA), cable.closure(*down, W, EA)
        assert c.dx[k] == pytest.approx((cu.x - cd.x) / (2 * h), rel=1e-6, abs=1e-12)
        assert c.dz[k] == pytest.approx((cu.z - cd.z) / (2 * h), rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("fx,fz,l0", CASES)
def test_closure_matches_integrated_profile(fx, fz, l0):
    # dx/ds = fx (1/EA + 1/T(s)), dz/ds = V(s) (1/EA + 1/T(s)): integrate from A to B.
    def v(s):
        return fz + W * (s - l0)

    def t(s):
        return np.hypot(fx, v(s))

    x, _ = quad(lambda s: fx * (1 / EA + 1 / t(s)), 0.0, l0, epsabs=1e-13, epsrel=1e-13)
    z, _ = quad(lambda s: v(s) * (1 / EA + 1 / t(s)), 0.0, l0, epsabs=1e-13, epsrel=1e-13)
    c = cable.closure(fx, fz, l0, W, EA)
    assert c.x == pytest.approx(x, rel=1e-10, abs=1e-11)
    assert c.z == pytest.approx(z, rel=1e-10, abs=1e-11)


@pytest.mark.parametrize("fx,fz,l0", CASES)
def test_lowest_point_matches_dense_sampling(fx, fz, l0):
    s = np.linspace(0.0, l0, 200_001)
    _, z = cable.profile(fx, fz, l0, W, EA, s)
    lowest = cable.lowest_point(fx, fz, l0, W, EA)
    # The sampled minimum is above the true one by at most the slope x step^2.
    assert lowest <= z.min() + 1e-12
    assert lowest == pytest.approx(z.min(), abs=1e-7)


def test_cable_sagging_below_both_ends_has_interior_minimum():
    fx, fz, l0 = CASES[3]
    assert 0 <= fz <= W * l0
    c = cable.closure(fx, fz, l0, W, EA)
    assert cable.lowest_point(fx, fz, l0, W, EA) < min(0.0, c.z) - 1.0


@pytest.mark.parametrize("fx,fz,l0", [(300.0, -200.0, 10.0), (50.0, 80.0, 7.0), (1e4, -1.0, 30.0)])
def test_weightless_cable_is_a_straight_elastic_cable(fx, fz, l0):
    tension = np.hypot(fx, fz)
    stretched = l0 * (1 + tension / EA)
    # The sag changes B's position to first order in w L0 / T: with w = 1e-12 N/m
    # that is below 1e-13 relative, so anything larger is a numerical error.
    c = cable.closure(fx, fz, l0, 1e-12, EA)
    assert c.x == pytest.approx(stretched * fx / tension, rel=1e-11)
    assert c.z == pytest.approx(stretched * fz / tension, rel=1e-11)
    assert cable.tension_at_winch(fx, fz, l0, 1e-12) == pytest.approx(tension, rel=1e-12)


def test_departure_from_straight_cable_is_first_order_in_weight():
    fx, fz, l0 = 300.0, -200.0, 10.0
    tension = np.hypot(fx, fz)
    straight = l0 * (1 + tension / EA) * fx / tension
    errors = [cable.closure(fx, fz, l0, w, EA).x - straight for w in (1e-4, 1e-5, 1e-6)]
    assert errors[0] / errors[1] == pytest.approx(10.0, rel=1e-3)
    assert errors[1] / errors[2] == pytest.approx(10.0, rel=1e-3)


@pytest.mark.parametrize("fx,fz,l0", CASES)
def test_very_stiff_cable_is_the_inextensible_catenary(fx, fz, l0):
    # Textbook inextensible catenary, evaluated directly (cancellation is harmless here).
    va = fz - W * l0
    x = fx / W * (np.arcsinh(fz / fx) - np.arcsinh(va / fx))
    z = (np.hypot(fx, fz) - np.hypot(fx, va)) / W
    c = cable.closure(fx, fz, l0, W, 1e20)
    assert c.x == pytest.approx(x, rel=1e-9)
    assert c.z == pytest.approx(z, rel=1e-9)


def test_tensions_at_both_ends_and_their_maximum():
    fx, fz, l0 = 5.0, 3.0, 20.0
    assert cable.tension_at_platform(fx, fz) == pytest.approx(np.hypot(5, 3))
    assert cable.tension_at_winch(fx, fz, l0, W) == pytest.approx(np.hypot(5, 3 - W * 20))
    # fz <= w L0 / 2: the largest tension is at the winch.
    assert cable.max_tension(fx, fz, l0, W) == cable.tension_at_winch(fx, fz, l0, W)


def test_vectorised_over_poses_and_cables():
    fx = np.array([[300.0, 5.0], [1000.0, 2.0]])
    fz = np.array([[-200.0, 3.0], [-5000.0, 50.0]])
    l0 = np.array([[10.0, 20.0], [12.0, 100.0]])
    c = cable.closure(fx, fz, l0, W, EA)
    assert c.x.shape == (2, 2) and c.dx.shape == (2, 2, 3)
    for i in range(2):
        for j in range(2):
            one = cable.closure(fx[i, j], fz[i, j], l0[i, j], W, EA)
            assert c.x[i, j] == one.x and c.z[i, j] == one.z
