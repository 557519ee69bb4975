"""docs/deployment.md lists every Health field with its current description."""
from __future__ import annotations

from pathlib import Path

from shared import messages as m

DOC = Path(__file__).resolve().parents[2] / "docs" / "deployment.md"


def test_the_health_table_is_current():
    text = DOC.read_text()
    for prefix, model in (("", m.Health), ("topics.<key>.", m.TopicHealth)):
        for name, field in model.model_fields.items():
            row = f"| `{prefix}{name}` |"
            assert row in text, f"docs/deployment.md has no row for {prefix}{name}"
            line = next(line for line in text.splitlines() if line.startswith(row))
            assert line.rstrip().endswith(f"| {field.description} |"), line
