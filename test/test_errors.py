"""One base for every error the package raises on purpose (cdpr_workspace.errors)."""

import importlib
import inspect
import subprocess
import sys

from cdpr_workspace.errors import InputError, OperationError
from test.support.imports import MODULES


def test_every_error_class_of_the_package_has_the_one_base():
    """Each exception class defined in the package is an InputError or an
    OperationError (or the atlas's cancel, which is not an error), so that the
    command line's exit code 2 and the services' refusals catch them all."""
    found = {}
    for module in MODULES:
        loaded = importlib.import_module(module)
        for name, value in vars(loaded).items():
            if inspect.isclass(value) and issubclass(value, Exception) and value.__module__ == module:
                found[f"{module}.{name}"] = value
    assert len(found) >= 16, sorted(found)
    stray = [name for name, cls in found.items()
             if not issubclass(cls, (InputError, OperationError)) and name != "cdpr_workspace.atlas.levels.AtlasCanceled"]
    assert not stray, stray


def test_an_input_error_exits_with_code_2_and_one_line():
    """A section error (a core type the command line did not import at start-up)
    is an input error: its message on one line, exit code 2, no traceback."""
    done = subprocess.run([sys.executable, "-m", "cdpr_workspace.cli", "section", "--alpha", "-1"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1, done.stderr
    assert "alpha" in done.stderr
