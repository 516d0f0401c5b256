"""Kernels: numba's dispatchers once loaded, the ahead-of-time module before.

The AOT module is built by `make setup` (scripts/build_aot.py); the tests that
need it are skipped where it was not built (a colcon install, say).
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cdpr_workspace.compiled import jit
from test.support.processes import fresh

ROOT = Path(__file__).resolve().parents[2]
built = pytest.mark.skipif(not any((ROOT / "cdpr_workspace" / "compiled").glob("_aot.*.so")), reason="no _aot module built")
POSES = (["--position", "3", "8", "2"], ["--position", "1", "5", "2"], ["--position", "0.5", "10", "1"],
         ["--position", "4", "6", "3", "--all"], ["--position", "2", "8", "2", "--rpy", "0.1", "0", "0.3"])


#: A command run in a fresh interpreter on each argument list, the answers'
#: timings left out (they differ between runs).
COMMAND_RUN = """
import contextlib, io, json, sys
from cdpr_workspace.cli import main
out = []
for argv in {runs!r}:
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        assert main([{command!r}, *argv]) == 0
    answer = json.loads(text.getvalue())
    for key in ("seconds", "propagation_seconds", "polygon_seconds"):
        answer.get("stats", {{}}).pop(key, None)
    out.append(answer)
print(json.dumps({{"numba": "numba" in sys.modules, "answers": out}}))
"""


@built
def test_the_ik_command_runs_without_numba_and_answers_as_numba_does():
    """The ik command on the AOT module never loads numba, and its answers
    (every float to the last digit) are those of numba's JIT, at poses the
    build trained on and at others, including a multi-start search."""
    aot = json.loads(fresh(COMMAND_RUN.format(command="ik", runs=POSES)))
    jitted = json.loads(fresh(COMMAND_RUN.format(command="ik", runs=POSES), CDPR_WORKSPACE_AOT="0"))
    assert aot["numba"] is False and jitted["numba"] is True
    assert aot["answers"] == jitted["answers"]
    # (1, 5, 2): a slack cable, the multi-start search, which finds no solution.
    assert [bool(a["solutions"]) for a in aot["answers"]] == [True, False, True, True, True]


#: The build trained on the first two (other alphas); the others turn the
#: platform, start elsewhere, add limits, bound the region, or hit the budget.
SECTIONS = (["--alpha", "0.1"],
            ["--alpha", "0.1", "--conditions", "tension,ground", "--max-tension", "3000", "--polygon-tolerance", "0"],
            ["--alpha", "0.08", "--rpy", "0.05", "0", "0.1", "--start", "2.5", "7.5", "--polygon-tolerance", "0.002"],
            ["--alpha", "0.1", "--conditions", "rest_length", "--min-rest-length", "2",
             "--region", "0", "5", "4", "12"],
            ["--alpha", "0.05", "--max-poses", "700"])


@built
def test_the_section_command_on_one_thread_runs_without_numba_and_answers_as_numba_does():
    """`section` (one thread, its default) on the AOT module: the propagation
    and the polygons without loading numba, and JSON answers equal, to every
    digit, to numba's JIT; with --threads 2, numba's pool, and the same answer."""
    aot = json.loads(fresh(COMMAND_RUN.format(command="section", runs=SECTIONS)))
    jitted = json.loads(fresh(COMMAND_RUN.format(command="section", runs=SECTIONS), CDPR_WORKSPACE_AOT="0"))
    assert aot["numba"] is False and jitted["numba"] is True
    assert aot["answers"] == jitted["answers"]
    reasons = [a["stats"]["truncated_reason"] for a in aot["answers"]]
    assert reasons[:3] == [""] * 3 and "bounding region" in reasons[3] and "budget" in reasons[4]
    assert aot["answers"][0]["stats"]["polygon_vertices"] > 0 and aot["answers"][2]["stats"]["border_poses"] > 100
    pooled = json.loads(fresh(COMMAND_RUN.format(command="section", runs=[SECTIONS[0] + ["--threads", "2"]])))
    assert pooled["numba"] is True and pooled["answers"] == aot["answers"][:1]


@built
def test_with_numba_num_threads_1_a_section_that_does_not_say_needs_no_numba():
    """NUMBA_NUM_THREADS=1 (the atlas's Dask workers): a section with no thread
    count runs on one thread from the AOT module without loading numba."""
    code = """
import sys
from cdpr_workspace import load_robot
from cdpr_workspace.compiled import threads
from cdpr_workspace.section.border import SectionRequest, cross_section
result = cross_section(load_robot(), SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0)))
print(threads.default_threads(), result.stats["border_poses"], "numba" in sys.modules)
"""
    one, border, loaded = fresh(code, NUMBA_NUM_THREADS="1").split()
    assert (one, loaded) == ("1", "False") and int(border) > 100


@built
def test_a_stale_aot_module_or_other_argument_types_go_to_numba():
    """Sources edited after the build (another hash), and arguments of a type no
    export takes (float32 arrays, which the compiled wrappers would not check):
    numba's dispatcher answers, with the same result."""
    code = """
import sys
import numpy as np
from cdpr_workspace.compiled import jit
from cdpr_workspace.kinematics import ik_kernel
y = np.array([[100.0 + i, -50.0 - i, 10.0 + i] for i in range(6)])
x_b, z_b = np.linspace(3.0, 8.0, 6), np.linspace(-10.0, -5.0, 6)
{setup}
value = ik_kernel.escape_margin({y}, x_b, z_b, 1000.0, 10.0, 1e-6)
print(repr(float(value)), "numba" in sys.modules)
"""
    reference, loaded = fresh(code.format(setup="", y="y"), CDPR_WORKSPACE_AOT="0").split()
    assert loaded == "True"
    stale = fresh(code.format(setup="jit.source_hash = lambda: 0", y="y")).split()
    assert stale == [reference, "True"]
    float32 = fresh(code.format(setup="", y="y.astype(np.float32)")).split()
    assert float32[1] == "True" and float(float32[0]) == pytest.approx(float(reference), rel=1e-6)
    from_aot = fresh(code.format(setup="", y="y")).split()
    assert from_aot == [reference, "False"]


