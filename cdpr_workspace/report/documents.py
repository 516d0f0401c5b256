"""The JSON documents of the answers, one function per kind: what the command
line prints and what the node returns in a response's ``json`` when asked
(``cdpr-workspace call`` prints it), so that both are the same, key for key.

SI units (m, N, rad), as everywhere; values without meaning are null.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # imported when a document has them (the start-up stays light)
    from ..certify.cells import SectionCells
    from ..certify.poses import SectionCertificates


def ik_document(robot, position, rpy, solutions) -> dict:
    """An IK answer (``ik``): every solution with its cable quantities and flags."""
    return {"robot": robot.name, "position": [float(v) for v in position], "rpy": [float(v) for v in rpy],
            "solutions": [s.as_dict() for s in solutions]}


def check_document(position, rpy, check) -> dict:
    """A reachability answer (``check``, the node's ``~/check_pose``)."""
    return {"position": [float(v) for v in position], "rpy": [float(v) for v in rpy],
            "reachable": bool(check.reachable), "condition": check.condition, "message": check.message,
            "solution": check.solution.as_dict() if check.solution is not None else None,
            **({"cable_clearance": check.cable_clearance} if check.cable_clearance is not None else {}),
            **({"stability": check.stability} if check.stability is not None else {})}


def fk_document(robot, rest_length, found) -> dict:
    """A forward-kinematics answer (``fk``): the poses reached."""
    return {"robot": robot.name, "rest_length": [float(v) for v in np.asarray(rest_length, dtype=float)],
            "solutions": [f.as_dict() for f in found]}


def path_document(result) -> dict:
    """A path check (``path``)."""
    return result.to_dict()


def section_document(section, certificates: SectionCertificates | None = None,
                     cells: SectionCells | None = None) -> dict:
    """A cross-section (``section``), with its pose and vertex certificates and
    its certified cells when computed."""
    data = section.to_dict()
    # Imported here: the certification modules cost every command ~40 ms to import
    # (the command line imports this module at start-up, and only --certify needs them).
    if certificates is not None:
        from ..certify.poses import add_to_json

        data = add_to_json(data, certificates)
    if cells is not None:
        from ..certify.cells import add_cells_to_json

        data = add_cells_to_json(data, cells)
    return data


def dumps(document: dict, compact: bool = False) -> str:
    """The document as the commands print it: compact for sections, indented otherwise."""
    return json.dumps(document, separators=(",", ":")) if compact else json.dumps(document, indent=2)
