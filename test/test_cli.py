"""Command line: JSON shape, SI units, one-line errors with exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cdpr_workspace.cli import main
from cdpr_workspace.model.robot import share_file


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_ik_prints_the_documented_json(capsys, robot):
    code, out, err = run(capsys, "ik", "--position", "3", "8", "2")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["robot"] == "MARIONET-CRANE" and data["position"] == [3.0, 8.0, 2.0]
    assert data["rpy"] == [0.0, 0.0, 0.0]
    (sol,) = data["solutions"]
    for key in ("fx", "fz", "rest_length", "tension_at_winch", "tension_at_platform", "lowest_point_z"):
        assert len(sol[key]) == 6
    assert sol["residual"] < 1e-9 and sol["iterations"] >= 1 and sol["condition_number"] >= 1
    assert 9.0 < min(sol["rest_length"]) and max(sol["rest_length"]) < 16.0


def test_ik_all_and_rpy(capsys):
    code, out, _ = run(capsys, "ik", "--position", "3", "8", "2", "--all", "--rpy", "0", "0", "0.1")
    assert code == 0
    data = json.loads(out)
    assert data["rpy"] == [0.0, 0.0, 0.1] and len(data["solutions"]) >= 1
    assert all(s["residual"] < 1e-9 for s in data["solutions"])


def test_ik_all_on_a_crane_lists_its_equilibria_with_their_orientations(capsys):
    """--all on a 4-cable crane: every equilibrium found, each with the yaw
    imposed by --rpy and its own roll and pitch."""
    crane = str(share_file("config", "marionet_crane_4.yaml"))
    code, out, err = run(capsys, "ik", "--robot", crane, "--position", "3", "8", "2", "--rpy", "0", "0", "-0.5",
                         "--all")
    assert code == 0, err
    solutions = json.loads(out)["solutions"]
    assert len(solutions) >= 2 and len({tuple(s["rpy"]) for s in solutions}) == len(solutions)
    for s in solutions:
        assert s["free_angles"] == ["roll", "pitch"] and s["rpy"][2] == pytest.approx(-0.5, abs=1e-9)
        assert len(s["rest_length"]) == 4 and s["residual"] < 1e-9


def test_an_empty_ik_answer_says_so_on_stderr(capsys):
    """docs/cli.md's turned-platform example has no solution: the JSON's empty
    list is not the only word of it."""
    code, out, err = run(capsys, "ik", "--position", "3.2", "7.5", "2.5", "--rpy", "0.1", "-0.05", "0.3")
    assert code == 0 and json.loads(out)["solutions"] == []
    assert err.startswith("cdpr-workspace: no IK solution found at position [3.2, 7.5, 2.5] m")


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["ik", "--position", "3", "8"], "--position"),
        (["ik", "--position", "3", "nan", "2"], "--position: got nan"),
        (["ik", "--position", "3", "8", "2", "--rpy", "inf", "0", "0"], "--rpy"),
        (["ik", "--position", "3", "8", "2", "--robot", "/no/such.yaml"], "robot file"),
        (["ik", "--position", "a", "8", "2"], "--position"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_bad_robot_file_names_the_field(capsys, tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("length_unit: furlong\n")
    code, _, err = run(capsys, "ik", "--position", "3", "8", "2", "--robot", str(path))
    assert code == 2 and "length_unit: got 'furlong'" in err


def test_installed_console_script():
    exe = [sys.executable, "-m", "cdpr_workspace.cli"]
    done = subprocess.run(exe + ["ik", "--position", "3", "8", "2"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    sol = json.loads(done.stdout)["solutions"][0]
    assert np.all(np.array(sol["fx"]) > 0)


def _cli(*argv, timeout=120):
    return subprocess.run([sys.executable, "-m", "cdpr_workspace.cli", *argv], capture_output=True, text=True,
                          timeout=timeout)


def test_serve_with_a_missing_params_file_exits_2():
    done = _cli("serve", "--params", "/no/such/params.yaml")
    assert done.returncode == 2 and "--params: '/no/such/params.yaml' does not exist" in done.stderr
    assert "Traceback" not in done.stderr


def test_serve_with_a_bad_robot_file_exits_2(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("cdpr_workspace:\n  ros__parameters:\n    robot_file: /no/robot.yaml\n")
    done = _cli("serve", "--params", str(params))
    assert done.returncode == 2 and "parameter robot_file: robot file: '/no/robot.yaml' does not exist" in done.stderr
    assert "Traceback" not in done.stderr


def test_call_without_a_node_exits_3():
    """Its own exit code (3), not a usage error's; the time it looked is said."""
    done = _cli("call", "ik", "--position", "3", "8", "2", "--node", "/nobody_here", "--timeout", "2")
    assert done.returncode == 3 and "service '/nobody_here/solve_ik' was not found within 10 s" in done.stderr
    assert "Traceback" not in done.stderr


