"""Property-based fuzzing of the built FMUs through fmpy's low-level API, in subprocesses.

Issue "Hardening", part "Bad input, fuzzed". ``tests/fuzz_fmu_worker.py`` drives one FMU
(GallopingLine with 2 modes, its ``--modes 1`` and ``--modes 4`` builds, Tower, WindGust)
with hypothesis-generated parameter sets, inputs and step sizes (NaN, +-inf, negative,
zero, 1e300, U up to 80 m/s ...) through ``fmpy.fmi2.FMU2Slave`` with a logger that
collects the messages. Property of every call: OK with finite outputs, or a non-OK status
(fmpy's ``FMICallException.status``) and a logged message naming the variable, its value
and the allowed range; never a crash (the worker's return code must be 0), a hang (a
timeout here), a NaN/inf output, or a Python traceback as the only message.

Each worker runs in its own process so that a crash of the host is a non-zero return code
(and the case it ran, from ``--last-case``) instead of the end of pytest.

What the fuzzing found and the FMUs now do (each once a known bug excluded here):
parameters have upper bounds (no overflow of the models); absurd but finite inputs are
refused by name and the outputs stay finite; n_quad is bounded; q_*_start are validated;
a step size of +inf, 1e300 s or anything needing more than 1e7 RK4 sub-steps is refused
by name; a NaN start time is refused; a '%' in a message no longer crashes the host.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow   # five fuzzing worker processes and two more FMU builds (~20 s)

ROOT = Path(__file__).resolve().parent.parent
WORKER = ROOT / "tests" / "fuzz_fmu_worker.py"

#: hypothesis examples per FMU (a few hundred in all) and the limit of one worker [s]
EXAMPLES = {"line_fmu": 160, "line_1mode_fmu": 80, "line_4modes_fmu": 80,
            "tower_fmu": 140, "wind_fmu": 140}
TIMEOUT_S = 240

#: recorded wind series offered to WindGust's series_file (good ones and bad ones)
SERIES_FILES = {
    "good.csv": "time [s],speed [m/s]\n0,5\n10,6\n20,4.5\n",
    "good_u.csv": "t,U,other\n-5,0\n100,12\n",
    "empty.csv": "",
    "header_only.csv": "time,speed\n",
    "no_speed.csv": "time,wind\n0,1\n1,2\n",
    "nan.csv": "time,speed\n0,5\n1,nan\n",
    "decreasing.csv": "time,speed\n0,5\n0,6\n",
    "negative.csv": "time,speed\n0,5\n1,-1\n",
    "text.csv": "time,speed\n0,five\n1,6\n",
    # a '%' in the name and in the header that the error message quotes: logged text is a
    # printf format for the importer (a crash before bdf4e09 escaped it)
    "wind_50%.csv": "time %s,speed %d\n0,5\n1,6\n",
    "%s%n.csv": "time,speed\n0,5\n1,-1\n",
}


@pytest.fixture(scope="module")
def line_1mode_fmu(fmu_dir):
    """GallopingLine_1modes.fmu (``build_fmu.py --modes 1``)."""
    from galloping_build import build_fmu

    return build_fmu("GallopingLine", fmu_dir, modes=1)


@pytest.fixture(scope="module")
def line_4modes_fmu(fmu_dir):
    """GallopingLine_4modes.fmu (``build_fmu.py --modes 4``)."""
    from galloping_build import build_fmu

    return build_fmu("GallopingLine", fmu_dir, modes=4)


@pytest.fixture(scope="module")
def series_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz_series")
    for name, text in SERIES_FILES.items():
        (folder / name).write_text(text)
    (folder / "binary.csv").write_bytes(b"\xff\xfe\x00\x01time,speed")
    return folder


@pytest.mark.parametrize("fixture,kind", [
    ("line_fmu", "line"), ("line_1mode_fmu", "line"), ("line_4modes_fmu", "line"),
    ("tower_fmu", "tower"), ("wind_fmu", "wind")])
def test_fmu_fuzzed_through_fmpy(request, tmp_path, series_dir, fixture, kind):
    fmu = request.getfixturevalue(fixture)
    last_case = tmp_path / "last_case.txt"
    command = [sys.executable, str(WORKER), "--kind", kind, "--fmu", str(fmu),
               "--examples", str(EXAMPLES[fixture]), "--series-dir", str(series_dir),
               "--last-case", str(last_case)]
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    try:
        run = subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT_S,
                             cwd=tmp_path, env=env)
    except subprocess.TimeoutExpired as err:
        case = last_case.read_text() if last_case.exists() else "?"
        pytest.fail(f"{fmu.name}: the worker hung (> {TIMEOUT_S} s); last case: {case}\n"
                    f"{(err.stdout or b'')[-3000:]!r}")
    stats_lines = [line for line in run.stdout.splitlines() if line.startswith("STATS ")]
    stats = json.loads(stats_lines[-1][6:]) if stats_lines else {}
    print(f"\n{fmu.name}: {json.dumps(stats, sort_keys=True)}")
    if run.returncode != 0:
        case = last_case.read_text() if last_case.exists() else "?"
        pytest.fail(f"{fmu.name}: worker returned {run.returncode} "
                    f"({'crashed' if run.returncode < 0 else 'property failed'}); "
                    f"last case: {case}\n--- stdout ---\n{run.stdout[-6000:]}"
                    f"\n--- stderr ---\n{run.stderr[-4000:]}")
    n = EXAMPLES[fixture]
    tried = stats.get("initialised and stepped", 0) + sum(
        v for k, v in stats.items() if k.startswith("rejected"))
    assert tried >= n, f"only {tried} of {n} examples ran: {stats}"
    # enough of them initialise and step (the others are rejected by name, as they must)
    assert stats.get("initialised and stepped", 0) >= n // 4 and stats.get("step ok", 0) > 0
