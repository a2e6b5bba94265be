"""The GallopingLine FMU in fresh processes and in a C host: clean exits, right results.

A crash at exit (pythonfmu 0.7.0, see galloping_fmi/exit_guard.py) is a failed test.
"""
import pytest

from exit_helpers import compile_c_host, run_c_host, run_fmpy_process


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
    host, folder = c_host
    for _ in range(3):
        p = run_c_host(host, line_fmu, 40, 0.05, folder)
        assert p.returncode == 0, _describe(p)
        assert p.stdout == "value_reference_0 = 5\n", _describe(p)