def test_section_writes_json_csv_and_plot(tmp_path, capsys):
    code, out, err = run(capsys, "section", "--alpha", "0.1", "--conditions", "tension,ground",
                         "--json", str(tmp_path / "s.json"), "--csv", str(tmp_path / "s.csv"),
                         "--plot", str(tmp_path / "s.png"))
    assert code == 0 and out == "" and "border poses" in err
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["conditions"] == ["singular", "no_solution", "tension", "ground"]
    assert {p["condition"] for p in data["points"]} >= {"none", "ground"}
    assert len(data["max_tension_at_winch"]) == 6 and not data["stats"]["truncated"]
    rows = (tmp_path / "s.csv").read_text().splitlines()
    assert len(rows) == len(data["points"]) + 1 and rows[0].startswith("x_m,y_m,status,condition")
    # A pose without a solution of its own has empty IK cells, never a neighbour's numbers.
    cells = [row.split(",") for row in rows[1:]]
    empty = [c for c in cells if c[3] in ("singular", "no_solution")]
    assert all(c[5:] == [""] * 24 for c in empty)
    assert all(len(c) == 29 and all(v != "" for v in c[5:]) for c in cells if c[2] == "in")
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_certify_where_cells_cannot_be_certifies_the_border_poses(tmp_path, capsys):
    """--certify on an 8-cable robot or a crane, or with the stability
    condition: the border poses are certified and the cells are not, as stderr
    says; --certify-depth asking for those cells is refused with the reason,
    except on 8 cables, whose cells it certifies."""
    cogiro = str(share_file("config", "cogiro_8.yaml"))
    crane = str(share_file("config", "marionet_crane_4.yaml"))
    for extra in (["--robot", cogiro, "--conditions", "tension"], ["--robot", crane],
                  ["--conditions", "tension,stability"]):
        code, _, err = run(capsys, "section", "--alpha", "0.25", *extra, "--certify", "--json",
                           str(tmp_path / "c.json"))
        assert code == 0 and "the border poses are certified, the cells are not" in err, err
        data = json.loads((tmp_path / "c.json").read_text())
        assert data["certificates"]["in_poses_certified"] > 0 and "cells" not in data
        if extra[1] == cogiro:
            continue
        code, _, err = run(capsys, "section", "--alpha", "0.25", *extra, "--certify", "--certify-depth", "0")
        assert code == 2 and "certify_depth:" in err and "--certify without --certify-depth" in err, err
    code, _, err = run(capsys, "section", "--alpha", "0.5", "--robot", cogiro, "--conditions", "tension", "--region",
                       "6", "9", "4", "7", "--certify", "--certify-depth", "1", "--json", str(tmp_path / "c.json"))
    assert code == 0 and "steps of one branch" in err, err
    summary = json.loads((tmp_path / "c.json").read_text())["cell_certification"]
    assert summary["certified_area"] > 5.0 and summary["steps_certified"] > 0.5 * summary["steps"]


def test_interference_cells_certify_what_tension_alone_does_where_it_never_binds(tmp_path, capsys):
    """MARIONET-CRANE as built: its nearest pair stays 0.2 m apart and its flat
    platform has no body, so with interference the cells certified in are
    those of tension alone, cell for cell (the bound over a cell is not
    vacuous); in a 2 m square of case 3."""
    areas = {}
    for conditions in ("tension", "tension,interference"):
        code, _, err = run(capsys, "section", "--alpha", "0.1", "--conditions", conditions, "--region", "1", "3",
                           "6", "8", "--start", "2", "7", "--certify", "--certify-depth", "1", "--workers", "1",
                           "--json", str(tmp_path / "c.json"))
        assert code == 0, err
        data = json.loads((tmp_path / "c.json").read_text())
        cells = data["cells"]
        areas[conditions] = [(x, y, h) for x, y, h, status in zip(cells["x"], cells["y"], cells["half_width"],
                                                                   cells["status"]) if status == "in"]
    assert len(areas["tension"]) > 20 and areas["tension,interference"] == areas["tension"]


