"""The one section -> certificates -> cells pipeline (cdpr_workspace.report.pipeline)."""

import pytest

from cdpr_workspace.report import pipeline
from cdpr_workspace.report.pipeline import CERTIFICATION_CUT, NO_CLOSED_BORDER, run_section
from cdpr_workspace.section.border import SectionRequest
from test.support.imports import MODULES, imports_of

CASE3 = dict(altitude=2.0, start=(3.0, 8.0), conditions=("tension", "ground"))


def test_the_phases_in_order_and_the_document_of_all_three(robot):
    seen = []
    run = run_section(robot, SectionRequest(alpha=0.2, **CASE3), certify=True, cells=True, depth=0,
                      on_section=lambda s: seen.append(("section", s.stats["border_poses"])),
                      on_certificates=lambda c: seen.append(("certificates", c.summary.in_poses)),
                      cells_progress=lambda done, total: seen.append(("cells", done, total)))
    assert [s[0] for s in seen[:2]] == ["section", "certificates"] and seen[-1][0] == "cells"
    assert seen[-1][1] == seen[-1][2] > 0  # the last report: every cell done
    assert run.certificates is not None and run.cells is not None and not run.cells_skipped
    document = run.document()
    assert document["cell_certification"]["cells_tested"] >= seen[-1][2]
    assert document["certificates"]["in_poses"] == seen[1][1] == run.certificates.summary.in_poses


def test_a_certification_cut_by_the_budget_leaves_the_cells_uncertified_and_says_so(robot):
    """Case 3 at 5 cm: the section takes 0.03 s, its pose certification about 5 s."""
    run = run_section(robot, SectionRequest(alpha=0.05, time_budget=1.0, **CASE3), certify=True, cells=True)
    assert run.certificates.summary.truncated and run.certificates.summary.truncated_reason == "time budget"
    assert run.cells is None and run.cells_skipped == CERTIFICATION_CUT


def test_a_border_cut_open_has_no_cells_to_fill(robot):
    """A border the pose budget cut leaves its chains open: nothing to fill."""
    run = run_section(robot, SectionRequest(alpha=0.2, max_poses=300, **CASE3), certify=True, cells=True, depth=0)
    assert run.section.polygons is not None and not any(c.closed for c in run.section.polygons.chains)
    assert run.cells is None and run.cells_skipped == NO_CLOSED_BORDER


def test_a_canceled_section_is_not_certified(robot):
    run = run_section(robot, SectionRequest(alpha=0.05, **CASE3), certify=True, cells=True, cancel=lambda: True)
    assert run.canceled and run.certificates is None and run.cells is None


@pytest.mark.parametrize("name", ["certify_section", "certify_section_cells"])
def test_the_front_ends_certify_through_the_pipeline_only(name):
    """The command line and the node orchestrate nothing of their own."""
    users = sorted(m for m in MODULES for _, imported, _ in imports_of(m) if imported == name)
    assert users == [pipeline.__name__], users
