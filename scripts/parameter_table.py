"""Write the node's parameter table into docs/ros.md from the settings' own table
(cdpr_workspace.ros.settings.PARAMETERS), so the documentation cannot drift.
test_docs checks that the page holds exactly this table.
Run: .venv/bin/python scripts/parameter_table.py
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "ros.md"
HEADER = "| parameter | default | live | meaning |"


def main() -> None:
    sys.path.insert(0, str(ROOT))
    from cdpr_workspace.ros.settings import parameter_table

    lines = PAGE.read_text().splitlines()
    start = lines.index(HEADER)
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    table = parameter_table().splitlines()
    lines[start:end] = table
    PAGE.write_text("\n".join(lines) + "\n")
    print(f"{PAGE.relative_to(ROOT)}: the parameter table, {len(table) - 2} rows (was {end - start - 2})")


if __name__ == "__main__":
    main()