def test_section_certify_adds_certificates(tmp_path, capsys):
    code, _, err = run(capsys, "section", "--alpha", "0.1", "--conditions", "tension,ground", "--certify",
                       "--certify-depth", "1", "--workers", "1", "--json", str(tmp_path / "c.json"))
    assert code == 0 and "certified" in err
    data = json.loads((tmp_path / "c.json").read_text())
    summary = data["certificates"]
    certified_in = [p["certificate"] for p in data["points"] if "certificate" in p]
    assert all(p["status"] == "in" for p in data["points"] if "certificate" in p)
    assert len(certified_in) == summary["in_poses"] and summary["in_poses_certified"] == sum(
        c["certified"] for c in certified_in) > 0.8 * summary["in_poses"]
    for c in certified_in:
        assert (c["h"] is not None and c["h"] <= 0.5 and 0 < c["r0"] < c["r1"]) if c["certified"] else (
            c["r0"] is None)
    vertices = [v for chain in data["chains"] for v in chain["vertex_certificates"]]
    assert len(vertices) == summary["vertices"] == sum(len(chain["vertices"]) for chain in data["chains"])
    # The cells: their areas add up to the cells' squares, and the top level
    # carries the three areas of cell_certification.
    cells = data["cells"]
    squares = {s: sum((2 * h) ** 2 for h, t in zip(cells["half_width"], cells["status"]) if t == s)
               for s in ("in", "out", "undecided")}
    for key, status in (("certified_area", "in"), ("certified_out_area", "out"), ("undecided_area", "undecided")):
        assert data[key] == data["cell_certification"][key] == pytest.approx(squares[status], abs=1e-9)
    assert set(cells["depth"]) <= {0, 1} and data["cell_certification"]["depth"] == 1
    assert "certified in" in err and "undecided" in err


def test_section_figure_size_extent_and_dpi(tmp_path, capsys, robot):
    """--dpi scales the figure; --extent workspace zooms on the border (the
    winches in an inset), robot spans the winches; a bad --dpi is refused."""
    import struct

    from cdpr_workspace.section.border import SectionRequest, cross_section
    from cdpr_workspace.report.plotting import plot_section

    def size(path):
        return struct.unpack(">II", path.read_bytes()[16:24])

    base = ["section", "--alpha", "0.1", "--conditions", "tension,ground", "--json", str(tmp_path / "s.json")]
    for dpi in (60, 120):
        code, _, err = run(capsys, *base, "--plot", str(tmp_path / f"d{dpi}.png"), "--dpi", str(dpi))
        assert code == 0, err
    (w60, h60), (w120, h120) = size(tmp_path / "d60.png"), size(tmp_path / "d120.png")
    assert w120 == pytest.approx(2 * w60, rel=0.05) and h120 == pytest.approx(2 * h60, rel=0.05)
    section = cross_section(robot, SectionRequest(altitude=2.0, alpha=0.1, start=(3.0, 8.0),
                                                  conditions=("tension", "ground")))
    import matplotlib.pyplot as plt

    captured = {}
    original = plt.Figure.savefig

    def spy(fig, *args, **kwargs):
        captured["xlim"] = fig.axes[0].get_xlim()
        return original(fig, *args, **kwargs)

    plt.Figure.savefig = spy
    try:
        for extent in ("workspace", "robot"):
            plot_section(section, robot, tmp_path / f"{extent}.png", extent=extent)
            captured[extent] = captured.pop("xlim")
    finally:
        plt.Figure.savefig = original
    span = section.x.max() - section.x.min()
    zoomed = captured["workspace"][1] - captured["workspace"][0]
    assert span < zoomed < 1.5 * span  # the border and a margin
    winches = robot.winches[:, 0]
    assert captured["robot"][0] <= winches.min() and captured["robot"][1] >= winches.max()
    code, _, err = run(capsys, *base, "--plot", str(tmp_path / "x.png"), "--dpi", "5")
    assert code == 2 and "--dpi: got 5" in err


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["section", "--alpha", "0"], "alpha: got 0.0"),
        (["section", "--conditions", "tension,wind"], "unknown condition 'wind'"),
        (["section", "--start", "40", "40"], "start: (40.0, 40.0) lies outside"),
        (["section", "--z", "nan"], "--z"),
        (["section", "--max-tension", "-1"], "--max-tension"),
        (["section", "--plot", "/no/such/dir/x.png"], "--plot: directory"),
        (["record", "--output", "/tmp/x", "--duration", "-1", "/t"], "--duration"),
    ],
)
def test_bad_section_arguments_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and needle in err and "Traceback" not in err


