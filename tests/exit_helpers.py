"""Helpers to run pythonfmu FMUs in fresh processes and check how those processes exit.

Used by ``tests/test_process_exit*.py``, ``tests/test_c_host.py`` and
``benchmarks/exit_crash_check.py``:

- :func:`compile_c_host` builds ``tests/c_host/fmu_host.c`` (with ``host_common.c``, the part
  it shares with the FMI 3.0 host), a small FMI 2.0 C importer;
- :func:`run_c_host` runs an FMU in that C host (a process with no Python of its own), one
  instance, in the host's legacy form;
- :func:`run_c_host_fmus` runs several FMUs in one C-host process, two instances each, with
  inputs, outputs and the FMU-state check; :func:`parse_c_host_output` reads its results;
- :func:`python_runtime_env` is the host's environment, from
  ``galloping_cosim.host_env.host_environment`` (what ``build_fmu.py --host-env`` prints);
- :func:`run_fmpy_process` runs an FMU with fmpy in a fresh Python process;
  :func:`run_fmpy_fmus_process` several FMUs, two ``FMU2Slave`` instances each, as the
  C host does (same output lines);
- :func:`build_exit_demo_fmu` builds a tiny FMU (thin slave script + model class written
  into a temporary folder, ``fmu_src/galloping_fmi`` as a project folder) whose slave
  script calls ``galloping_fmi.pythonfmu_workarounds.exit_guard.protect_process(globals())``.

Both runners print ``value_reference_0 = <value>`` (``%.17g``) with the final value of the
Real with value reference 0, so callers can check the result the same way for both hosts.
A process killed by a signal has a negative ``returncode`` (-6 for SIGABRT, -11 for
SIGSEGV), a shell would report 134 and 139.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
C_HOST_SOURCE = ROOT / "tests" / "c_host" / "fmu_host.c"
#: what fmu_host.c is compiled with: the version-independent part it shares with fmu3_host.c
C_HOST_COMMON_SOURCE = ROOT / "tests" / "c_host" / "host_common.c"
GALLOPING_FMI = ROOT / "fmu_src" / "galloping_fmi"
GUARD_ENV_VAR = "GALLOPING_DISABLE_EXIT_GUARD"
TIMEOUT_S = 180


def compile_c_host(tmp_dir) -> Path:
    """Compile the C host (``fmu_host.c`` and ``host_common.c``) with gcc; return the
    executable's path.

    Parameters
    ----------
    tmp_dir : path-like
        Folder for the executable.

    Returns
    -------
    pathlib.Path
        ``<tmp_dir>/fmu_host``.
    """
    gcc = shutil.which("gcc")
    if gcc is None:
        raise RuntimeError("gcc is needed to build tests/c_host/fmu_host.c")
    exe = Path(tmp_dir) / "fmu_host"
    subprocess.run([gcc, "-std=c99", "-O1", "-Wall", "-Wextra", "-o", str(exe), str(C_HOST_SOURCE),
                    str(C_HOST_COMMON_SOURCE), "-ldl"],
                   check=True, capture_output=True, text=True)
    return exe


def python_runtime_env() -> dict[str, str]:
    """Variables that let a C process load this interpreter's libpython and packages.

    ``galloping_cosim.host_env.host_environment()``, the same function that
    ``python build_fmu.py --host-env`` prints: ``LD_PRELOAD`` (the pythonfmu binary is
    not linked against libpython), ``PYTHONHOME`` (this interpreter's standard library)
    and ``PYTHONPATH`` (the folders of numpy, scipy and numba).
    """
    from galloping_cosim.host_env import host_environment

    return host_environment()


def read_fmu_identity(unzipped_dir) -> tuple[str, str]:
    """(modelIdentifier of CoSimulation, guid) from an unzipped FMU's modelDescription.xml."""
    root = ET.parse(Path(unzipped_dir) / "modelDescription.xml").getroot()
    cosim = root.find("CoSimulation")
    if cosim is None:
        raise ValueError("the FMU has no CoSimulation element")
    return cosim.get("modelIdentifier"), root.get("guid")


def _environment(extra_env: dict[str, str] | None) -> dict[str, str]:
    env = dict(os.environ)
    env.pop(GUARD_ENV_VAR, None)  # the guard is on unless a caller turns it off
    env.update(extra_env or {})
    return env


def run_c_host(host, fmu_path, n_steps: int, step: float, tmp_dir,
               extra_env: dict[str, str] | None = None,
               value_reference: int = 0) -> subprocess.CompletedProcess:
    """Unzip the FMU and run it in the C host; return the finished process.

    Parameters
    ----------
    host : path-like
        Executable from :func:`compile_c_host`.
    fmu_path : path-like
        The .fmu file.
    n_steps : int
        Number of ``fmi2DoStep`` calls.
    step : float
        Communication step size. [s]
    tmp_dir : path-like
        Folder in which a new sub-folder receives the unzipped FMU.
    extra_env : dict, optional
        Further environment variables (e.g. ``{"GALLOPING_DISABLE_EXIT_GUARD": "1"}``).
    value_reference : int, optional
        The Real printed at the end, as ``value_reference_<vr> = <value>``.

    Returns
    -------
    subprocess.CompletedProcess
        With text ``stdout``/``stderr`` and ``returncode``.
    """
    unzipped = unzip_fmu(fmu_path, tmp_dir)
    model_identifier, guid = read_fmu_identity(unzipped)
    env = _environment(extra_env)
    env.update(python_runtime_env())
    return subprocess.run([str(host), str(unzipped), model_identifier, guid, str(n_steps), repr(float(step)),
                           str(int(value_reference))],
                          env=env, capture_output=True, text=True, timeout=TIMEOUT_S)


def unzip_fmu(fmu_path, tmp_dir) -> Path:
    """Extract the FMU into a new sub-folder of tmp_dir; return that folder."""
    unzipped = Path(tempfile.mkdtemp(prefix=f"{Path(fmu_path).stem}_", dir=tmp_dir))
    with zipfile.ZipFile(fmu_path) as archive:
        archive.extractall(unzipped)
    return unzipped


def c_host_arguments(fmus, n_steps: int, step: float, instances: int = 2, state_at: int | None = None,
                     rerun: int | None = None, log: bool = False, lazy: bool = False) -> list[str]:
    """The C host's options (after the executable) for the new, multi-FMU form.

    Parameters
    ----------
    fmus : iterable of (unzipped folder, sets, gets)
        ``sets``: ``{name: value or (value of instance 1, value of instance 2, ...)}``,
        set after ``fmi2SetupExperiment``; ``gets``: names printed at the end.
    n_steps, step : int, float
        Communication steps (step k from k*step to (k+1)*step). [s]
    instances : int
        Instances of each FMU in the one process.
    state_at, rerun : int, optional
        The FMU-state check: after ``state_at`` steps (default n_steps // 2) run ``rerun``
        steps (default min(10, ...)) ahead, restore and re-run; -1: no check.
    log, lazy : bool
        ``loggingOn`` for every instance; ``dlopen`` with RTLD_LAZY.
    """
    args = ["--steps", str(int(n_steps)), "--step", repr(float(step)), "--instances", str(int(instances))]
    if state_at is not None:
        args += ["--state-at", str(int(state_at))]
    if rerun is not None:
        args += ["--rerun", str(int(rerun))]
    if log:
        args.append("--log")
    if lazy:
        args.append("--lazy")
    for folder, sets, gets in fmus:
        args += ["--fmu", str(folder)]
        for name, value in (sets or {}).items():
            values = value if isinstance(value, (tuple, list)) else (value,)
            args += ["--set", f"{name}=" + ",".join(repr(float(v)) for v in values)]
        if gets:
            args += ["--get", ",".join(gets)]
    return args


def run_c_host_fmus(host, fmus, n_steps: int, step: float, env: dict[str, str] | None = None,
                    extra_env: dict[str, str] | None = None, **options) -> subprocess.CompletedProcess:
    """Run several unzipped FMUs in one C-host process (see :func:`c_host_arguments`).

    ``env``: the whole environment (default: this process's, with
    :func:`python_runtime_env` and ``extra_env`` on top). Returns the finished process.
    """
    if env is None:
        env = _environment(extra_env)
        env.update(python_runtime_env())
    return subprocess.run([str(host), *c_host_arguments(fmus, n_steps, step, **options)],
                          env=env, capture_output=True, text=True, timeout=TIMEOUT_S)


_RESULT = re.compile(r"^(\w+)\.(\w+) = (\S+)$")


def parse_c_host_output(stdout: str) -> tuple[dict[tuple[str, str], float], list[str]]:
    """``({(instance, name): value}, state-check lines)`` from the C host's stdout."""
    values, state_lines = {}, []
    for line in stdout.splitlines():
        match = _RESULT.match(line)
        if match:
            values[(match.group(1), match.group(2))] = float(match.group(3))
        elif "FMUstate" in line:
            state_lines.append(line)
    return values, state_lines


_FMPY_SCRIPT = textwrap.dedent("""
    import sys
    from fmpy import read_model_description, simulate_fmu
    fmu, stop_time, step, repeat = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
    variables = read_model_description(fmu).modelVariables
    name = next(v.name for v in variables if v.valueReference == 0 and v.type == "Real")
    for _ in range(repeat):
        result = simulate_fmu(fmu, stop_time=stop_time, output_interval=step, output=[name])
        print("value_reference_0 = %.17g" % result[name][-1], flush=True)
""")


def run_fmpy_process(fmu_path, stop_time: float, step: float, repeat: int = 1,
                     extra_env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Simulate the FMU with fmpy in a fresh Python process; return the finished process.

    Parameters
    ----------
    fmu_path : path-like
        The .fmu file.
    stop_time : float
        Stop time of ``simulate_fmu``. [s]
    step : float
        ``output_interval``, the communication step. [s]
    repeat : int, optional
        Number of ``simulate_fmu`` calls in the same process (each extracts the FMU
        anew, loads another copy of its binary and instantiates once).
    extra_env : dict, optional
        Further environment variables.

    Returns
    -------
    subprocess.CompletedProcess
        Its stdout has one ``value_reference_0 = ...`` line per simulation.
    """
    return subprocess.run([sys.executable, "-c", _FMPY_SCRIPT, str(fmu_path), repr(float(stop_time)),
                           repr(float(step)), str(int(repeat))],
                          env=_environment(extra_env), capture_output=True, text=True, timeout=TIMEOUT_S)


_FMPY_FMUS_SCRIPT = textwrap.dedent("""
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    spec = json.loads(sys.argv[1])
    runs = []
    for fmu, sets, gets in spec["fmus"]:
        md = read_model_description(fmu)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        folder = extract(fmu)
        ident = md.coSimulation.modelIdentifier
        for i in range(spec["instances"]):
            s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=ident,
                          instanceName=f"{ident}_{i + 1}")
            s.instantiate()
            s.setupExperiment(startTime=0.0)
            for name, values in sets.items():
                s.setReal([vr[name]], [float(values[min(i, len(values) - 1)])])
            s.enterInitializationMode()
            s.exitInitializationMode()
            runs.append((s, f"{ident}_{i + 1}", [(g, vr[g]) for g in gets]))
    h = spec["step"]
    for k in range(spec["n_steps"]):
        for s, _, _ in runs:
            s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    print("time = %.17g" % (spec["n_steps"] * h))
    for s, name, gets in runs:
        for g, value in zip([g for g, _ in gets], s.getReal([r for _, r in gets])):
            print("%s.%s = %.17g" % (name, g, value), flush=True)
    for s, _, _ in runs:
        s.terminate()
        s.freeInstance()
""")


def run_fmpy_fmus_process(fmus, n_steps: int, step: float, instances: int = 2,
                          extra_env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run several FMUs in one fresh fmpy process, ``instances`` FMU2Slave each, in lockstep.

    ``fmus``: (.fmu path, sets, gets) as for :func:`c_host_arguments`; prints the C host's
    ``<modelIdentifier>_<i>.<name> = <%.17g>`` lines (no state check), so that
    :func:`parse_c_host_output` reads both.
    """
    spec = {"fmus": [[str(f), {k: list(v) if isinstance(v, (tuple, list)) else [v] for k, v in (sets or {}).items()},
                      list(gets)] for f, sets, gets in fmus],
            "n_steps": int(n_steps), "step": float(step), "instances": int(instances)}
    return subprocess.run([sys.executable, "-c", _FMPY_FMUS_SCRIPT, json.dumps(spec)],
                          env=_environment(extra_env), capture_output=True, text=True, timeout=TIMEOUT_S)


# --------------------------------------------------------------------------------------
# The demo FMU
# --------------------------------------------------------------------------------------

DEMO_MODEL_IDENTIFIER = "ExitDemo"

_DEMO_MODEL = textwrap.dedent('''
    """ExitDemo: output y (value reference 0) rises by the step size at every step."""
    import sys

    import numpy as np
    from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Real

    from galloping_fmi.pythonfmu_workarounds.exit_guard import last_message
    {heavy_imports}

    class ExitDemo(Fmi2Slave):
        """y(t) = t, computed with numpy so that the host must find site-packages."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            print(last_message(), file=sys.stderr)  # what the slave script's call did
            self.y = 0.0
            self.register_variable(Real("y", causality=Fmi2Causality.output,
                                        initial=Fmi2Initial.exact))

        def do_step(self, current_time, step_size):
            self.y = float({advance}(self.y, step_size))
            return True
''')

# Like the real FMU: a numba kernel and scipy loaded. They change nothing in the defects
# but make their misuse of freed memory visible (without the guard: most C-host runs and
# some fmpy processes crash at exit; with the plain numpy model almost none do).
_HEAVY_IMPORTS = textwrap.dedent('''
    import numba
    import scipy.integrate  # noqa: F401


    @numba.njit(cache=False)
    def advance(y, h):
        return y + h
''')

_DEMO_SLAVE = textwrap.dedent('''
    """Thin pythonfmu slave script of the ExitDemo FMU."""
    from galloping_fmi.pythonfmu_workarounds.exit_guard import protect_process
    protect_process(globals())  # before the class import: see galloping_fmi/pythonfmu_workarounds/exit_guard.py
    from exit_demo_model import ExitDemo
''')


def build_exit_demo_fmu(tmp_dir, with_numba: bool = True) -> Path:
    """Write the ExitDemo sources into tmp_dir and build ExitDemo.fmu there.

    The build runs in a subprocess (pythonfmu's builder imports the script and changes
    ``sys.path``), with ``fmu_src`` importable for the build-time import.

    Parameters
    ----------
    tmp_dir : path-like
        Folder for the sources and the FMU.
    with_numba : bool, optional
        Advance y with a numba kernel and load scipy, as the real FMU does (default);
        False gives a numpy-only model that starts faster.

    Returns
    -------
    pathlib.Path
        ``<tmp_dir>/ExitDemo.fmu``.
    """
    src = Path(tmp_dir) / "exit_demo_src"
    src.mkdir(parents=True, exist_ok=True)
    heavy = _HEAVY_IMPORTS if with_numba else ""
    (src / "exit_demo_model.py").write_text(
        _DEMO_MODEL.format(heavy_imports=heavy, advance="advance" if with_numba else "np.add"))
    (src / "exit_demo.py").write_text(_DEMO_SLAVE)
    dest = Path(tmp_dir) / f"{DEMO_MODEL_IDENTIFIER}.fmu"
    code = textwrap.dedent(f"""
        from pythonfmu.builder import FmuBuilder
        FmuBuilder.build_FMU({str(src / "exit_demo.py")!r}, dest={str(dest)!r},
                             project_files=[{str(src / "exit_demo_model.py")!r}, {str(GALLOPING_FMI)!r}],
                             needsExecutionTool=False, canGetAndSetFMUstate=True,
                             canSerializeFMUstate=True)
    """)
    env = _environment(None)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(GALLOPING_FMI.parent), env.get("PYTHONPATH")) if p)
    subprocess.run([sys.executable, "-c", code], cwd=src, env=env, check=True, capture_output=True,
                   text=True, timeout=TIMEOUT_S)
    return dest
