"""The controller docs stay true: every gain key is documented, every cited test exists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hydroarm.control.gains import GAIN_KEYS, GAIN_PRESETS

ROOT = Path(__file__).resolve().parents[2]


def _section(path: Path, title: str) -> str:
    text = path.read_text(encoding="utf-8")
    start = text.index(f"\n## {title}")
    nxt = text.find("\n## ", start + 1)
    return text[start: nxt if nxt >= 0 else len(text)]


def test_every_gain_key_and_preset_is_in_parameters_md():
    doc = _section(ROOT / "docs" / "parameters.md", "Controllers")
    missing = [k for k in GAIN_KEYS if f"`{k}`" not in doc] + [p for p in GAIN_PRESETS if f"`{p}`" not in doc]
    assert not missing, f"undocumented in docs/parameters.md ## Controllers: {missing}"


@pytest.mark.parametrize("doc, title, rows", [("parameters.md", "Controllers", None),
                                              ("paper-notes.md", "Control", ("C5", "C6", "C7", "C8"))])
def test_tests_cited_for_the_controllers_exist(doc, title, rows):
    text = _section(ROOT / "docs" / doc, title)
    if rows:
        text = "\n".join(line for line in text.splitlines() if line.startswith(tuple(f"| {r} |" for r in rows)))
        assert text.count("\n") == len(rows) - 1, "a finding row is missing"
    cited = set(re.findall(r"(?:tests/control/\w+\.py)?::(test_\w+)`|`(test_\w+)`", text))
    cited = {a or b for a, b in cited}
    assert cited, "the section cites no test"
    sources = "".join(p.read_text(encoding="utf-8") for p in (ROOT / "tests" / "control").glob("test_*.py"))
    missing = sorted(t for t in cited if f"def {t}(" not in sources)
    assert not missing, missing
