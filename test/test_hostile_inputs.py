"""Hostile input III (the findings of issue 30), without ROS: no connection to
a cluster the operator did not allow, every budget kept, sizes checked before
anything is allocated, strict path files, bounded echoes, atlas files and
queries that never mislead."""

from __future__ import annotations

import math
import subprocess
import sys
import time
import tracemalloc

import h5py
import numpy as np
import pytest

from cdpr_workspace.section import border
from cdpr_workspace.atlas.levels import AtlasError, AtlasRequest, ClusterPolicy, make_client, scheduler_address
from cdpr_workspace.section.border import SectionError, SectionRequest, cross_section
from cdpr_workspace.cli import main
from cdpr_workspace.model.conditions import ConditionError, resolve
from cdpr_workspace.model.config_file import ECHO_CHARS
from cdpr_workspace.reach.path import PathError, read_path_file

from test.support.network import Listener

CLI = [sys.executable, "-m", "cdpr_workspace.cli"]


def one_line_error(capsys, argv, needle: str) -> str:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert needle in err, err
    return err


# -- 1. no code from the network ----------------------------------------------------


def test_a_scheduler_not_in_the_allowlist_is_never_contacted():
    listener = Listener()
    try:
        address = f"tcp://127.0.0.1:{listener.port}"
        policy = ClusterPolicy(max_workers=2, source="parameter atlas_schedulers")
        with pytest.raises(AtlasError, match=r"scheduler: 'tcp://127.0.0.1:\d+' is not in parameter "
                                             r"atlas_schedulers \('empty'\)"):
            make_client(0, address, policy=policy)
        other = ClusterPolicy(allowed=("tcp://127.0.0.1:1",), max_workers=2, source="parameter atlas_schedulers")
        with pytest.raises(AtlasError, match="is not in parameter atlas_schedulers"):
            make_client(0, address, policy=other)
        time.sleep(0.3)
        assert listener.connections == 0
    finally:
        listener.close()


def test_allowlisted_addresses_are_compared_normalised_and_workers_bounded():
    policy = ClusterPolicy(allowed=("tcp://LocalHost:8786/", "tls://10.0.0.5:8786"), max_workers=2)
    assert policy.check(0, "tcp://localhost:8786") == "tcp://localhost:8786"
    assert policy.check(1, " tls://10.0.0.5:8786 ") == "tls://10.0.0.5:8786"
    with pytest.raises(AtlasError, match="not in the allowlist"):
        policy.check(0, "tls://localhost:8786")  # another scheme is another cluster
    with pytest.raises(AtlasError, match=r"workers: got 6, expected 0 \(serial\) to 2 processes"):
        policy.check(6, None)
    assert policy.check(2, None) is None


@pytest.mark.parametrize("address", ["not a url", "file:///etc/passwd", "tcp://host", "tcp://:8786",
                                     "inproc://x", "tcp://h:1/path", "tcp://user@h:1", "x" * 100_000])
def test_malformed_scheduler_addresses_are_refused(address):
    with pytest.raises(AtlasError) as error:
        scheduler_address(address)
    message = str(error.value)
    assert message.startswith("scheduler: got ") and "tcp://host:port" in message
    assert len(message) < 300  # a huge address is not echoed whole


@pytest.mark.parametrize("address", ["not a url", "file:///tmp/x"])
def test_the_command_line_refuses_a_malformed_scheduler(capsys, tmp_path, address):
    one_line_error(capsys, ["atlas", "--z", "2", "2", "1", "--alpha", "0.1", "--scheduler", address,
                            "--output", str(tmp_path / "a.h5")], "scheduler: got")


# -- 2. a polygon tolerance that cannot hang -----------------------------------------


def test_a_polygon_tolerance_below_the_floor_is_refused(capsys, tmp_path):
    err = one_line_error(capsys, ["section", "--alpha", "0.05", "--polygon-tolerance", "1e-14", "--time-budget",
                                  "5", "--json", str(tmp_path / "b.json")], "--polygon-tolerance: got 1e-14 m")
    assert "expected at least 5e-11 m" in err


def test_the_vertex_location_ends_even_below_the_floor(robot, monkeypatch):
    """With the floor removed, 1e-16 m (below a coordinate's last place): the
    following's steps stop at T_RESOLUTION in t, so the vertices are located and
    agree with those at 1e-9 m to within that."""
    monkeypatch.setattr(border, "polygon_tolerance_floor", lambda *a: 0.0)
    request = dict(altitude=2.0, start=(3.0, 8.0), alpha=0.05, conditions=("tension", "ground"))
    t0 = time.perf_counter()
    fine = cross_section(robot, SectionRequest(**request, polygon_tolerance=1e-16))
    assert time.perf_counter() - t0 < 60.0
    ref = cross_section(robot, SectionRequest(**request, polygon_tolerance=1e-9))
    assert not fine.stats["truncated"]
    a = np.concatenate([c.vertices for c in fine.polygons.chains])
    b = np.concatenate([c.vertices for c in ref.polygons.chains])
    assert a.shape == b.shape and np.abs(a - b).max() < 2e-9


