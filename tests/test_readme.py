"""The README's promises: its nomenclature agrees with each FMU's XML, its test command is
the one .ci/run runs."""
import re
from pathlib import Path

import pytest
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("fixture,heading", [("line_fmu", "GallopingLine"), ("native_line_fmu", "GallopingLine"),
                                             ("tower_fmu", "Tower"),
                                             ("wind_fmu", "WindGust")])
def test_nomenclature_table_agrees_with_the_xml(fixture, heading, request):
    text = (ROOT / "README.md").read_text()
    section = text.split(f"\n### {heading}\n", 1)[1].split("\n### ", 1)[0]
    rows = re.findall(r"^\| `([^`]+)` \| (\w+) \| (.*) \| ([^|]+) \| ([^|]*) \|$", section, re.M)
    table = {name: (causality, meaning, unit.strip(), default.strip())
             for name, causality, meaning, unit, default in rows}
    md = read_model_description(str(request.getfixturevalue(fixture)))
    assert len(table) == len(rows) == len(md.modelVariables)
    for v in md.modelVariables:
        causality, meaning, unit, default = table[v.name]
        assert causality == v.causality, v.name
        assert meaning == v.description, v.name
        assert unit == (v.unit or "-"), v.name
        if v.start is not None and v.type == "String":
            assert default == f'"{v.start}"', v.name
        elif v.start is not None:
            assert float(default) == float(v.start) or abs(float(default) / float(v.start) - 1) < 1e-5, v.name


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    command = 'python -m pip install -e ".[test]" && python -m pytest -q'
    assert command in readme and command in ci
