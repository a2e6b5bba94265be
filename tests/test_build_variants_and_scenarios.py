"""N-mode builds follow the variable contract; the scenarios run in a short form."""
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from galloping_build import build_fmu
from conftest import ROOT, load_script
from galloping import GallopingModel, LineParameters


@pytest.mark.parametrize("modes", [1, 3])
def test_n_mode_variant_builds_validates_and_matches_the_package(fmu_dir, modes):
    path = build_fmu("GallopingLine", fmu_dir / f"n{modes}", modes)
    assert path.name == f"GallopingLine_{modes}modes.fmu"
    assert validate_fmu(str(path)) == []
    names = {v.name for v in read_model_description(str(path)).modelVariables}
    for k in range(1, modes + 1):
        for n in (f"q_v{k}", f"q_w{k}", f"q_theta{k}", f"q_theta{k}_start", f"xi_theta{k}"):
            assert n in names
    assert f"q_v{modes + 1}" not in names
    assert {"xi_v1", "xi_v2"} <= names     # the contract's damping names exist for any N
    r = simulate_fmu(str(path), stop_time=10.0, output_interval=0.05, start_values={"U": 5.0},
                     output=[f"q_v{modes}", "tau"])
    model = GallopingModel(LineParameters(n_modes=modes))
    start = {"q_v1": 0.01, "q_w1": 0.01, **({"q_v2": 0.01, "q_w2": 0.01} if modes >= 2 else {})}
    ref = model.simulate(10.0, 0.05, U=5.0, state0=model.initial_state(start))
    np.testing.assert_allclose(r[f"q_v{modes}"], ref[f"q_v{modes}"], rtol=0, atol=1e-12)


def test_documentation_lists_every_variable_with_its_unit(line_fmu):
    with zipfile.ZipFile(line_fmu) as z:
        doc = z.read("documentation/index.html").decode()
    for v in read_model_description(str(line_fmu)).modelVariables:
        assert f"<code>{v.name}</code>" in doc
    assert "LD_PRELOAD" in doc and "calibrated" in doc and "radians" in doc


def test_build_cli_writes_the_fmu(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "GallopingLine.fmu").is_file()


def test_default_scenario_short_form(tmp_path, monkeypatch, line_fmu):
    default_run = load_script("scenarios/default_run.py")
    monkeypatch.setattr(default_run, "ensure_fmu", lambda name, modes=None: line_fmu)
    result, amps, wall = default_run.run(U=5.0, stop_time=30.0, step=0.05, out_dir=tmp_path)
    assert (tmp_path / "default_run.csv").is_file() and (tmp_path / "default_run.png").is_file()
    assert set(default_run.MODAL) <= set(amps)
    assert amps["q_v1"] > 0.0 and np.isfinite(list(amps.values())).all()
    assert result["time"][-1] == pytest.approx(30.0)
