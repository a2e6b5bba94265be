"""The fmpy work-arounds (galloping_cosim.fmpy_workarounds) act only on the fmpy version
they were written for: on another version nothing is patched silently (a warning says
what is skipped), and a result layout other than fmpy 0.3.32's is refused, not re-stamped.

Fast: no FMU is built; fmpy's simulate_ssp is replaced by stand-ins where a run is needed,
and the fmpy version is monkeypatched.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import fmpy.ssp.simulation as simulation

import galloping_cosim
from galloping_cosim import fmpy_workarounds
from galloping_cosim.fmpy_workarounds import FmpyWorkaroundWarning
from galloping_cosim.fmpy_workarounds.ssp_steps import step_end_times, stop_time_for
from galloping_cosim.fmpy_workarounds.step_reporter import located_failures
from galloping_cosim.ssp import SspRunError, fmpy_runner, run_ssp_fmpy

ROOT = Path(__file__).resolve().parent.parent
OTHER = "0.3.99"  # any fmpy version the work-arounds were not written for


@pytest.fixture
def other_fmpy(monkeypatch):
    """The work-arounds see an fmpy version other than the one they were written for."""
    monkeypatch.setattr(fmpy_workarounds, "fmpy_version", lambda: OTHER)


def _failing_component(name="towerA"):
    """Something fmpy 0.3.32's do_step accepts and whose FMU refuses its step."""
    def refuse(currentCommunicationPoint, communicationStepSize):
        raise RuntimeError("fmi2DoStep failed with status 2 (discard)")
    return SimpleNamespace(name=name, connectors=[], fmu=SimpleNamespace(doStep=refuse))


def test_written_for_is_the_pinned_fmpy():
    """WRITTEN_FOR, the pin in pyproject.toml and the installed fmpy are one version: a
    bump of the pin must come with a review of the work-arounds."""
    pins = re.findall(r'"fmpy==([^"]+)"', (ROOT / "pyproject.toml").read_text())
    assert pins == [fmpy_workarounds.WRITTEN_FOR]
    assert fmpy_workarounds.fmpy_version() == pins[0]
    assert fmpy_workarounds.applies()


def test_gate_warns_and_refuses_on_another_version(other_fmpy):
    assert not fmpy_workarounds.applies()
    expected = rf"written for fmpy 0\.3\.32, this is fmpy {OTHER}"
    with pytest.warns(FmpyWorkaroundWarning, match=expected):
        assert fmpy_workarounds.gate("step_reporter", "nothing is patched") is False


def test_step_reporter_patches_and_restores_on_the_written_for_version():
    original = simulation.do_step
    with warnings.catch_warnings():
        warnings.simplefilter("error", FmpyWorkaroundWarning)
        with pytest.raises(RuntimeError, match="discard"):
            with located_failures() as failure:
                assert simulation.do_step is not original  # patched while the block runs
                simulation.do_step(_failing_component("line2"), 1.25, 0.01)
    assert failure == {"component": "line2", "time": 1.25}
    assert simulation.do_step is original  # restored, also after the exception


def test_step_reporter_does_not_patch_another_version(other_fmpy):
    original = simulation.do_step
    with pytest.warns(FmpyWorkaroundWarning, match="do_step is not patched"):
        with pytest.raises(RuntimeError, match="discard"):
            with located_failures() as failure:
                assert simulation.do_step is original
                simulation.do_step(_failing_component(), 1.25, 0.01)
    assert failure == {}
    assert simulation.do_step is original


def test_step_reporter_does_not_patch_an_unknown_do_step(monkeypatch):
    """fmpy 0.3.32 by its number but with another do_step: warned, not wrapped."""
    def do_step(component, time):
        raise AssertionError("not called")
    monkeypatch.setattr(simulation, "do_step", do_step)
    with pytest.warns(FmpyWorkaroundWarning, match="takes \\('component', 'time'\\)"):
        with located_failures() as failure:
            assert simulation.do_step is do_step
    assert failure == {}


def _rows(times):
    return np.array([(t, 0.0) for t in times], dtype=[("time", float), ("a.x", float)])


def test_steps_layout_of_the_written_for_version():
    # 0.3.32's loop: rows stamped at the start of each step, time accumulated by +=
    assert stop_time_for(4, 0.25) == 0.875
    t, times = 0.0, []
    while t < stop_time_for(4, 0.1):
        times.append(t)
        t += 0.1
    assert len(times) == 4
    with warnings.catch_warnings():
        warnings.simplefilter("error", FmpyWorkaroundWarning)
        got = step_end_times(_rows(times), 4, 0.1)
    np.testing.assert_allclose(got, [0.1, 0.2, 0.3, 0.4], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="n_steps = 0"):
        stop_time_for(0, 0.1)


@pytest.mark.parametrize("times", [[0.1, 0.2, 0.3, 0.4],         # stamped at the step end
                                   [0.0, 0.1, 0.2, 0.3, 0.4],    # one row more (t = 0 too)
                                   [0.0, 0.1, 0.2]])             # one step fewer
