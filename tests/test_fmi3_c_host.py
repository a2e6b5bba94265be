"""FMI 3.0 from a plain C importer: tests/c_host/fmu3_host.c (no Python in the process,
an EMPTY environment) runs the native FMUs' FMI 3.0 forms (``python build_fmu.py
--fmi3``, docs/fmi3.md), two instances each in one process with the FMU-state check, and
gets fmpy's numbers to the last bit; the FMI 2.0 twin in tests/c_host/fmu_host.c prints
the same numbers as the FMI 3.0 FMU in fmu3_host.c.

The expected values come from fmpy (``simulate_fmu``) or from the FMI 2.0 twin through the
other C host, never from fmu3_host.c itself. The step is 1/16 s: fmpy's communication
points are k h and its step sizes (k + 1) h - k h, which equal h only when h is a binary
fraction (with h = 0.05 they differ from h in the last bit, and so do the results).
"""
import re
import shutil
import subprocess
import textwrap
from pathlib import Path

import pytest
from fmpy import read_model_description, simulate_fmu

from exit_helpers import c_host_arguments, compile_c_host, parse_c_host_output, run_c_host_fmus, unzip_fmu

ROOT = Path(__file__).resolve().parent.parent
HOST_SOURCES = [ROOT / "tests" / "c_host" / f for f in ("fmu3_host.c", "fmu3_model_description.c", "host_common.c")]
H = 0.0625          # communication step [s], a binary fraction (see the module docstring)
N_STEPS = 40        # 2.5 s; the state check at step 20, 10 steps re-run
TIMEOUT_S = 120

#: per FMU: start values (instance 1, instance 2) and the Float64 outputs compared
CASES = {
    "GallopingLineNative": ({"U": (8.0, 6.0), "q_v1_start": 0.2}, ["q_v1", "q_w1", "tau", "FA_y", "T_A"]),
    "TowerNative": ({"F1_y": (2000.0, -1500.0)}, ["u", "v", "w"]),
    "WindGustNative": ({"turbulence_intensity": (0.1, 0.2)}, ["U"]),
}


# -- fixtures --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def host(tmp_path_factory):
    """fmu3_host (tests/c_host/fmu3_host.c, fmu3_model_description.c, host_common.c)
    compiled with gcc -std=c99 -O1 -Wall -Wextra: no warning."""
    gcc = shutil.which("gcc")
    assert gcc is not None, "gcc is needed to build tests/c_host/fmu3_host.c"
    exe = tmp_path_factory.mktemp("fmu3_host") / "fmu3_host"
    p = subprocess.run([gcc, "-std=c99", "-O1", "-Wall", "-Wextra", "-o", str(exe), *map(str, HOST_SOURCES), "-ldl"],
                       capture_output=True, text=True, timeout=TIMEOUT_S)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    return exe


@pytest.fixture(scope="module")
def fmi3_fmus(fmu_dir):
    """The three FMI 3.0 FMUs in the session's folder (built once per session)."""
    from galloping_build import ensure

    return {name: ensure(name, None, fmu_dir, fmi_version=3) for name in CASES}


