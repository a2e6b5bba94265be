"""The real mechanical federate (galloping_grid.mechanics_federate) end to end on loopback
with the grid federate (pandapower CIGRE HV) and the recorder: the broker and the three
federates as separate processes, started here and ended by pid. The quick storm of
scenarios/grid_flashover.py (12 -> 20 m/s over 30 s), cut at 40 s: the section flashes
over, the protection trips, recloses and locks out; the grid takes the circuit out; the
loadings are checked against pandapower run here, the clearances against
galloping.clearance recomputed from the modal coordinates the mechanics recorded. Then:
the section's FMUs step as the project's master does, a circuit the grid holds open never
flashes over, a bad geometry is refused at the start, a killed mechanics leaves complete
CSV files, and the scenario's --quick writes its files.
"""
import csv
import math
import os
import subprocess
import sys
import time
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pytest

if find_spec("helics") is None or find_spec("pandapower") is None:   # the grid extra
    pytest.skip("needs helics and pandapower (pip install .[grid])", allow_module_level=True)

import grid_helpers                                            # noqa: E402
from grid_helpers import assert_complete_csv                  # noqa: E402
from galloping.clearance import PhaseClearance                 # noqa: E402
from galloping_grid import interface as itf                    # noqa: E402
from galloping_grid.federate import Connection                  # noqa: E402
from galloping_grid.protection import open_intervals, read_events  # noqa: E402
from galloping_grid.run import Launcher, free_port, runner_config  # noqa: E402
from galloping_grid.section import section_geometry, section_lines  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ENV = grid_helpers.ENV
STORM = ["--wind-low", "12", "--wind-high", "20", "--rise", "30", "--fall", "0"]
STOP, DT = 40.0, 0.02
LINE, OTHER = itf.GALLOPING_CIRCUIT, itf.PARALLEL_CIRCUIT
# the protection's settings as docs/grid.md s.2 states them (clearing 0.1 s, dead time
# 1 s, one reclose, reclaim 30 s) and D_pp of 245 kV (docs/grid.md s.1 table: 0.817 m)
CLEARING, DEAD, RECLAIM, DPP = 0.1, 1.0, 30.0, 0.817


def mechanics_command(out, *extra):
    return [sys.executable, "-m", "galloping_grid.mechanics_federate", "--out", str(out),
            *STORM, *extra]


def config(out, stop=STOP, extra=(), **kw):
    conn = Connection(broker_port=free_port(), form_timeout=60.0)
    return runner_config(out, mechanics_command(out, *extra), connection=conn, stop_time=stop,
                         env=ENV, max_duration=120.0, **kw)


def columns(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: np.array([float(r[i]) if r[i] else math.nan for r in rows[1:]])
            for i, name in enumerate(rows[0])}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("flashover")
    return grid_helpers.run_to_end(config(out)), out


@pytest.fixture(scope="module")
def pandapower_loadings():
    """Loadings [%] of the CIGRE HV lines with every line in and with Line 3-4 out,
    from pandapower directly (grid_helpers)."""
    return grid_helpers.pandapower_loadings(LINE)


@pytest.mark.slow
def test_the_quick_storm_flashes_over_and_the_protection_answers_on_time(run):
    result, out = run
    assert result.ok, result.summary()
    assert result.elapsed < 60.0
    events = read_events(out / "mechanics_events.csv")
    assert read_events(out / "events.csv") == events          # the recorder got them all
    actions = [e.action for e in events]
    assert actions == ["flashover", "trip", "reclose", "flashover", "trip", "lockout"]
    f1, trip, reclose, f2, trip2, lockout = events
    assert f1.phases in ("A1-B1", "A1-C1", "B1-C1") and f1.distance == pytest.approx(DPP, abs=1e-3)
    assert f1.gap == pytest.approx(f1.distance, abs=1e-9)   # the onset: the gap crosses D_pp
    assert trip.time == pytest.approx(f1.time + CLEARING, abs=1e-9)
    assert reclose.time == pytest.approx(trip.time + DEAD, abs=1e-9) and reclose.attempts == 1
    assert reclose.time < f2.time < reclose.time + RECLAIM     # within the reclaim time
    assert trip2.time == lockout.time == pytest.approx(f2.time + CLEARING, abs=1e-9)
    assert lockout.attempts == 1