def test_steps_refuse_another_layout(times):
    with pytest.raises(RuntimeError, match="does not re-stamp"):
        step_end_times(_rows(times), 4, 0.1)


def test_steps_on_another_version_warn_and_check(other_fmpy):
    with pytest.warns(FmpyWorkaroundWarning, match="checked against fmpy 0.3.32's layout"):
        got = step_end_times(_rows([0.0, 0.1]), 2, 0.1)
    assert list(got) == [0.1, 0.2]
    with pytest.warns(FmpyWorkaroundWarning), pytest.raises(RuntimeError, match=f"fmpy {OTHER}'s"):
        step_end_times(_rows([0.1, 0.2]), 2, 0.1)


@pytest.fixture
def fake_simulate_ssp(monkeypatch):
    """run_ssp_fmpy around a stand-in for simulate_ssp: steps one failing component when
    ``refuse`` is set, else returns 0.3.32's layout (or ``times``); records what it saw."""
    seen = {}
    settings = {"refuse": False, "times": None}

    def simulate_ssp(path, start_time, stop_time, step_size, parameter_set):
        seen["do_step"] = simulation.do_step
        seen["stop_time"] = stop_time
        if settings["refuse"]:
            simulation.do_step(_failing_component("line"), 0.5, step_size)
        n = int(np.ceil(stop_time / step_size))
        times = settings["times"] if settings["times"] is not None else np.arange(n) * step_size
        return _rows(times)

    monkeypatch.setattr(simulation, "simulate_ssp", simulate_ssp)
    monkeypatch.setattr(fmpy_runner, "fmpy_parameter_set", lambda path: None)
    return seen, settings


def test_run_ssp_fmpy_on_the_written_for_version_names_the_failing_step(fake_simulate_ssp):
    seen, settings = fake_simulate_ssp
    got = run_ssp_fmpy("System.ssp", 0.3, 0.1, record=["a.x"], warn=False)
    assert seen["stop_time"] == pytest.approx(0.25)
    np.testing.assert_allclose(got["time"], [0.1, 0.2, 0.3], rtol=0, atol=1e-15)
    settings["refuse"] = True
    with pytest.raises(SspRunError, match="stopped System.ssp in line's doStep at t = 0.5 s"):
        run_ssp_fmpy("System.ssp", 0.3, 0.1, record=["a.x"], warn=False)


def test_run_ssp_fmpy_on_another_version_patches_nothing(fake_simulate_ssp, other_fmpy):
    seen, settings = fake_simulate_ssp
    original = simulation.do_step
    with pytest.warns(FmpyWorkaroundWarning) as caught:
        got = run_ssp_fmpy("System.ssp", 0.3, 0.1, record=["a.x"], warn=False)
    assert seen["do_step"] is original
    assert {str(w.message).split(" was written")[0] for w in caught} == {
        "galloping_cosim.fmpy_workarounds.step_reporter",
        "galloping_cosim.fmpy_workarounds.ssp_steps"}
    np.testing.assert_allclose(got["time"], [0.1, 0.2, 0.3], rtol=0, atol=1e-15)
    settings["refuse"] = True
    with pytest.warns(FmpyWorkaroundWarning), pytest.raises(SspRunError) as stopped:
        run_ssp_fmpy("System.ssp", 0.3, 0.1, record=["a.x"], warn=False)
    assert "stopped System.ssp: " in str(stopped.value)  # no component, no time: not located
    settings["refuse"], settings["times"] = False, [0.1, 0.2, 0.3]  # a changed layout
    with pytest.warns(FmpyWorkaroundWarning), pytest.raises(RuntimeError, match="re-stamp"):
        run_ssp_fmpy("System.ssp", 0.3, 0.1, record=["a.x"], warn=False)


def test_libcosim_child_is_a_module_with_a_usage_message(tmp_path):
    """The child program of run_ssp_libcosim is a real module: without a job it says how
    to call it; with a job naming a missing package it writes the error file (rc 3)."""
    env = dict(os.environ)
    here = str(Path(galloping_cosim.__file__).resolve().parents[1])
    env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    done = subprocess.run([sys.executable, "-m", "galloping_cosim.ssp.libcosim_child"],
                          capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 1
    assert "usage: python -m galloping_cosim.ssp.libcosim_child" in done.stderr
    job = {"ssp": str(tmp_path / "missing.ssp"), "stop_time": 1.0, "step": 0.1, "record": [],
           "rows": str(tmp_path / "rows.npy"), "error": str(tmp_path / "error.json")}
    (tmp_path / "job.json").write_text(json.dumps(job))
    done = subprocess.run([sys.executable, "-m", "galloping_cosim.ssp.libcosim_child",
                           str(tmp_path / "job.json")], capture_output=True, text=True,
                          env=env, timeout=60)
    assert done.returncode == 3, done.stdout + done.stderr
    error = json.loads((tmp_path / "error.json").read_text())
    assert error["type"] == "SspRunError" and "could not load missing.ssp" in error["message"]
    assert not (tmp_path / "rows.npy").exists()
