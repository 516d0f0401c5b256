"""The cross-section pipeline, once for every front end: the section, then the
certificates of its poses, then its certified cells, within one time budget.

The command line (``section --certify``) and the node (the cross-section
service and action) both run :func:`run_section`; they differ only in what they
show on the way (the command line's progress lines and bar, the action's
feedback) and in what they send back, which :func:`documents.section_document`
builds from the result.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from ..certify.cells import SectionCells, certify_section_cells, default_depth
from ..certify.poses import SectionCertificates, certify_section
from ..errors import InputError
from ..model.robot import Robot
from ..section.border import CANCELED, CrossSection, SectionRequest, cross_section
from .documents import section_document

#: Why the cells were not certified although asked for.
NO_CLOSED_BORDER = "no closed border: cells not certified"
CERTIFICATION_CUT = "the pose certification was cut: cells not certified"


@dataclass(frozen=True)
class SectionRun:
    """What :func:`run_section` computed: the ``section``, its pose and vertex
    ``certificates`` (None when not asked for or canceled) and its certified
    ``cells`` (None when not asked for, or ``cells_skipped`` says why)."""

    section: CrossSection
    certificates: SectionCertificates | None = None
    cells: SectionCells | None = None
    cells_skipped: str = ""

    @property
    def canceled(self) -> bool:
        return self.section.stats["truncated_reason"] == CANCELED

    def document(self) -> dict:
        """The JSON document the command line prints and the node returns."""
        return section_document(self.section, self.certificates, self.cells)


def cells_unavailable(robot: Robot, request: SectionRequest) -> str:
    """Why the certified cells cannot be computed for this robot and request
    ("" when they can)."""
    if robot.n_cables < 6:
        return (f"the certified cells are not available yet for {robot.n_cables} cables ({robot.name}): the "
                "cells' Krawczyk test covers robots of 6 to 12 cables")
    if any(getattr(c, "name", c) == "stability" for c in request.conditions):
        return "the certified cells have no enclosure of the stability condition's margin yet"
    return ""


def run_section(robot: Robot, request: SectionRequest, *, certify: bool = False, cells: bool = False,
                depth: int | None = None, workers: int = 1, vertices: bool = True, budget: int | None = None,
                progress: Callable | None = None, cancel: Callable[[], bool] | None = None,
                on_section: Callable[[CrossSection], None] | None = None,
                on_certificates: Callable[[SectionCertificates], None] | None = None,
                certify_progress: Callable[[int, int], None] | None = None,
                cells_progress: Callable[[int, int], None] | None = None) -> SectionRun:
    """The section of ``request``; with ``certify``, the certificates of its in
    border poses (and of its polygon vertices when ``vertices``); with
    ``cells`` too, its cells tested down to ``depth`` bisections (None:
    certify.cells.default_depth) on ``workers`` processes, at most ``budget``
    cell tests (None: no limit but the time budget).  The request's time budget covers
    the whole run: the certifications stop at what is left of it.  A canceled
    section is not certified; cells are certified only over a closed border and
    after a complete pose certification (``cells_skipped`` says which failed).
    ``progress`` and ``cancel`` go to cross_section (``cancel`` to the
    certifications too); ``on_section`` and ``on_certificates`` are called as
    each phase ends, ``certify_progress`` and ``cells_progress`` with (done,
    total) as the certifications go."""
    reason = cells_unavailable(robot, request)
    if cells and reason:
        raise InputError(f"certify_depth: {reason}; certify the border poses alone (certify without "
                         "certify_cells, --certify without --certify-depth)")
    started = time.monotonic()
    deadline = None if request.time_budget is None else started + request.time_budget
    section = cross_section(robot, request, progress=progress, cancel=cancel)
    if on_section is not None:
        on_section(section)
    if not certify or section.stats["truncated_reason"] == CANCELED:
        return SectionRun(section)
    certificates = certify_section(robot, section, progress=certify_progress, cancel=cancel, vertices=vertices,
                                   deadline=deadline)
    if on_certificates is not None:
        on_certificates(certificates)
    if not cells:
        return SectionRun(section, certificates)
    if certificates.summary.truncated:
        return SectionRun(section, certificates, cells_skipped=CERTIFICATION_CUT)
    if section.polygons is None or not any(c.closed for c in section.polygons.chains):
        return SectionRun(section, certificates, cells_skipped=NO_CLOSED_BORDER)
    found = certify_section_cells(robot, section, request.limits, depth=default_depth(section.alpha)
                                  if depth is None else depth, progress=cells_progress, cancel=cancel,
                                  pose_certificates=certificates.poses, workers=workers, deadline=deadline,
                                  budget=budget)
    return SectionRun(section, certificates, found)


__all__ = ["CERTIFICATION_CUT", "NO_CLOSED_BORDER", "SectionRun", "run_section"]
