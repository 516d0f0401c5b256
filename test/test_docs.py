"""The documentation a newcomer walks: a short README that reaches every page,
links that resolve, and the tables generated from the code's own tables."""

import re
from pathlib import Path

from cdpr_workspace.model.conditions import MESSAGE_CODES
from cdpr_workspace.ros.settings import parameter_table

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_the_readme_is_short_and_reaches_every_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    linked = {Path(target).name for target in LINK.findall(readme)}
    pages = {p.name for p in DOCS.glob("*.md") if not p.name.endswith(".template.md")}
    assert pages <= linked, sorted(pages - linked)


def test_every_relative_link_resolves():
    broken = []
    for page in [ROOT / "README.md", *DOCS.glob("*.md")]:
        for target in LINK.findall(page.read_text()):
            if "://" not in target and not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert not broken, broken


def test_the_parameter_table_is_the_settings_table():
    """docs/ros.md holds exactly the table scripts/parameter_table.py writes."""
    assert parameter_table() in (DOCS / "ros.md").read_text()


def test_the_documented_condition_codes_are_the_messages_codes():
    text = " ".join((DOCS / "ros.md").read_text().split())
    listed = ", ".join(f"{code} {name}" for name, code in MESSAGE_CODES.items())
    assert f"({listed}, 255 custom)" in text, listed