def test_fk_command_gives_back_the_ik_pose():
    from cdpr_workspace import load_robot, solve_ik

    ik = solve_ik(load_robot(), [3.1, 8.2, 2.3])[0]
    done = _cli("fk", "--rest-length", *map(repr, ik.rest_length.tolist()), "--guess", "3", "8", "2", "0", "0", "0")
    assert done.returncode == 0, done.stderr
    import json

    (solution,) = json.loads(done.stdout)["solutions"]
    assert np.allclose(solution["position"], [3.1, 8.2, 2.3], atol=1e-9) and solution["flags"] == list(ik.flags)
    bad = _cli("fk", "--rest-length", "1", "2", "3", "4", "5", "nan")
    assert bad.returncode == 2 and "--rest-length: got nan" in bad.stderr


def test_path_prints_the_documented_json(capsys, tmp_path):
    waypoints = tmp_path / "path.csv"
    waypoints.write_text("x,y,z\n3,8,2\n2,8,2\n0.5,8,2\n")
    figure = tmp_path / "margins.png"
    code, out, err = run(capsys, "path", "--file", str(waypoints), "--conditions", "tension,ground",
                         "--plot", str(figure))
    assert code == 0 and "first violation: ground" in err
    data = json.loads(out)
    assert data["reachable"] is False and len(data["waypoints"]) == 3
    first = data["first_violation"]
    assert first["index"] == 1 and first["condition"] == "ground" and 1.0 < first["arc_length"] < 2.5
    w0 = data["waypoints"][0]
    assert set(w0) == {"position", "rpy", "reachable", "condition", "violated", "margins", "solution"}
    assert set(w0["margins"]) >= {"tension", "ground_clearance", "condition_number", "distance_to_border"}
    assert len(w0["solution"]["rest_length"]) == 6 and w0["reachable"] is True
    assert figure.stat().st_size > 10_000
    code, out, err = run(capsys, "path", "--file", str(waypoints), "--step", "nan")
    assert code == 2 and err.startswith("cdpr-workspace: error: step:")


def test_path_with_interference_and_stability_reports_and_draws_both(capsys, tmp_path):
    """The margins of both new conditions per waypoint (JSON), and a panel
    each in the figure, the stiffness positive (MARIONET-CRANE hangs stably);
    a path that never leaves the workspace says so in its distance panel."""
    from test.support.figures import axis_labels

    waypoints = tmp_path / "path.csv"
    waypoints.write_text("x,y,z\n3,8,2\n2,8,2\n")
    figure = tmp_path / "margins.png"
    run_it = lambda: run(capsys, "path", "--file", str(waypoints), "--plot", str(figure),  # noqa: E731
                         "--conditions", "tension,ground,stability,interference")
    (code, out, err), captured = axis_labels(run_it)
    assert code == 0 and "reachable" in err
    w0 = json.loads(out)["waypoints"][0]
    assert w0["margins"]["smallest_stiffness"] > 0 and w0["margins"]["cable_clearance"] > 0
    assert "cable clearance [m]" in captured["ylabels"]
    assert "smallest stiffness\neigenvalue [N/m]" in captured["ylabels"]
    assert "the path does not leave the workspace after any waypoint" in captured["texts"]
    code, out, err = run(capsys, "path", "--file", str(tmp_path / "none.csv"))
    assert code == 2 and "does not exist" in err and out == ""


def test_section_on_a_robot_file_without_cross_section_names_it(tmp_path, capsys):
    """The section's defaults come from the robot file; without them the error
    says so (it said "no IK solution reached at (0.0, 0.0, 0.0) m")."""
    import yaml

    from test.support.robots import robot_dict

    data = robot_dict()
    data.pop("cross_section", None)
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump(data))
    code, out, err = run(capsys, "section", "--robot", str(path), "--alpha", "0.1")
    assert code == 2 and "--z and --start: the robot file" in err and "has no cross_section" in err
    code, out, err = run(capsys, "section", "--robot", str(path), "--alpha", "0.1", "--z", "2", "--start", "3", "8",
                         "--json", str(tmp_path / "s.json"))
    assert code == 0, err