def test_type_of_spells_numba_types():
    a = np.zeros((6, 3))
    assert jit.type_of(a) == ("float64", 2, "C", True)
    assert jit.type_of(a.T) == ("float64", 2, "F", True)
    assert jit.type_of(a[:, ::2]) == ("float64", 2, "A", True)
    a.flags.writeable = False
    assert jit.type_of(a) == ("float64", 2, "C", False)
    assert jit.type_of(np.zeros(3, dtype=bool)) == ("bool", 1, "C", True)
    assert [jit.type_of(v) for v in (1.0, 2, True, np.float64(1), np.int64(1), np.bool_(0))] == \
        ["float64", "int64", "bool", "float64", "int64", "bool"]
    assert jit.type_of(np.float32(1)) is None and jit.type_of(2**70) is None and jit.type_of("x") is None
    assert jit.type_of((1.0, np.zeros(2, dtype=np.int64), (3, True))) == \
        ("tuple", ("float64", ("int64", 1, "C", True), ("tuple", ("int64", "bool"))))
    assert jit.type_of(()) is None and jit.type_of((1.0, "x")) is None


def test_once_numba_is_loaded_no_module_holds_a_lazy_kernel():
    """materialize() replaced every kernel, in its module and in those that
    imported it (a numba kernel can only call numba dispatchers)."""
    import cdpr_workspace.section.border  # noqa: F401  (the propagation loads numba)
    import cdpr_workspace.kinematics.fk  # noqa: F401
    import cdpr_workspace.reach.path  # noqa: F401

    numba = jit.materialize()
    left = [f"{name}.{attr}" for name, module in list(sys.modules.items())
            if name.startswith("cdpr_workspace") and module is not None
            for attr, value in vars(module).items() if isinstance(value, jit.Kernel)]
    assert left == []
    from cdpr_workspace.kinematics import ik, ik_kernel, continuation_kernel as path_kernel

    assert isinstance(ik_kernel.newton_pose, numba.core.registry.CPUDispatcher)
    assert path_kernel.newton_pose is ik_kernel.newton_pose
    assert ik._kernel.newton_batch is ik_kernel.newton_batch
    assert all(k.dispatcher is not None for k in jit._kernels)


def test_threads_that_load_numba_at_once_all_get_numba_kernels():
    """Several threads calling the IK before numba is loaded: one materialises,
    the others wait for it, and every answer is numba's."""
    code = """
import json, sys
from concurrent.futures import ThreadPoolExecutor
from cdpr_workspace import load_robot, solve_ik
robot = load_robot()
poses = [(3.0, 8.0, 2.0), (2.5, 9.0, 1.5), (4.0, 6.0, 3.0), (0.5, 10.0, 1.0)] * 2
with ThreadPoolExecutor(8) as pool:
    answers = list(pool.map(lambda p: solve_ik(robot, p)[0].rest_length.tolist(), poses))
print(json.dumps({"answers": answers, "numba": "numba" in sys.modules}))
"""
    threaded = json.loads(fresh(code, CDPR_WORKSPACE_AOT="0"))
    answers = threaded["answers"]
    assert threaded["numba"] and answers[:4] == answers[4:] and all(len(a) == 6 for a in answers)


def test_a_kernel_without_reference_counting_cannot_allocate():
    """jit.kernel(refcounts=False) (Newton's inner kernels): numba refuses to
    compile one that allocates, so none can leak or free an array early."""
    numba = jit.materialize()

    @jit.kernel(refcounts=False)
    def allocates(n):
        return np.zeros(n).sum()

    @jit.kernel(refcounts=False)
    def fills(out):
        for i in range(out.size):
            out[i] = i
        return out.sum()

    with pytest.raises(numba.core.errors.NumbaError):  # (a typing error here; "NRT required" for a slice copy)
        allocates(3)
    assert fills(np.empty(4)) == 6.0


def test_a_fresh_process_warms_up_from_the_cache_without_compiling():
    """What a serving node does before it serves (cdpr_workspace.warmup): after
    make setup, numba's cache has every signature, so nothing compiles."""
    done = subprocess.run([sys.executable, "-m", "cdpr_workspace.warmup"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    assert "(0 compiled," in done.stdout, done.stdout
