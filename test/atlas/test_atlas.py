"""The 3D atlas: areas and volume against a closed form, an island found at the
altitudes where it exists, serial = 2 Dask workers, the HDF5 file read back with
h5py alone, the total-orientation workspace, the mesh, bad input."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from cdpr_workspace.atlas.levels import (MAX_LEVELS, Atlas, AtlasError, AtlasRequest, Level, atlas, close_client,
                                  envelope_mesh, make_client)
from cdpr_workspace.atlas.file import query, read_levels, write_atlas
from cdpr_workspace.cli import main
from cdpr_workspace.model.conditions import Condition

# Two discs inside MARIONET-CRANE's workspace at z = 1.5 ... 2.5 m: A, of radius
# 0.3 + 0.2 (z - 1.5) m around (1.8, 8.3), at every level; B, of radius 0.25 m
# around (1.8, 9.3), only from z = 1.95 m up (an island).
A_CENTRE, B_CENTRE, B_RADIUS, B_FROM = (1.8, 8.3), (1.8, 9.3), 0.25, 1.95


def radius_a(z):
    return 0.3 + 0.2 * (z - 1.5)


def discs_margin(robot, limits, s):
    p = s.positions
    d_a = np.hypot(p[:, 0] - A_CENTRE[0], p[:, 1] - A_CENTRE[1]) - radius_a(p[:, 2])
    r_b = np.where(p[:, 2] >= B_FROM, B_RADIUS, -1.0)
    d_b = np.hypot(p[:, 0] - B_CENTRE[0], p[:, 1] - B_CENTRE[1]) - r_b
    return np.minimum(d_a, d_b)


DISCS = Condition("discs", "outside two discs (test)", lambda r, l, s: discs_margin(r, l, s) > 0,
                  margin=discs_margin)


def expected_area(z):
    return math.pi * radius_a(z) ** 2 + (math.pi * B_RADIUS**2 if z >= B_FROM else 0.0)


@pytest.fixture(scope="module")
def request_discs():
    return AtlasRequest(1.5, 2.5, 0.1, alpha=0.02, conditions=(DISCS,))


@pytest.fixture(scope="module")
def serial(robot, request_discs):
    return atlas(robot, request_discs)


def test_areas_and_volume_against_the_closed_form(serial):
    for level in serial.levels[0]:
        assert level.area == pytest.approx(expected_area(level.z), rel=5e-3)
        assert level.components == (2 if level.z >= B_FROM else 1)  # the island, only where it exists
        assert set(level.perimeter) == {"discs"}
        # The border poses bracket the disc boundaries.
        r = np.minimum(np.hypot(level.border_x - A_CENTRE[0], level.border_y - A_CENTRE[1]) - radius_a(level.z),
                       np.hypot(level.border_x - B_CENTRE[0], level.border_y - B_CENTRE[1])
                       - (B_RADIUS if level.z >= B_FROM else -1.0))
        assert np.all(r[level.border_inside] <= 1e-9) and np.all(r[~level.border_inside] > 0)
    # A frustum of a cone (disc A, linear radius) plus a cylinder (island B from
    # 1.95 to 2.5 m; the trapezoid between the 1.9 and 2.0 m levels counts half of
    # it, which is the 0.05 m the island has there).
    r0, r1 = radius_a(1.5), radius_a(2.5)
    exact = math.pi / 3 * 1.0 * (r0**2 + r0 * r1 + r1**2) + math.pi * B_RADIUS**2 * 0.55
    volume = serial.volume()
    assert volume == pytest.approx(exact, rel=5e-3)
    trapezoid = sum(0.1 * (expected_area(a.z) + expected_area(b.z)) / 2
                    for a, b in zip(serial.levels[0][:-1], serial.levels[0][1:]))
    assert volume == pytest.approx(trapezoid, rel=5e-3)
    assert serial.z_range() == (1.5, 2.5)


def test_two_dask_workers_give_the_same_atlas(robot, request_discs, serial):
    client = make_client(2)
    try:
        parallel = atlas(robot, request_discs, client=client)
    finally:
        close_client(client)
    assert parallel.stats["workers"] == 2
    for row_s, row_p in zip(serial.levels, parallel.levels):
        for a, b in zip(row_s, row_p):
            assert a.polygon.equals_exact(b.polygon, 0.0) and a.area == b.area
            np.testing.assert_array_equal(a.border_x, b.border_x)
            assert list(a.border_condition) == list(b.border_condition)
    assert parallel.volume() == serial.volume()


def test_the_file_is_read_back_with_h5py_alone(serial, tmp_path):
    import h5py

    path = write_atlas(serial, tmp_path / "atlas.h5")
    assert not (tmp_path / "atlas.h5.part").exists()
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "cdpr_workspace.atlas" and f.attrs["format_version"] == 1
        assert "MARIONET-CRANE" in f.attrs["robot_file"] and len(f.attrs["robot_sha256"]) == 64
        request = json.loads(f.attrs["request"])
        assert request["dz"] == 0.1 and request["conditions"] == ["discs"]
        np.testing.assert_allclose(f["altitudes"][()], serial.altitudes)
        g = f["levels/o000_z0010"]
        assert g.attrs["z"] == pytest.approx(2.5) and g.attrs["components"] == 2
        offsets, vertices = g["ring_offsets"][()], g["ring_vertices"][()]
        # Ring areas by the shoelace formula, with nothing but numpy: the level's area.
        area = 0.0
        for j in range(len(offsets) - 1):
            x, y = vertices[offsets[j]:offsets[j + 1]].T
            area += 0.5 * abs(np.dot(x[:-1], y[1:]) - np.dot(y[:-1], x[1:])) * (-1 if g["ring_is_hole"][j] else 1)
        assert area == pytest.approx(serial.levels[0][10].area, rel=1e-12)
        assert g["border_xy"].shape == (serial.levels[0][10].border_poses, 2)
        assert set(g["border_condition"].asstr()[()]) <= {"none", "discs"}
        summary = json.loads(f.attrs["summary"])
        assert summary["volume"][0] == pytest.approx(serial.volume())
    levels = read_levels(path)
    assert levels["levels"][(0, 3)]["shape"].area == pytest.approx(serial.levels[0][3].area, rel=1e-12)
    inside = query(path, [1.8, 8.3, 1.93])
    assert inside["inside"] and inside["level"]["z"] == pytest.approx(1.9)
    assert inside["altitude_distance"] == pytest.approx(0.03)
    assert inside["distance_to_border"] == pytest.approx(radius_a(1.9), abs=2e-3)
    assert not query(path, [1.8, 9.3, 1.8])["inside"]  # the island is not there yet


def test_total_orientation_intersection_and_union(robot):
    from shapely.geometry import Point

    def level(z, centre):
        shape = Point(*centre).buffer(0.5, 256)
        return Level(z, (0.0, 0.0, 0.0), shape, {}, np.zeros(0), np.zeros(0), np.zeros(0, bool),
                     np.zeros(0, object), np.zeros(6), np.zeros(6), 1, 1, False, 0.0)

    request = AtlasRequest(1.0, 1.1, 0.1, orientations=((0, 0, 0), (0, 0, 0.1)))
    overlapping = Atlas(robot, request, [[level(1.0, (0, 0)), level(1.1, (0, 0))],
                                         [level(1.0, (0.5, 0)), level(1.1, (0.5, 0))]], {})
    total = overlapping.summary()["total_orientation"]
    r, d = 0.5, 0.5  # two discs of radius r, d apart: their lens
    lens = 2 * r**2 * math.acos(d / (2 * r)) - d / 2 * math.sqrt(4 * r**2 - d**2)
    assert total["intersection_area"][0] == pytest.approx(lens, rel=1e-3)
    assert total["union_area"][0] == pytest.approx(2 * math.pi * 0.25 - lens, rel=1e-3)
    assert total["intersection_volume"] == pytest.approx(0.1 * lens, rel=1e-3)
    disjoint = Atlas(robot, request, [[level(1.0, (0, 0)), level(1.1, (0, 0))],
                                      [level(1.0, (3, 0)), level(1.1, (3, 0))]], {})
    total = disjoint.summary()["total_orientation"]
    assert total["intersection_area"] == [0.0, 0.0] and total["intersection_volume"] == 0.0  # clear, no error


def test_levels_without_workspace_and_the_mesh(robot, tmp_path):
    request = AtlasRequest(1.5, 2.5, 0.5, alpha=0.05, conditions=(DISCS,))
    def above(robot, limits, s):  # out above 2.2 m, everywhere
        return s.positions[:, 2] - 2.2

    ceiling = Condition("ceiling", "above 2.2 m (test)", lambda r, l, s: above(r, l, s) > 0, margin=above)
    result = atlas(robot, AtlasRequest(2.0, 3.0, 0.5, alpha=0.05, conditions=("tension", "ground", ceiling),
                                       scan_spacing=0.5))
    assert [lv.components for lv in result.levels[0]] == [1, 0, 0]  # no workspace: clear, not an error
    assert result.levels[0][1].area == 0.0 and result.levels[0][1].border_poses == 0
    assert result.z_range() == (2.0, 2.0)
    discs = atlas(robot, request)
    mesh = envelope_mesh(discs)
    assert mesh.is_watertight and mesh.volume > 0  # closed, normals outwards
    # The envelope's volume: the levels' trapezoidal volume plus the end caps dz/2 beyond the end levels.
    caps = 0.25 * (discs.levels[0][0].area + discs.levels[0][-1].area)
    assert 0.95 * discs.volume() < mesh.volume < 1.02 * (discs.volume() + caps)
    mesh.export(tmp_path / "envelope.ply")
    assert (tmp_path / "envelope.ply").stat().st_size > 1000


@pytest.mark.parametrize("kw, field", [
    ({"z_min": 2.0, "z_max": 1.0, "dz": 0.1}, "z: z_max"),
    ({"z_min": 1.0, "z_max": 2.0, "dz": 0.0}, "dz"),
    ({"z_min": 1.0, "z_max": 2.0, "dz": -0.1}, "dz"),
    ({"z_min": 1.0, "z_max": 2.0, "dz": math.nan}, "dz"),
    ({"z_min": 0.0, "z_max": 100.0, "dz": 100.0 / MAX_LEVELS}, "dz"),
    ({"z_min": -1.0, "z_max": 2.0, "dz": 0.1}, "z_min"),
    ({"z_min": 1.0, "z_max": 2.0, "dz": 0.1, "orientations": ()}, "orientations"),
    ({"z_min": 1.0, "z_max": 2.0, "dz": 0.1, "conditions": ("wind",)}, "conditions"),
    ({"z_min": 1.0, "z_max": 2.0, "dz": 0.1, "alpha": 1e-9}, "alpha"),
])
def test_bad_requests_name_the_field(robot, kw, field):
    with pytest.raises(AtlasError) as error:
        atlas(robot, AtlasRequest(**kw))
    assert str(error.value).startswith(field)


def test_command_line(capsys, tmp_path):
    output = tmp_path / "atlas.h5"
    code = main(["atlas", "--z", "1.5", "2.5", "0.5", "--alpha", "0.05", "--conditions", "tension,ground",
                 "--workers", "0", "--quiet", "--output", str(output), "--json", "-", "--plot",
                 str(tmp_path / "atlas.png"), "--mesh", str(tmp_path / "atlas.stl")])
    out, err = capsys.readouterr()
    assert code == 0, err
    summary = json.loads(out)
    assert [lv["z"] for lv in summary["levels"]] == [1.5, 2.0, 2.5]
    assert summary["levels"][1]["area"] == pytest.approx(10.6, rel=0.01)  # the paper's case 3
    assert {"volume", "z_range", "total_orientation", "stats"} <= set(summary)
    assert output.exists() and (tmp_path / "atlas.stl").stat().st_size > 1000
    code = main(["atlas-query", "--file", str(output), "--position", "3", "8", "2"])
    out, err = capsys.readouterr()
    assert code == 0 and json.loads(out)["inside"] is True
    code = main(["atlas-query", "--file", str(output), "--z", "2.1"])
    out, err = capsys.readouterr()
    section = json.loads(out)
    assert code == 0 and section["level"]["z"] == 2.0 and section["altitude_distance"] == pytest.approx(0.1)
    from shapely.geometry import Polygon

    assert sum(Polygon(p["outer"], p["holes"]).area for p in section["polygons"]) == pytest.approx(
        summary["levels"][1]["area"], rel=1e-12)
    # Unreachable scheduler: a clear error within 10 s, and nothing written.
    missing = tmp_path / "never.h5"
    t0 = time.monotonic()
    code = main(["atlas", "--z", "1", "2", "0.5", "--scheduler", "tcp://127.0.0.1:9", "--output", str(missing),
                 "--quiet"])
    out, err = capsys.readouterr()
    assert code == 2 and "scheduler: cannot reach" in err and time.monotonic() - t0 < 15
    assert not missing.exists() and not (tmp_path / "never.h5.part").exists()
    code = main(["atlas", "--z", "2", "1", "0.5", "--output", str(missing)])
    assert code == 2 and "z: z_max" in capsys.readouterr().err
    code = main(["atlas-query", "--file", str(tmp_path / "atlas.png"), "--position", "3", "8", "2"])
    assert code == 2 and "not readable as HDF5" in capsys.readouterr().err