def _documented() -> str:
    """The README and docs/cli.md, where the command line's examples are."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    return (root / "README.md").read_text() + "\n" + (root / "docs" / "cli.md").read_text()


def test_the_readme_ik_and_fk_examples_give_sensible_answers(capsys):
    """Each `ik` and `fk` line of the README and docs/cli.md (not those naming a
    robot file of the user's): a solution, and fk's back at its pose."""
    import shlex

    lines = [line.split("#")[0].split() for line in _documented().splitlines()
             if line.startswith((".venv/bin/cdpr-workspace ik ", ".venv/bin/cdpr-workspace fk "))]
    lines = [argv[1:] for argv in lines if "--robot" not in argv]
    assert len(lines) >= 5, lines
    for argv in lines:
        code, out, err = run(capsys, *argv)
        assert code == 0 and json.loads(out)["solutions"], shlex.join(argv) + err
        if argv[0] == "fk" and "--guess" in argv:
            (solution,) = json.loads(out)["solutions"]
            np.testing.assert_allclose(solution["position"], [3, 8, 2], atol=1e-3)
            assert max(map(abs, solution["rpy"])) < 1e-3


def test_escape_bound_option(capsys, tmp_path):
    """--escape-bound sets the robot's bound for the run and the JSON says which;
    a ratio of at most one chord is refused, naming the option."""
    out_file = tmp_path / "s.json"
    code, _, err = run(capsys, "section", "--alpha", "0.1", "--conditions", "tension", "--escape-bound", "inf",
                       "--json", str(out_file))
    assert code == 0, err
    data = json.loads(out_file.read_text())
    assert data["escape_bound"] == {"rest_length_ratio": None, "fx_fraction": None}
    assert max(data["max_rest_length"]) > 1000.0  # kilometres of cable, as the paper's case 2
    code, _, err = run(capsys, "ik", "--position", "3", "8", "2", "--escape-bound", "0.5")
    assert code == 2 and "--escape-bound: got 0.5, expected a number above 1" in err and "Traceback" not in err


def _readme_commands(*commands):
    """The `.venv/bin/cdpr-workspace COMMAND ...` lines of the README and
    docs/cli.md (continuations joined, comments cut), as argument lists without
    the program."""
    lines, joined = _documented().splitlines(), []
    for k, line in enumerate(lines):
        if not line.startswith(tuple(f".venv/bin/cdpr-workspace {c} " for c in commands)):
            continue
        text = line
        while text.rstrip().endswith("\\"):
            k += 1
            text = text.rstrip()[:-1] + " " + lines[k]
        joined.append(text.split("#")[0].split()[1:])
    return joined


def test_the_readme_check_path_and_section_examples_give_sensible_answers(capsys, tmp_path, monkeypatch):
    """The `check`, `path` and `section` lines of the README and docs/cli.md, run
    as written (in a scratch directory, path.csv from its printf line): the
    answers they say (ground; a ground violation along the path; case 3's
    10.60 m² border; the README's section with its figure)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "path.csv").write_text("x,y,z\n3,8,2\n2,8,2\n0.5,8,2\n")
    commands = _readme_commands("check", "path", "section")
    assert [argv[0] for argv in commands] == ["section", "section", "check", "path", "section", "section"], commands
    for argv in commands:
        if "--robot" in argv:  # the README's robot files are the checkout's
            k = argv.index("--robot") + 1
            argv = argv[:k] + [str(share_file(*argv[k].split("/")))] + argv[k + 1:]
        code, out, err = run(capsys, *argv)
        assert code == 0, " ".join(argv) + err
        if "--robot" in argv:  # the 8-cable robot's section, its border where min_tension binds
            section = json.loads(out)
            assert section["robot"] == "CoGiRo-size-8" and section["area"] > 50.0, err
            assert set(section["perimeter"]) == {"min_tension"} and (tmp_path / "cogiro.png").stat().st_size > 0
        elif argv[0] == "check":
            assert json.loads(out)["condition"] == "ground"
        elif argv[0] == "path":
            answer = json.loads(out)
            assert answer["waypoints"][0]["reachable"] and answer["first_violation"]["condition"] == "ground"
            assert (tmp_path / "margins.png").stat().st_size > 0
        elif "--json" in argv:
            section = json.loads((tmp_path / "border.json").read_text())
            assert not section["stats"]["truncated"] and section["area"] == pytest.approx(10.60, abs=0.01)
            assert (tmp_path / "border.csv").stat().st_size > 0 and (tmp_path / "border.png").stat().st_size > 0
        else:
            section = json.loads(out)
            assert any(p["status"] == "in" for p in section["points"]) and section["area"] > 0, err


def test_the_command_line_imports_the_certification_only_when_asked():
    """Starting the command line (every command) loads neither the certification
    modules nor python-flint or sympy: about 40 ms that only --certify needs."""
    import subprocess
    import sys

    code = ("import sys, cdpr_workspace.cli; print(sorted(m for m in sys.modules if m.startswith("
            "('cdpr_workspace.certify', 'flint', 'sympy', 'cdpr_workspace.report.pipeline'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "[]", done.stdout + done.stderr
