"""The docs stay true: every actuator parameter is documented, every cited test exists."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from hydroarm.actuators import ArmActuators

ROOT = Path(__file__).resolve().parents[2]


def _section(path: Path, title: str) -> str:
    text = path.read_text(encoding="utf-8")
    start = text.index(f"\n## {title}")
    nxt = text.find("\n## ", start + 1)
    return text[start : nxt if nxt >= 0 else len(text)]


def test_every_actuator_parameter_is_in_parameters_md():
    doc = _section(ROOT / "docs" / "parameters.md", "Actuators")
    acts = ArmActuators.paper()
    missing = []
    for comp in dataclasses.fields(acts):
        value = getattr(acts, comp.name)
        names = [f.name for f in dataclasses.fields(value)] if dataclasses.is_dataclass(value) else [comp.name]
        missing += [f"{comp.name}.{n}" for n in names if f"`{n}`" not in doc]
    assert not missing, f"undocumented in docs/parameters.md ## Actuators: {missing}"


@pytest.mark.parametrize("doc", ["parameters.md", "paper-notes.md"])
def test_tests_cited_in_the_actuator_sections_exist(doc):
    text = _section(ROOT / "docs" / doc, "Actuators")
    cited = set(re.findall(r"`(?:tests/actuators/\w+\.py::)?(test_\w+)`", text))
    assert cited, "the section cites no test"
    sources = "".join(p.read_text(encoding="utf-8") for p in (ROOT / "tests" / "actuators").glob("test_*.py"))
    missing = sorted(t for t in cited if f"def {t}(" not in sources)
    assert not missing, missing