@pytest.mark.slow
def test_the_grid_takes_the_circuit_out_while_tripped_and_line_3_4_2_takes_the_flow(
        run, pandapower_loadings):
    _, out = run
    grid = columns(out / "grid.csv")
    events = read_events(out / "events.csv")
    spans = open_intervals(events, math.inf)
    base, outage = pandapower_loadings["all_in"], pandapower_loadings["3-4_out"]
    seen = {True: 0, False: 0}
    for k, t in enumerate(grid["time_s"]):
        # a command at t is applied and published at t (its row may come 1 ns later)
        is_out = any(a - 1e-8 <= t < b - 1e-8 for a, b in spans)
        assert grid[f"energised:{LINE}"][k] == (0 if is_out else 1), t
        expected = outage if is_out else base
        assert grid[f"loading_pct:{LINE}"][k] == pytest.approx(expected[LINE], abs=1e-6)
        assert grid[f"loading_pct:{OTHER}"][k] == pytest.approx(expected[OTHER], rel=1e-6)
        seen[is_out] += 1
    assert seen[True] >= 3 and seen[False] >= 3
    assert outage[OTHER] - base[OTHER] == max(outage[ln] - base[ln] for ln in base if ln != LINE)
    assert outage[OTHER] > 1.8 * base[OTHER]


@pytest.mark.slow
def test_the_clearances_are_galloping_clearance_of_the_recorded_modal_coordinates(run):
    _, out = run
    state, clear = columns(out / "mechanics_state.csv"), columns(out / "clearances.csv")
    # one row per communication point (the recorder's time is the grant, rounded to 1 ns)
    assert np.allclose(state["time_s"], clear["time_s"], rtol=0, atol=2e-9)
    section = section_geometry()
    lines = section_lines(section)
    pc = PhaseClearance(section, lines)
    names, N = section.names, lines[0].n_modes
    radius = {n: p.D / 2 for n, p in zip(names, lines)}
    worst = 0.0
    for k in range(0, len(state["time_s"]), 7):
        q_v = np.array([[state[f"{n}_q_v{j}_m"][k] for j in range(1, N + 1)] for n in names])
        q_w = np.array([[state[f"{n}_q_w{j}_m"][k] for j in range(1, N + 1)] for n in names])
        c = pc.evaluate(q_v, q_w)
        for (a, b), d in zip(c.pairs, c.distance):
            want = max(0.0, d - radius[a] - radius[b])
            worst = max(worst, abs(clear[f"{LINE}/{a}-{b}_m"][k] - want))
        for n, hgt in zip(names, c.height):
            worst = max(worst, abs(clear[f"{LINE}/{n}-E_m"][k] - (hgt - radius[n])))
    assert worst <= 1e-12
    assert np.nanmin(clear[f"{LINE}/A1-B1_m"]) < DPP or np.nanmin(clear[f"{LINE}/B1-C1_m"]) < DPP


@pytest.mark.slow
def test_no_flashover_while_the_circuit_is_open(run):
    """After the lockout the gaps keep falling below D_pp: no flashover then."""
    _, out = run
    events = read_events(out / "events.csv")
    clear = columns(out / "clearances.csv")
    t = clear["time_s"]
    short = np.min([clear[f"{LINE}/{g}_m"] for g in ("A1-B1", "A1-C1", "B1-C1")], axis=0) < DPP
    for a, b in open_intervals(events, STOP):
        assert not any(a < e.time < b for e in events if e.action == "flashover")
    assert np.sum(short & (t > events[-1].time)) > 10          # the test could fail


@pytest.mark.slow
def test_a_circuit_the_grid_holds_open_never_flashes_over(tmp_path):
    with Launcher(config(tmp_path, stop=36.0, out_of_service=[LINE]), timeout=120.0) as launcher:
        result = launcher.start().wait()
    assert result.ok, result.summary()
    assert read_events(tmp_path / "events.csv") == []
    clear = columns(tmp_path / "clearances.csv")
    assert min(np.nanmin(clear[f"{LINE}/{g}_m"]) for g in ("A1-B1", "B1-C1")) < DPP
    with open(tmp_path / "mechanics_energised.csv", newline="") as f:
        received = [r["energised"] for r in csv.DictReader(f)]
    assert received == ["0"]                                  # the grid's word, from the start


def test_the_section_steps_as_the_project_master_does(tmp_path):
    """SectionMechanics on irregular steps (an event time between two coupling steps)
    against CoSimulation.run(step=<the same steps>, **COUPLING) on the same FMUs."""
    from galloping_build import ensure_fmu
    from galloping_cosim.master import CoSimulation
    from galloping_cosim.system import COUPLING, line_values
    from galloping_grid.section import SectionMechanics, Storm, write_series

    section = section_geometry()
    lines = section_lines(section)
    wind = write_series(Storm(12.0, 20.0, 30.0, 0.0).series(6.0), tmp_path / "wind.csv")
    steps = [0.02] * 100 + [0.0037, 0.0163] + [0.02] * 40 + [1e-9, 0.02 - 1e-9] + [0.02] * 50
    times = np.cumsum(steps)
    with SectionMechanics(section, lines, wind) as mech:
        rows = []
        for t in times:
            mech.advance(float(t))
            rows.append(mech.state_row())
    names = ["wind.U"] + [f"{n}.q_{d}{k}" for n in section.names for d in "vw"
                          for k in range(1, lines[0].n_modes + 1)]
    fmus = {"wind": str(ensure_fmu("WindGust"))}
    fmus.update({n: str(ensure_fmu("GallopingLine", modes=lines[0].n_modes)) for n in section.names})
    start = {"wind": {"series_file": str(wind.resolve())}}
    start.update({n: line_values(p) for n, p in zip(section.names, lines)})
    with CoSimulation(fmus, [f"wind.U -> {n}.U" for n in section.names], start,
                      log_level="error") as system:
        r = system.run(float(times[-1]), steps, record=names, **COUPLING)
    reference = np.array([r[n] for n in names]).T[1:]
    assert np.max(np.abs(reference - np.array(rows))) <= 1e-12
    assert np.min(np.ptp(reference, axis=0)) > 1e-3           # everything moves


