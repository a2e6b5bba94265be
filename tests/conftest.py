"""Shared fixtures: import paths and FMUs built once per test session."""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
for p in (ROOT, ROOT / "fmu_src", ROOT / "scenarios", ROOT / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def line_fmu(fmu_dir):
    """GallopingLine.fmu (2 modes) built from the working tree for this session."""
    import build_fmu

    return build_fmu.build_galloping_line(fmu_dir, 2)
