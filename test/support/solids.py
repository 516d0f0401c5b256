"""Signed distances to the robot file's obstacles, written for tests on their
own (numpy and scipy, not the kernels' formulas)."""

from __future__ import annotations

import numpy as np


def solid_distance(points: np.ndarray, obstacle) -> np.ndarray:
    """Signed distance of (k, 3) points to the solid: outside, the distance to
    its nearest point; inside, minus the distance to its nearest face."""
    n = np.asarray(obstacle.numbers)
    if obstacle.shape == "box":
        low, high = n[:3], n[3:]
        nearest = np.clip(points, low, high)
        outside = np.linalg.norm(points - nearest, axis=1)
        depth = np.minimum(points - low, high - points).min(axis=1)
        return np.where(outside > 0.0, outside, -depth)
    radial = np.hypot(points[:, 0] - n[0], points[:, 1] - n[1])
    out_r = np.maximum(radial - n[2], 0.0)
    out_z = np.maximum(np.maximum(n[3] - points[:, 2], points[:, 2] - n[4]), 0.0)
    outside = np.hypot(out_r, out_z)
    depth = np.minimum(n[2] - radial, np.minimum(points[:, 2] - n[3], n[4] - points[:, 2]))
    return np.where(outside > 0.0, outside, -depth)


def dense_distance(curve, obstacle, k=100_000):
    """Smallest signed distance of the curve to the solid: over k points, then
    refined between the best one's neighbours by scipy's bounded Brent (the
    distance inside a solid has kinks, where sampling alone is off by up to
    half its spacing)."""
    from scipy.optimize import minimize_scalar

    arc = np.linspace(0.0, curve.rest_length, k)
    dense = solid_distance(curve.points(arc), obstacle)
    j = int(np.argmin(dense))
    refined = minimize_scalar(lambda s: solid_distance(curve.points([s]), obstacle)[0], method="bounded",
                              bounds=(arc[max(j - 1, 0)], arc[min(j + 1, k - 1)]), options={"xatol": 1e-12})
    return min(float(dense[j]), float(refined.fun))
