"""Where each condition binds on the built-in robots: a cross-section of each
robot file in config/ at its own altitude and start, with tension, ground,
stability and interference (docs/method.md, sections 12 and 13), CoGiRo-size-8
again near its top pulleys (z = 5 m, without interference), and MARIONET-CRANE
with a mast across its section (the robot-file obstacles of
docs/robot-files.md).  Writes docs/figures/conditions_<robot>.png and prints a
markdown table: per robot the area and the border length each condition
bounds.

Run: .venv/bin/python scripts/condition_figures.py [ALPHA]   (default 0.05 m;
about a minute on 2 cores)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cdpr_workspace.model.robot import load_robot, robot_from_dict, share_file  # noqa: E402
from cdpr_workspace.report.plotting import plot_section  # noqa: E402
from cdpr_workspace.section.border import SectionRequest, cross_section  # noqa: E402

ROBOTS = ("marionet_crane", "cogiro_8", "frame_8_fully_constrained", "marionet_crane_4", "marionet_crane_3")
CONDITIONS = ("tension", "ground", "stability", "interference")
#: The mast of test/section/test_obstacle_section.py, in the file's centimetres.
MAST = {"name": "mast", "cylinder": {"center": [190.0, 800.0], "radius": 25.0, "z": [0.0, 260.0]}}


def _robots():
    """(figure name, robot, altitude [m], conditions) of each case."""
    for name in ROBOTS:
        robot = load_robot(share_file("config", f"{name}.yaml"))
        yield name, robot, robot.section_altitude, CONDITIONS
    # Near its top pulleys (8 m up), CoGiRo-size-8's platform reaches poses
    # whose equilibrium is unstable: stability binds at z = 5 m, in corners
    # that the cables crossing the platform's body cut off first (so without
    # interference here).
    yield "cogiro_8_z5", load_robot(share_file("config", "cogiro_8.yaml")), 5.0, ("tension", "ground", "stability")
    with open(share_file("config", "marionet_crane.yaml")) as f:
        data = yaml.safe_load(f)
    yield ("marionet_crane_mast", robot_from_dict(dict(data, obstacles=[MAST], name="MARIONET-CRANE with a mast"),
                                                  "marionet_crane.yaml + a mast"), 2.0, CONDITIONS)


def main(alpha: float) -> None:
    print("| robot | z [m] | conditions | area [m²] | border per condition [m] | poses solved | time [s] | figure |")
    print("|---|---|---|---|---|---|---|---|")
    for name, robot, altitude, conditions in _robots():
        request = SectionRequest(altitude=altitude, alpha=alpha, start=robot.start_xy,
                                 rotation=_rotation(robot), conditions=conditions)
        t0 = time.perf_counter()
        section = cross_section(robot, request)
        seconds = time.perf_counter() - t0
        figure = ROOT / "docs" / "figures" / f"conditions_{name}.png"
        plot_section(section, robot, figure)
        borders = ", ".join(f"{label} {length:.2f}" for label, length in sorted(section.polygons.perimeter.items()))
        print(f"| {robot.name} | {altitude:g} | {', '.join(conditions)} | {section.polygons.area:.3f} | {borders} | "
              f"{section.stats['poses_solved']} | {seconds:.1f} | [png](figures/{figure.name}) |")


def _rotation(robot):
    from cdpr_workspace.model.pose import rpy_to_matrix

    return rpy_to_matrix(robot.section_rpy)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.05)
