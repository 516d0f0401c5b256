"""The 3D atlas on MARIONET-CRANE (tension + ground), serial and on Dask workers.

1. Constant orientation, z from 0.25 m to 8.9 m (the highest level with a
   workspace is 8.75-8.9 m), dz = 5 cm, alpha = 2 cm: seconds serial
   (--workers 0) and with an embedded LocalCluster of 2 processes, the speed-up.
2. The same levels for 5 yaws from -0.2 to 0.2 rad on 2 workers, with the
   total-orientation (intersection) and union volumes.
3. How time grows with 1/dz (alpha 4 cm) and with 1/alpha (dz 20 cm), serial.

Run: .venv/bin/python bench/bench_atlas.py [--quick] [--part1]   (--quick: part 1 at dz = 20 cm only;
--part1: part 1 at dz = 5 cm only)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from bench_ik import machine  # noqa: E402
from cdpr_workspace.atlas.levels import AtlasRequest, atlas, close_client, make_client  # noqa: E402
from cdpr_workspace.model.robot import load_robot  # noqa: E402

CONDITIONS = ("tension", "ground")
TOP = 8.9


def timed(robot, request, client=None):
    t0 = time.perf_counter()
    result = atlas(robot, request, client=client)
    return time.perf_counter() - t0, result


def main(quick: bool) -> None:
    print(f"machine: {machine()}")
    robot = load_robot()
    dz = 0.2 if quick else 0.05
    request = AtlasRequest(0.25, TOP, dz, alpha=0.02, conditions=CONDITIONS)
    client = make_client(2)
    try:
        timed(robot, AtlasRequest(2.0, 2.1, 0.1, alpha=0.05, conditions=CONDITIONS), client)  # workers warm
        serial_s, serial = timed(robot, request)
        parallel_s, parallel = timed(robot, request, client)
        same = all(a.polygon.equals_exact(b.polygon, 0.0) for ra, rb in zip(serial.levels, parallel.levels)
                   for a, b in zip(ra, rb))
        n = len(request.altitudes())
        print(f"constant orientation, {n} levels (dz {dz * 100:g} cm, alpha 2 cm), {serial.stats['sections']} "
              f"sections: serial {serial_s:.1f} s, 2 workers {parallel_s:.1f} s, speed-up "
              f"{serial_s / parallel_s:.2f}x; volume {serial.volume():.3f} m^3, z range {serial.z_range()}; "
              f"identical: {same}")
        if quick or "--part1" in sys.argv:
            return
        yaws = AtlasRequest(0.25, TOP, dz, alpha=0.02, conditions=CONDITIONS,
                            orientations=tuple((0.0, 0.0, float(y)) for y in np.linspace(-0.2, 0.2, 5)))
        yaw_s, result = timed(robot, yaws, client)
        total = result.summary()["total_orientation"]
        print(f"5 yaws (-0.2 ... 0.2 rad), {5 * n} levels on 2 workers: {yaw_s:.1f} s; volumes per yaw "
              f"{[round(result.volume(k), 2) for k in range(5)]} m^3, every yaw (intersection) "
              f"{total['intersection_volume']:.2f} m^3, some yaw (union) {total['union_volume']:.2f} m^3")
    finally:
        close_client(client)
    for dz in (0.4, 0.2, 0.1):
        s, r = timed(robot, AtlasRequest(0.25, TOP, dz, alpha=0.04, conditions=CONDITIONS))
        print(f"serial, alpha 4 cm, dz {dz * 100:g} cm: {len(r.altitudes)} levels, {s:.1f} s "
              f"({s / len(r.altitudes) * 1e3:.0f} ms a level)")
    for alpha in (0.08, 0.04, 0.02):
        s, r = timed(robot, AtlasRequest(0.25, TOP, 0.2, alpha=alpha, conditions=CONDITIONS))
        print(f"serial, dz 20 cm, alpha {alpha * 100:g} cm: {s:.1f} s, border poses "
              f"{sum(lv.border_poses for lv in r.levels[0])}")


if __name__ == "__main__":
    main("--quick" in sys.argv)
