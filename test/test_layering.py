"""The package's layers, read from its imports (every one, inside functions too).

The numerical core imports no ROS module (the ROS layer is an adapter over it),
the subpackages import downward only (compiled <- model <- kinematics <- section,
reach, certify <- atlas <- report <- the front ends), there is no import circle,
and no module imports another's private name.
"""

import subprocess
import sys

from test.support.imports import MODULES, ROOT, imports_of

#: Layer of each top-level part of the package: a module imports only parts of
#: a lower layer and its own part.  section, reach and certify are siblings:
#: none imports another.
LAYERS = {
    "errors": 0, "compiled": 1, "model": 2, "kinematics": 3, "section": 4, "reach": 4, "certify": 4, "atlas": 5,
    "report": 6, "warmup": 7, "ros": 8, "cli": 9, "": 10,
}
ROS_PACKAGES = ("rclpy", "sensor_msgs", "geometry_msgs", "cdpr_workspace_msgs", "visualization_msgs", "std_msgs",
                "builtin_interfaces", "diagnostic_msgs", "rosbag2_py")


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_the_parts_of_the_package_are_the_layers():
    assert {_part(m) for m in MODULES} == set(LAYERS), "a new part of the package needs its layer in LAYERS"


def test_imports_point_down_the_layers():
    wrong = []
    for module in MODULES:
        for target, _, line in imports_of(module):
            a, b = _part(module), _part(target)
            if a != b and not LAYERS[b] < LAYERS[a]:
                wrong.append(f"{module}:{line} imports {target} ({a or 'package'} is not above {b or 'package'})")
    assert not wrong, "\n".join(wrong)


def test_no_import_circle():
    graph = {m: {t for t, _, _ in imports_of(m) if t in MODULES and t != m} for m in MODULES}
    # Depth-first search with colours; a grey target is a circle.
    colour, circles = dict.fromkeys(graph, 0), []

    def visit(module, trail):
        colour[module] = 1
        for target in sorted(graph[module]):
            if colour[target] == 1:
                circles.append(" -> ".join(trail[trail.index(target):] + [target]))
            elif colour[target] == 0:
                visit(target, trail + [target])
        colour[module] = 2

    for module in sorted(graph):
        if colour[module] == 0:
            visit(module, [module])
    assert not circles, "\n".join(circles)


def test_no_private_name_crosses_modules():
    """A module's private names (and a package's private modules, such as the
    generated _aot) are used by that module (package) alone."""
    crossing = []
    for module in MODULES:
        for target, name, line in imports_of(module):
            leaf = target.rsplit(".", 1)[-1]
            own_package = target == module.rsplit(".", 1)[0]  # e.g. compiled.jit importing compiled._aot
            if name.startswith("_") and target != module and not own_package:
                crossing.append(f"{module}:{line} imports {target}.{name}")
            elif not name and leaf.startswith("_") and target.rsplit(".", 1)[0] != module.rsplit(".", 1)[0]:
                crossing.append(f"{module}:{line} imports the private module {target}")
    assert not crossing, "\n".join(crossing)


def test_core_modules_load_without_ros():
    core = sorted(m for m in MODULES if _part(m) not in ("ros", "") and not m.endswith("._aot_index"))
    code = (f"import importlib, sys; [importlib.import_module(m) for m in {core!r}]; "
            f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {ROS_PACKAGES!r} "
            "or m.startswith('cdpr_workspace.ros')); print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr


def test_no_ros_import_in_core_sources():
    for module, path in MODULES.items():
        if _part(module) == "ros":
            continue
        text = path.read_text()
        assert "import rclpy" not in text and "from rclpy" not in text, module
        # cli.py imports the ROS layer inside the serve, call and record commands only
        # (the test above checks that importing it loads no ROS module).
        ros = [t for t, _, _ in imports_of(module) if _part(t) == "ros"]
        assert not ros or module == "cdpr_workspace.cli", (module, ros)