@pytest.fixture(scope="module")
def unzipped(fmi3_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmi3_unzipped")
    return {name: unzip_fmu(path, folder) for name, path in fmi3_fmus.items()}


# -- running the host ------------------------------------------------------------------------
def run_host(host, *args):
    """fmu3_host with an empty environment (no PATH, no PYTHONHOME, no LD_PRELOAD)."""
    return subprocess.run([str(Path(host).resolve()), *map(str, args)], env={}, capture_output=True,
                          text=True, timeout=TIMEOUT_S)


_VALUE = re.compile(r"^(\w+)\.(\w+)(?:\[(\d+)\])? = (\S+)$")


def parse(stdout):
    """``({(instance, name): value}, {(instance, array): [elements]}, state-check lines)``."""
    values, arrays, state_lines = {}, {}, []
    for line in stdout.splitlines():
        match = _VALUE.match(line)
        if match and match.group(3):
            elements = arrays.setdefault((match.group(1), match.group(2)), [])
            assert int(match.group(3)) == len(elements) + 1, line
            elements.append(float(match.group(4)))
        elif match:
            values[(match.group(1), match.group(2))] = float(match.group(4))
        elif "FMUState" in line:
            state_lines.append(line)
    return values, arrays, state_lines


def assert_state_checks(state_lines, instances=2):
    """One fmi3SetFMUState and one fmi3DeserializeFMUState line per instance, all bit-identical."""
    assert len(state_lines) == 2 * instances, state_lines
    assert all("re-run bit-identical" in line for line in state_lines), state_lines
    assert sum("fmi3DeserializeFMUState" in line for line in state_lines) == instances


def instance_values(sets, i):
    return {k: v[i] if isinstance(v, tuple) else v for k, v in sets.items()}


# -- a. two instances, state check, fmpy's numbers ------------------------------------------
@pytest.mark.parametrize("name", list(CASES))
def test_two_instances_with_an_empty_environment_give_fmpys_numbers(host, unzipped, fmi3_fmus, name):
    sets, gets = CASES[name]
    p = run_host(host, *c_host_arguments([(unzipped[name], sets, gets)], N_STEPS, H))
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    values, _, state_lines = parse(p.stdout)
    assert_state_checks(state_lines)
    assert f"time = {N_STEPS * H!r}" in p.stdout.splitlines()
    compared = 0
    for i in (0, 1):
        r = simulate_fmu(str(fmi3_fmus[name]), stop_time=N_STEPS * H, output_interval=H,
                         start_values=instance_values(sets, i), output=gets)
        assert len(r) == N_STEPS + 1 and r["time"][-1] == N_STEPS * H   # the same communication points
        for g in gets:
            assert values[(f"{name}_{i + 1}", g)] == float(r[g][-1]), (i, g)
            compared += 1
    assert compared == 2 * len(gets)
    # the instances are independent: their own start values give their own numbers
    first = [values[(f"{name}_1", g)] for g in gets]
    assert first != [values[(f"{name}_2", g)] for g in gets]
    assert any(v != 0.0 for v in first)


# -- b. an array output ----------------------------------------------------------------------
def test_get_array_gives_the_scalars_of_the_array(host, unzipped, fmi3_fmus):
    name = "GallopingLineNative"
    md = read_model_description(str(fmi3_fmus[name]))
    n = {v.name: int(v.dimensions[0].start) for v in md.modelVariables if v.dimensions}["q_v"]
    scalars = [f"q_v{k}" for k in range(1, n + 1)] + [f"q_w{k}" for k in range(1, n + 1)]
    assert {v.name for v in md.modelVariables} >= set(scalars)
    args = c_host_arguments([(unzipped[name], CASES[name][0], scalars)], N_STEPS, H, lazy=True)
    p = run_host(host, *args, "--get-array", "q_v", "--get-array", "q_w")
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    values, arrays, state_lines = parse(p.stdout)
    assert_state_checks(state_lines)
    assert all(f"x {4 * n} values" in line for line in state_lines)   # the arrays are checked too
    for i in (1, 2):
        instance = f"{name}_{i}"
        for array in ("q_v", "q_w"):
            assert arrays[(instance, array)] == [values[(instance, f"{array}{k}")] for k in range(1, n + 1)]
    assert arrays[(f"{name}_1", "q_v")] != arrays[(f"{name}_2", "q_v")]


# -- c. a parameter out of its range ---------------------------------------------------------
def test_bad_parameter_fails_exit_initialization_mode_with_the_fmus_message(host, unzipped):
    name = "GallopingLineNative"
    p = run_host(host, "--fmu", unzipped[name], "--set", "H=-1", "--get", "q_v1", "--log")
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert "fmi3ExitInitializationMode returned fmi3Error" in p.stderr
    message = next(line for line in p.stderr.splitlines() if line.startswith(f"[{name}_1] fmi3Error"))
    assert "H = -1.0" in message and "fmi3ExitInitializationMode" in message, p.stderr
    assert "time =" not in p.stdout


# -- d. the FMI 2.0 twin in the FMI 2.0 host -------------------------------------------------
def test_fmi2_twin_in_fmu_host_prints_the_fmi3_fmus_numbers(host, unzipped, native_line_fmu, tmp_path):
    name = "GallopingLineNative"
    sets, gets = CASES[name][0], CASES[name][1] + ["q_theta1", "vA_dot"]
    h, n_steps = 0.05, 60     # both hosts step k h -> k h + h
    fmu2_host = compile_c_host(tmp_path)
    p2 = run_c_host_fmus(fmu2_host.resolve(), [(unzip_fmu(native_line_fmu, tmp_path), sets, gets)], n_steps, h,
                         env={})
    assert p2.returncode == 0, (p2.returncode, p2.stderr[-2000:])
    p3 = run_host(host, *c_host_arguments([(unzipped[name], sets, gets)], n_steps, h))
    assert p3.returncode == 0, (p3.returncode, p3.stderr[-2000:])
    values2, state_lines2 = parse_c_host_output(p2.stdout)
    values3, _, state_lines3 = parse(p3.stdout)
    assert len(values3) == 2 * len(gets) and values3 == values2
    assert len(state_lines2) == 4 and all("bit-identical" in line for line in state_lines2)
    assert_state_checks(state_lines3)
    assert values3[(f"{name}_1", "q_v1")] != values3[(f"{name}_2", "q_v1")]


# -- the return codes of what goes wrong before any step -----------------------------------
def test_an_fmi2_fmu_is_refused_by_name_of_its_version(host, native_line_fmu, tmp_path):
    p = run_host(host, "--fmu", unzip_fmu(native_line_fmu, tmp_path), "--get", "q_v1")
    assert p.returncode == 1 and "fmiVersion '2.0' is not 3.x" in p.stderr, p.stderr


def test_a_missing_binary_is_return_code_3(host, unzipped, tmp_path):
    folder = tmp_path / "no_binary"
    shutil.copytree(unzipped["WindGustNative"], folder)
    shutil.rmtree(folder / "binaries")
    p = run_host(host, "--fmu", folder, "--get", "U")
    assert p.returncode == 3 and "cannot load" in p.stderr and "x86_64-linux/WindGustNative.so" in p.stderr


# -- fmi3DoStep's flags: a stand-in FMU that reports them wrong on request ----------------
_STUB_C = textwrap.dedent("""
    /* FlagStub: time is the only output; "mode" (vr 0) picks which fmi3DoStep flag is
     * wrong: 0 none, 1 terminateSimulation, 2 earlyReturn, 3 lastSuccessfulTime. */
    #include <stdbool.h>
    #include <stddef.h>
    #include <stdint.h>
    #include <stdlib.h>
    typedef struct { double t, mode; } Stub;
    const char *fmi3GetVersion(void) { return "3.0"; }
    void *fmi3InstantiateCoSimulation(const char *n, const char *tok, const char *res, bool vis, bool log,
                                      bool ev, bool early, const uint32_t *req, size_t nreq, void *env,
                                      void *logger, void *update) { return calloc(1, sizeof(Stub)); }
    int fmi3EnterInitializationMode(void *c, bool td, double tol, double t0, bool sd, double t1) {
        ((Stub *)c)->t = t0; return 0; }
    int fmi3ExitInitializationMode(void *c) { return 0; }
    int fmi3SetFloat64(void *c, const uint32_t *vr, size_t nvr, const double *v, size_t nv) {
        if (nvr == 1 && vr[0] == 0) ((Stub *)c)->mode = v[0]; return 0; }
    int fmi3GetFloat64(void *c, const uint32_t *vr, size_t nvr, double *v, size_t nv) {
        size_t i; for (i = 0; i < nv; i++) v[i] = ((Stub *)c)->t; return 0; }
    int fmi3DoStep(void *c, double t, double h, bool no_set, bool *event, bool *term, bool *early,
                   double *last) {
        Stub *s = (Stub *)c;
        s->t = t + h; *event = false; *term = s->mode == 1; *early = s->mode == 2;
        *last = s->mode == 3 ? t : t + h; return 0; }
    int fmi3Terminate(void *c) { return 0; }
    void fmi3FreeInstance(void *c) { free(c); }
""")

_STUB_XML = textwrap.dedent("""\
    <?xml version="1.0" encoding="UTF-8"?>
    <fmiModelDescription fmiVersion="3.0" modelName="FlagStub" instantiationToken="{flag-stub}">
      <CoSimulation modelIdentifier="FlagStub"/>
      <ModelVariables>
        <Float64 name="time" valueReference="1" causality="independent" variability="continuous"/>
        <Float64 name="mode" valueReference="0" causality="parameter" variability="fixed" start="0"/>
      </ModelVariables>
    </fmiModelDescription>
""")


@pytest.fixture(scope="module")
def flag_stub(tmp_path_factory):
    folder = tmp_path_factory.mktemp("flag_stub")
    (folder / "binaries" / "x86_64-linux").mkdir(parents=True)
    (folder / "modelDescription.xml").write_text(_STUB_XML)
    (folder / "stub.c").write_text(_STUB_C)
    subprocess.run(["gcc", "-std=c99", "-shared", "-fPIC", "-o", str(folder / "binaries" / "x86_64-linux" /
                                                                    "FlagStub.so"), str(folder / "stub.c")],
                   check=True, capture_output=True, text=True, timeout=TIMEOUT_S)
    return folder


@pytest.mark.parametrize("mode, words", [(1, "terminateSimulation = true"), (2, "earlyReturn = true"),
                                         (3, "lastSuccessfulTime = 0 s (a completed step: false, false, 0.0625 s)")])
def test_do_step_flags_of_an_unfinished_step_are_return_code_2(host, flag_stub, mode, words):
    common = ("--fmu", flag_stub, "--get", "time", "--steps", 20, "--step", 0.0625, "--state-at", -1)
    p = run_host(host, *common, "--set", "mode=0")
    assert p.returncode == 0, p.stderr
    assert parse(p.stdout)[0] == {("FlagStub_1", "time"): 1.25, ("FlagStub_2", "time"): 1.25}
    p = run_host(host, *common, "--set", f"mode={mode}")
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "FlagStub_1: fmi3DoStep(t = 0 s" in p.stderr and words in p.stderr, p.stderr
    assert "time =" not in p.stdout