def test_the_floor_scales_with_alpha_and_the_coordinates():
    assert border.polygon_tolerance_floor(0.05, (0, 10, 0, 10), 2.0) == pytest.approx(5e-11)
    far = border.polygon_tolerance_floor(1e-3, (1e6, 1e6 + 10, 0, 10), 2.0)
    assert far == pytest.approx(1e3 * np.finfo(float).eps * (1e6 + 10))


# -- 3. certification within the time budget -----------------------------------------


def test_certification_keeps_the_time_budget_and_says_truncated(tmp_path):
    """The issue's case: --certify --time-budget 2 at 5 cm took 52-103 s."""
    out = tmp_path / "c.json"
    t0 = time.monotonic()
    done = subprocess.run([*CLI, "section", "--alpha", "0.05", "--certify", "--time-budget", "2", "--workers", "1",
                           "--json", str(out)], capture_output=True, text=True, timeout=300)
    elapsed = time.monotonic() - t0
    assert done.returncode == 0, done.stderr
    import json

    data = json.loads(out.read_text())
    poses = data["certificates"]
    assert poses["truncated"] and poses["truncated_reason"] == "time budget"
    assert "truncated: time budget" in done.stderr
    cells = data.get("cell_certification")
    assert cells is None or cells["truncated"]
    assert elapsed < 60.0  # the process, interpreter and imports included; the budget itself is 2 s


def test_cell_certification_stops_at_the_deadline(robot):
    from cdpr_workspace.certify.cells import certify_section_cells

    section = cross_section(robot, SectionRequest(altitude=2.0, start=(3.0, 8.0), alpha=0.05,
                                                  conditions=("tension", "ground")))
    t0 = time.monotonic()
    cells = certify_section_cells(robot, section, depth=8, deadline=time.monotonic() + 0.5)
    assert time.monotonic() - t0 < 10.0
    s = cells.summary.as_dict()
    assert s["truncated"] and s["truncated_reason"] == "time budget" and s["cells_undecided"] > 0
    assert any(leaf.why == "time budget" for leaf in cells.leaves)


# -- 4. sizes checked before allocation -----------------------------------------------


@pytest.mark.parametrize("z_max, dz", [(1e6, 1e-3), (1e300, 1e-300), (2.0, 5e-324)])
def test_an_atlas_range_is_counted_before_anything_is_allocated(robot, z_max, dz):
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(AtlasError, match="dz: "):
        AtlasRequest(1.0, z_max, dz, alpha=0.1).check(robot)
    elapsed = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert elapsed < 0.5 and peak < 5_000_000


def test_the_command_line_refuses_a_huge_atlas_range_in_one_line(capsys, tmp_path):
    one_line_error(capsys, ["atlas", "--z", "1", "1e300", "1e-300", "--workers", "0",
                            "--output", str(tmp_path / "a.h5")], "dz: ")
    one_line_error(capsys, ["atlas", "--z", "1", "1e6", "1e-3", "--workers", "0",
                            "--output", str(tmp_path / "a.h5")], "levels, expected at most 2000")


# -- 7. strict path files --------------------------------------------------------------


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, needle", [
    ("waypoints: [[3, 8, 2]]\nwaypoints: [[2, 8, 2]]\n", "duplicate key 'waypoints'"),
    ("waypionts: [[3, 8, 2]]\n", "did you mean 'waypoints'"),
    ("waypoints:\n  - {position: '382'}\n", "waypoints[0].position: got '382', expected a list of 3"),
    ("waypoints:\n  - [true, 8, 2]\n", "got True, expected a number"),
    ("waypoints:\n  - [0x3, 8, 2]\n", "is not written in decimal"),
    ("waypoints:\n  - {position: [3, 8, 2], rpi: [0, 0, 0]}\n", "did you mean 'rpy'"),
    ("waypoints:\n  - {rpy: [0, 0, 0]}\n", "position is missing"),
    ("waypoints:\n  - [3, 8, two]\n", "got 'two', expected a number"),
])
def test_path_files_are_read_strictly(tmp_path, text, needle):
    with pytest.raises(PathError, match=None) as error:
        read_path_file(write(tmp_path, "p.yaml", text))
    assert needle in str(error.value)


