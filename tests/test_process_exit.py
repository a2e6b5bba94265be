"""The project's FMUs in fresh processes and in a C host: clean exits, right results.

A crash at exit (pythonfmu 0.7.0, see galloping_fmi/pythonfmu_workarounds/exit_guard.py) is a failed test.
"""
import pytest
from fmpy import read_model_description

from exit_helpers import (compile_c_host, parse_c_host_output, run_c_host, run_c_host_fmus, run_fmpy_fmus_process,
                          run_fmpy_process, unzip_fmu)
from galloping import GallopingModel, LineParameters

pytestmark = pytest.mark.slow   # fresh fmpy processes and C hosts that load the FMUs (~20 s)


def _describe(p):
    return f"rc={p.returncode}\nstdout:\n{p.stdout}\nstderr (tail):\n{p.stderr[-3000:]}"


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    folder = tmp_path_factory.mktemp("c_host")
    return compile_c_host(folder), folder


def test_fresh_fmpy_processes_exit_cleanly(line_fmu):
    # value reference 0 is the input U (default 5 m/s); two processes simulate twice each
    for repeat in (1, 1, 2, 2):
        p = run_fmpy_process(line_fmu, 2.0, 0.05, repeat=repeat)
        assert p.returncode == 0, _describe(p)
        assert p.stdout == "value_reference_0 = 5\n" * repeat, _describe(p)


def test_c_host_runs_the_fmu_and_exits_cleanly(line_fmu, c_host):
    """40 steps of 0.05 s from C: q_v1 equals the package's, and the host exits with 0."""
    host, folder = c_host
    vr = next(v.valueReference for v in read_model_description(str(line_fmu)).modelVariables
              if v.name == "q_v1")
    model = GallopingModel(LineParameters())
    ref = model.simulate(2.0, 0.05, U=5.0, state0=model.initial_state(
        {"q_v1": 0.01, "q_v2": 0.01, "q_w1": 0.01, "q_w2": 0.01}))["q_v1"][-1]
    for _ in range(3):
        p = run_c_host(host, line_fmu, 40, 0.05, folder, value_reference=vr)
        assert p.returncode == 0, _describe(p)
        name, value = p.stdout.strip().split(" = ")
        assert name == f"value_reference_{vr}", _describe(p)
        assert float(value) == pytest.approx(ref, rel=1e-12), _describe(p)


def test_every_fmu_twice_in_c_hosts_and_fmpy_processes_exits_cleanly(line_fmu, tower_fmu, wind_fmu, c_host):
    """All three FMUs, two instances each, in one process: 3 C-host runs (with the state
    check) and 2 fresh fmpy processes, every one with return code 0 and the same values."""
    host, folder = c_host
    spec = [(line_fmu, {"U": (5.0, 8.0)}, ["q_v1", "tau"]), (tower_fmu, {"F1_y": (-1400.0, -1500.0)}, ["v"]),
            (wind_fmu, {"U_mean": (6.0, 7.0)}, ["U"])]
    unzipped = [(unzip_fmu(f, folder), sets, gets) for f, sets, gets in spec]
    results = []
    for _ in range(3):
        p = run_c_host_fmus(host, unzipped, 20, 0.05)
        assert p.returncode == 0, _describe(p)
        values, state_lines = parse_c_host_output(p.stdout)
        assert len(state_lines) == 12 and all(s.endswith("bit-identical") for s in state_lines), _describe(p)
        results.append(values)
    for _ in range(2):
        p = run_fmpy_fmus_process(spec, 20, 0.05)
        assert p.returncode == 0, _describe(p)
        results.append(parse_c_host_output(p.stdout)[0])
    assert len(results[0]) == 8 and all(r == results[0] for r in results), results
