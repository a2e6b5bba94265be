"""Processes that load a pythonfmu FMU must exit cleanly: the exit guard, on a tiny FMU.

``galloping_fmi.pythonfmu_workarounds.exit_guard.protect_process`` counters two reference-counting defects of
pythonfmu 0.7.0's export library (see that module). These tests build a tiny FMU
(``ExitDemo``: a thin slave script that calls ``protect_process(globals())`` and imports a
small Fmi2Slave subclass written into tmp_path, which, like the real FMU, advances its
output with a numba kernel and loads scipy), run it in fresh fmpy processes and in a C
host, and require return code 0 (a crash at exit is a failure) and the right result.
With the guard off the crash is probabilistic, so that case is only reported here; it is
counted by ``benchmarks/exit_crash_check.py``.
"""
import shutil
import subprocess
import zipfile

import pytest

from exit_helpers import (DEMO_MODEL_IDENTIFIER, GUARD_ENV_VAR, build_exit_demo_fmu, compile_c_host,
                          run_c_host, run_fmpy_process)
from galloping_fmi.pythonfmu_workarounds.exit_guard import protect_process

N_STEPS, STEP = 8, 0.125  # y(1 s) = 1 exactly in binary floating point
EXPECTED = "value_reference_0 = 1\n"
HELD = "held (+2, use count 1->3)"  # held by this or the import-time call


def describe(process: subprocess.CompletedProcess) -> str:
    return f"rc={process.returncode}\nstdout:\n{process.stdout}\nstderr (tail):\n{process.stderr[-2000:]}"


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exit_demo")
    return {"fmu": build_exit_demo_fmu(folder), "host": compile_c_host(folder), "folder": folder}


@pytest.mark.slow
def test_fresh_fmpy_processes_exit_cleanly(demo):
    # 6 fresh processes; two of them simulate twice (two binary copies, two instances).
    for repeat in (1, 1, 1, 1, 2, 2):
        process = run_fmpy_process(demo["fmu"], N_STEPS * STEP, STEP, repeat=repeat)
        assert process.returncode == 0, describe(process)
        assert process.stdout == EXPECTED * repeat, describe(process)
        assert HELD in process.stderr, describe(process)  # layout check passed, hold applied
        assert "NOT" not in process.stderr and "warning" not in process.stderr, describe(process)


@pytest.mark.slow
def test_c_host_runs_exit_cleanly(demo):
    for _ in range(4):
        process = run_c_host(demo["host"], demo["fmu"], N_STEPS, STEP, demo["folder"])
        assert process.returncode == 0, describe(process)
        assert process.stdout == EXPECTED, describe(process)
        assert HELD in process.stderr, describe(process)
        assert "NOT" not in process.stderr and "warning" not in process.stderr, describe(process)


@pytest.mark.slow
def test_guard_disabled_is_reported_not_asserted(demo):
    """GALLOPING_DISABLE_EXIT_GUARD=1 turns the guard off; the outcome is only printed."""
    off = {GUARD_ENV_VAR: "1"}
    fmpy_run = run_fmpy_process(demo["fmu"], N_STEPS * STEP, STEP, extra_env=off)
    c_run = run_c_host(demo["host"], demo["fmu"], N_STEPS, STEP, demo["folder"], extra_env=off)
    for process in (fmpy_run, c_run):
        assert f"exit guard disabled by {GUARD_ENV_VAR}=1" in process.stderr, describe(process)
        assert "value_reference_0 = 1" in process.stdout, describe(process)  # results are out
    print(f"\nguard off: fmpy process rc={fmpy_run.returncode}, C host rc={c_run.returncode} "
          "(crash counts: benchmarks/exit_crash_check.py)")


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("strip") is None, reason="needs binutils' strip")
def test_layout_mismatch_applies_nothing_and_says_so(demo, tmp_path):
    """A binary without its symbol table fails the layout check: nothing is written."""
    stripped = tmp_path / f"{DEMO_MODEL_IDENTIFIER}.fmu"
    binary = f"binaries/linux64/{DEMO_MODEL_IDENTIFIER}.so"
    with zipfile.ZipFile(demo["fmu"]) as source, zipfile.ZipFile(stripped, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == binary:
                (tmp_path / "lib.so").write_bytes(data)
                subprocess.run(["strip", str(tmp_path / "lib.so")], check=True)
                data = (tmp_path / "lib.so").read_bytes()
            target.writestr(item, data)
    process = run_fmpy_process(stripped, N_STEPS * STEP, STEP)
    assert "value_reference_0 = 1" in process.stdout, describe(process)
    assert (f"PyState of {DEMO_MODEL_IDENTIFIER}.so NOT held: cannot read its ELF symbols "
            "(no .symtab (stripped binary))") in process.stderr, describe(process)
    assert "dict +1 reference" in process.stderr, describe(process)  # counter-measure 1 still on


def test_protect_process_never_raises_in_plain_python(monkeypatch):
    monkeypatch.delenv(GUARD_ENV_VAR, raising=False)
    for argument in (globals(), None, 5, {}):
        message = protect_process(argument)
        assert message.startswith("exit guard") and "\n" not in message
    monkeypatch.setenv(GUARD_ENV_VAR, "1")
    assert protect_process(globals()).startswith(f"exit guard disabled by {GUARD_ENV_VAR}=1")
