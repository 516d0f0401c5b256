"""Command line: JSON shape, SI units, one-line errors with exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cdpr_workspace.cli import main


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