def test_pythonfmu_fmus_work_after_helics_is_loaded():
    """galloping_grid.federate loads libstdc++ before helics (galloping_grid.cxx_runtime);
    without that a pythonfmu FMU instantiated after helics never returns."""
    code = ("import galloping_grid.federate, helics\n"
            "from galloping_build import ensure_fmu\n"
            "from galloping_cosim.slave import Slave\n"
            "with Slave(ensure_fmu('WindGust'), {'U_mean': 7.0}) as s:\n"
            "    s.step(0.1); print(s.get('U')[0])\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ, **ENV), cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert float(done.stdout.split()[-1]) == 7.0


@pytest.mark.parametrize("phase, words", [
    (["B1", "-4", "36.5"], ["height of phase 'A1' = 37.0", "the phases cross at rest"]),
    (["C1", "-4", "8"], ["height of phase 'C1' = 8.0", "must be >=", "is below ground"]),
])
def test_an_invalid_geometry_is_refused_at_the_start(tmp_path, phase, words):
    started = time.monotonic()
    done = subprocess.run(mechanics_command(tmp_path, "--phase", *phase, "--broker-port",
                                            str(free_port())),
                          capture_output=True, text=True, timeout=60, env=dict(os.environ, **ENV))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("galloping_grid mechanics: bad input: ")
    assert all(w in lines[0] for w in words), lines[0]
    assert "Traceback" not in done.stderr and time.monotonic() - started < 30.0


@pytest.mark.slow
def test_an_invalid_geometry_ends_the_federation_without_hung_processes(tmp_path):
    with Launcher(config(tmp_path, extra=["--phase", "C1", "-4", "8"]), timeout=60.0,
                  grace=2.0) as launcher:
        result = launcher.start().wait()
        pids = launcher.pids
    assert result.returncodes["mechanics"] == 2 and result.first_failure == "mechanics"
    assert "below ground" in result.errors["mechanics"]
    assert result.elapsed < 30.0
    for name, pid in pids.items():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    assert not (tmp_path / "mechanics_state.csv").exists()    # refused before it started


@pytest.mark.slow
def test_a_killed_mechanics_leaves_complete_csv_files(tmp_path):
    with Launcher(config(tmp_path, stop=600.0), timeout=120.0, grace=10.0) as launcher:
        launcher.start()
        state = tmp_path / "mechanics_state.csv"
        deadline = time.monotonic() + 90.0
        while time.monotonic() < deadline and (not state.exists() or
                                               state.read_text().count("\n") < 300):
            time.sleep(0.1)
        launcher.processes["mechanics"].kill()
        result = launcher.wait()
    assert result.returncodes["mechanics"] == -9 and not result.ok
    for name in ("mechanics_state.csv", "mechanics_events.csv", "clearances.csv", "grid.csv",
                 "events.csv", "mechanics_wind.csv"):
        assert assert_complete_csv(tmp_path / name) >= (300 if name == "mechanics_state.csv" else 0)


@pytest.mark.slow
def test_the_scenario_quick_writes_its_files(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "scenarios" / "grid_flashover.py"),
                           "--quick", "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=150, env=dict(os.environ, **ENV), cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    for name in ("grid_flashover_clearances.png", "grid_flashover_events.png",
                 "grid_flashover_loadings.png", "grid_flashover_states.csv", "grid_flashover.json",
                 "events.csv", "grid.csv", "clearances.csv", "mechanics_state.csv", "runner.json"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert any(e.action == "flashover" for e in read_events(tmp_path / "events.csv"))
    assert "takes the flow: Line 3-4_2" in done.stdout


def test_the_launcher_runs_the_mechanics_federate_by_default(tmp_path):
    import json

    from galloping_grid.run import main as run_main

    assert run_main(["--out", str(tmp_path / "o"), "--write-runner", str(tmp_path / "r.json")]) == 0
    entries = {e["name"]: e["exec"] for e in json.loads((tmp_path / "r.json").read_text())["federates"]}
    assert " -m galloping_grid.mechanics_federate --out " in entries["mechanics"]
    assert str((tmp_path / "o").resolve()) in entries["mechanics"]