def test_a_path_file_alias_bomb_is_refused_quickly(tmp_path):
    """1 KB of nested aliases in the first waypoint: the error's echo is bounded,
    never the expanded value (it took 22 s and 1 GB)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_hostile", Path(__file__).parents[1] / "bench" /
                                                  "bench_hostile.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    path = bench.alias_bomb(tmp_path / "bomb.yaml")
    assert path.stat().st_size < 2000
    t0 = time.perf_counter()
    with pytest.raises(PathError) as error:
        read_path_file(path)
    assert time.perf_counter() - t0 < 3.0 and len(str(error.value)) < 400
    assert "waypoints[0]: got [[1, 2, 3, 4, 5, 6, ...], [[1, 2, 3, 4, 5, 6, ...]," in str(error.value)


def test_a_huge_csv_field_is_one_line_error(tmp_path, capsys):
    path = write(tmp_path, "p.csv", "x,y,z\n3,8," + "2" * 200_000 + "\n")
    with pytest.raises(PathError, match="line 2: not a CSV row of numbers"):
        read_path_file(path)
    one_line_error(capsys, ["path", "--file", str(path)], "not a CSV row")


def test_a_valid_yaml_path_still_reads(tmp_path):
    positions, rpy = read_path_file(write(tmp_path, "ok.yaml", "waypoints:\n  - {position: [3, 8, 2], rpy: [0, 0, "
                                                                 "0.1]}\n  - {position: [2.5, 8, 1e3], rpy: [0, 0, 0]}\n"))
    np.testing.assert_array_equal(positions, [[3, 8, 2], [2.5, 8, 1000.0]])
    np.testing.assert_array_equal(rpy, [[0, 0, 0.1], [0, 0, 0]])


# -- 8. bounded echoes -----------------------------------------------------------------


def test_a_huge_condition_name_is_not_echoed_whole():
    with pytest.raises(ConditionError) as error:
        resolve(["x" * 20_000_000])
    assert len(str(error.value)) < ECHO_CHARS + 200


def test_a_huge_robot_file_name_is_not_echoed_whole(capsys):
    err = one_line_error(capsys, ["ik", "--position", "3", "8", "2", "--robot", "r" * 100_000], "robot file")
    assert len(err) < 400


# -- 10. atlas files and queries -------------------------------------------------------


@pytest.fixture(scope="module")
def small_atlas(tmp_path_factory):
    path = tmp_path_factory.mktemp("atlas") / "a.h5"
    assert main(["atlas", "--z", "1.75", "2.25", "0.25", "--alpha", "0.1", "--workers", "0", "--quiet",
                 "--conditions", "tension,ground", "--output", str(path)]) == 0
    return path


def test_a_query_beyond_the_atlas_is_not_inside(small_atlas, capsys):
    """The issue's case: --position 2 8 7 on an atlas of z 1.75-2.25 m answered inside."""
    import json

    capsys.readouterr()
    assert main(["atlas-query", "--file", str(small_atlas), "--position", "2", "8", "7"]) == 0
    out, err = capsys.readouterr()
    answer = json.loads(out)
    assert answer["inside"] is False and answer["in_range"] is False and "beyond the atlas" in answer["out_of_range"]
    assert answer["distance_to_border"] is None and "out of the atlas's range" in err
    assert main(["atlas-query", "--file", str(small_atlas), "--position", "2", "8", "2.1"]) == 0
    near = json.loads(capsys.readouterr()[0])
    assert near["in_range"] and near["out_of_range"] is None
    # Another orientation than the atlas's one is out of range too.
    assert main(["atlas-query", "--file", str(small_atlas), "--position", "3", "8", "2", "--rpy", "0", "0",
                 "0.3"]) == 0
    turned = json.loads(capsys.readouterr()[0])
    assert not turned["inside"] and "orientation" in turned["out_of_range"]


def test_damaged_atlas_files_are_one_line_errors(small_atlas, tmp_path, capsys):
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as f:
        f.attrs["format"] = "cdpr_workspace.atlas.levels"
        f.attrs["format_version"] = 1
    one_line_error(capsys, ["atlas-query", "--file", str(empty), "--position", "3", "8", "2"], "damaged")
    nan = tmp_path / "nan.h5"
    nan.write_bytes(small_atlas.read_bytes())
    with h5py.File(nan, "a") as f:
        f["altitudes"][0] = math.nan
    one_line_error(capsys, ["atlas-query", "--file", str(nan), "--z", "2"], "not finite")


def test_an_unwritable_output_is_refused_before_computing(capsys, tmp_path):
    target = tmp_path / "ro"
    target.mkdir()
    readonly = "/proc/version_cdpr.h5"  # a directory no one can create files in, root included
    t0 = time.perf_counter()
    one_line_error(capsys, ["atlas", "--z", "2", "2", "1", "--alpha", "0.1", "--workers", "0",
                            "--output", readonly], "--output: cannot write")
    assert time.perf_counter() - t0 < 2.0
    assert list(target.iterdir()) == []


def test_section_errors_are_still_section_errors(robot):
    with pytest.raises(SectionError, match="polygon_tolerance"):
        cross_section(robot, SectionRequest(altitude=2.0, start=(3.0, 8.0), alpha=0.05, polygon_tolerance=1e-15))
