"""The HELICS federation of galloping_grid end to end on loopback: the broker, the grid
(pandapower CIGRE HV), the recorder and a stand-in mechanics (tests/grid_mechanics_standin.py)
as separate processes, all started by the test and ended by pid. The known answer is the
stand-in's prescribed clearance (flashover, trip, reclose, flashover, lockout, docs/grid.md
s.2); the loadings are checked against pandapower run directly here. Then the faults: no
broker, a federate that does not join, one that is killed, one that leaves early.
"""
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from importlib.util import find_spec

import pytest

if find_spec("helics") is None or find_spec("pandapower") is None:   # the grid extra
    pytest.skip("needs helics and pandapower (pip install .[grid])", allow_module_level=True)

import grid_helpers                                            # noqa: E402
from grid_helpers import assert_complete_csv                  # noqa: E402
from galloping.parameters import ParameterError              # noqa: E402
from galloping_grid import interface as itf                 # noqa: E402
from galloping_grid.federate import Connection               # noqa: E402
from galloping_grid.flashover import FlashoverDistances      # noqa: E402
from galloping_grid.protection import Event, read_events     # noqa: E402
from galloping_grid.run import (Launcher, broker_executable, free_port,  # noqa: E402
                                runner_config, write_runner)
from galloping_grid.run import main as run_main                # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
STANDIN = ROOT / "tests" / "grid_mechanics_standin.py"
ENV = grid_helpers.ENV
STOP, DT = 5.0, 0.02
# the known answer: the A1-B1 gap 1.5 + sin(pi t) first falls below D_pp at t1
DPP = FlashoverDistances(Us=245.0).D_pp
T1 = 1.0 + math.asin(1.5 - DPP) / math.pi
T_TRIP, T_RECLOSE, T_LOCKOUT = T1 + 0.1, T1 + 1.1, T1 + 2.1
LINE, OTHER = itf.GALLOPING_CIRCUIT, itf.PARALLEL_CIRCUIT


def config(out, stop=STOP, **kw):
    conn = Connection(broker_port=free_port(), form_timeout=60.0)
    mech = [sys.executable, str(STANDIN), "--out", str(out), "--mechanics-step", str(DT)]
    return runner_config(out, mech, connection=conn, stop_time=stop, env=ENV,
                         max_duration=120.0, **kw)


def read_table(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# -- the contract, without processes ---------------------------------------------------------
def test_the_layout_names_every_key_once_with_its_type_and_unit():
    lay = itf.Layout()
    pubs = lay.publications(itf.MECHANICS) + lay.publications(itf.GRID)
    names = [k.name for k in pubs]
    assert len(names) == len(set(names)) == 6 + 1 + 1 + 1 + 9 + 13
    assert lay.clearance(LINE, "A1-B1") == itf.Key("mechanics/clearance/Line 3-4/A1-B1", "double", "m")
    assert lay.energised()[LINE] == itf.Key("grid/energised/Line 3-4", "boolean")
    assert lay.line_loadings()[OTHER].units == "%" and lay.bus_voltages()["Bus 4"].units == "pu"
    assert itf.Layout.from_dict(lay.to_dict()) == lay
    with pytest.raises(ParameterError, match="gaps = 'Line 9-9'.*must be one of the lines"):
        itf.Layout(gaps={"Line 9-9": ("A1-B1",)})
    with pytest.raises(ParameterError, match="unknown fields"):
        itf.Layout.from_dict({"gaps": {LINE: ["A1-B1"]}, "speed": 1})


def test_events_and_breaker_commands_go_through_json_unchanged():
    trip = Event(1.25, LINE, "A1-B1", 0.8, 0.8175, "trip", 1)
    lockout = Event(1.25, LINE, "A1-B1", 0.8, 0.8175, "lockout", 1)
    reclaim = Event(9.0, LINE, "", math.nan, math.nan, "reclaim", 0)
    back = itf.events_from_json(itf.events_to_json([trip, reclaim]))
    assert back[0] == trip and back[1].action == "reclaim" and math.isnan(back[1].gap)
    command, t, events = itf.parse_breaker_command(itf.breaker_command(LINE, [trip, lockout]), LINE)
    assert (command, t, events) == ("open", 1.25, [trip, lockout])
    assert itf.breaker_command(LINE, [reclaim]) is None
    assert itf.breaker_command(OTHER, [trip]) is None
    with pytest.raises(ParameterError, match="breaker_command/Line 3-4.*'open' or 'close'"):
        itf.parse_breaker_command('{"command": "toggle", "time": 1}', LINE)


def test_the_connection_waits_as_long_as_told_and_the_broker_listens_on_loopback():
    c = Connection(connect_timeout=5.0)
    opts = dict(o.lstrip("-").split("=") for o in c.core_init_string().split())
    per_try, tries = float(opts["networktimeout"].rstrip("ms")), int(opts["networkretries"]) + 1
    assert per_try * tries == pytest.approx(5000.0)
    args = c.broker_args(3)
    assert "--local_interface=127.0.0.1" in args and "--federates=3" in args
    assert f"--port={itf.BROKER_PORT}" in args and "--terminate_on_error" in args
    with pytest.raises(ParameterError, match="core_type = 'udp'"):
        Connection(core_type="udp")
    with pytest.raises(ParameterError, match="connect_timeout = 0.1"):
        Connection(connect_timeout=0.1)


def test_the_runner_starts_the_broker_program_itself_and_gives_everyone_one_port(tmp_path):
    cfg = config(tmp_path)
    entries = {e["name"]: e for e in cfg["federates"]}
    assert cfg["broker"] is False and list(entries) == ["broker", "grid", "recorder", "mechanics"]
    broker = entries["broker"]["exec"].split()[0]
    assert broker == broker_executable() and "site-packages" in broker and "/bin/helics_broker" in broker
    with open(broker, "rb") as f:                 # the program, not pip's Python wrapper
        assert f.read(4) == b"\x7fELF"
    port = next(a for a in entries["broker"]["exec"].split() if a.startswith("--port="))[7:]
    for name in ("grid", "recorder", "mechanics"):
        assert f"--broker-port {port}" in entries[name]["exec"]
        assert entries[name]["env"] == ENV
    path = write_runner(tmp_path / "runner.json", cfg)
    assert json.loads(path.read_text()) == cfg
    # the command line writes the same kind of file, on a free port of its own
    assert run_main(["--mechanics", "python m.py", "--out", str(tmp_path / "o"),
                     "--write-runner", str(tmp_path / "cli.json")]) == 0
    cli = {e["name"]: e["exec"] for e in json.loads((tmp_path / "cli.json").read_text())["federates"]}
    assert cli["mechanics"].startswith("python m.py --core-type zmq --broker-address 127.0.0.1")
    assert "--local_interface=127.0.0.1" in cli["broker"]


@pytest.mark.slow                 # pandapower's import: about 3 s
def test_a_power_flow_that_does_not_converge_says_when_and_with_what_out():
    from galloping_grid.grid_model import GridError, GridModel

    model = GridModel(out_of_service=[LINE])
    model.net.load["scaling"] = 5.0
    with pytest.raises(GridError, match=r"did not converge at t = 2.5 s with \['Line 3-4'\] out"):
        model.solve(2.5)
    with pytest.raises(ParameterError, match="line = 'Line 3-5'"):
        model.set_in_service("Line 3-5", False)


# -- the federation, end to end --------------------------------------------------------------
@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("federation")
    return grid_helpers.run_to_end(config(out)), out


@pytest.fixture(scope="module")
def pandapower_loadings():
    """Loadings [%] of the CIGRE HV lines with every line in and with Line 3-4 out,
    from pandapower directly (grid_helpers)."""
    return grid_helpers.pandapower_loadings(LINE)


@pytest.mark.slow
def test_the_federation_runs_to_the_end_in_seconds(run):
    result, _ = run
    assert result.ok, result.summary()
    assert result.elapsed < 40.0


@pytest.mark.slow
def test_the_protection_events_arrive_at_the_grid_at_their_times(run):
    result, out = run
    sent = read_events(out / "mechanics_events.csv")
    assert [(e.action, e.time) for e in sent] == [
        ("flashover", pytest.approx(T1, abs=2e-3)), ("trip", pytest.approx(T_TRIP, abs=2e-3)),
        ("reclose", pytest.approx(T_RECLOSE, abs=2e-3)),
        ("flashover", pytest.approx(T1 + 2, abs=2e-3)),
        ("trip", pytest.approx(T_LOCKOUT, abs=2e-3)), ("lockout", pytest.approx(T_LOCKOUT, abs=2e-3))]
    assert read_events(out / "events.csv") == sent               # the recorder: all, exact
    report = json.loads((out / "grid_report.json").read_text())
    applied = [(c["command"], c["circuit"]) for c in report["commands"]]
    assert applied == [("open", LINE), ("close", LINE), ("open", LINE)]
    for command, event in zip(report["commands"], [sent[1], sent[2], sent[4]]):
        assert command["event_time"] == event.time              # the event, exact
        assert command["time"] == pytest.approx(event.time, abs=2e-9)   # applied then (1 ns)


@pytest.mark.slow
def test_the_line_is_out_between_trip_and_reclose_and_after_the_lockout(run, pandapower_loadings):
    _, out = run
    rows = read_table(out / "grid.csv")
    sent = read_events(out / "mechanics_events.csv")
    trip, reclose, lockout = sent[1].time, sent[2].time, sent[5].time
    seen_out = 0
    for r in rows:
        t = float(r["time_s"])
        is_out = trip - 1e-8 <= t < reclose - 1e-8 or t >= lockout - 1e-8
        assert r[f"energised:{LINE}"] == ("0" if is_out else "1"), t
        expected = pandapower_loadings["3-4_out" if is_out else "all_in"]
        assert float(r[f"loading_pct:{LINE}"]) == pytest.approx(expected[LINE], abs=1e-6)
        assert float(r[f"loading_pct:{OTHER}"]) == pytest.approx(expected[OTHER], rel=1e-6)
        seen_out += is_out
    # a row at every grid step and at each of the three commands
    assert len(rows) == int(STOP) + 1 + 3 and seen_out == 5
    before, after = pandapower_loadings["all_in"][OTHER], pandapower_loadings["3-4_out"][OTHER]
    assert after > 1.8 * before                # the other circuit takes the flow


@pytest.mark.slow
def test_the_grid_reports_who_takes_the_flow_and_no_overload(run, pandapower_loadings):
    _, out = run
    report = json.loads((out / "grid_report.json").read_text())
    after_trip = report["after"][0]
    assert after_trip["out_of_service"] == [LINE]
    base, outage = pandapower_loadings["all_in"], pandapower_loadings["3-4_out"]
    rise = max((ln for ln in base if ln != LINE), key=lambda ln: outage[ln] - base[ln])
    assert after_trip["takes_the_flow"][0]["line"] == rise == OTHER
    assert after_trip["overloaded"] == {} and max(outage.values()) < 100.0
    assert report["after"][1]["out_of_service"] == []


@pytest.mark.slow
def test_the_energised_state_comes_back_to_the_mechanics(run):
    _, out = run
    rows = read_table(out / "mechanics_energised.csv")
    sent = read_events(out / "mechanics_events.csv")
    changes = [(float(r["time_s"]), r["energised"]) for r in rows]
    assert [v for _, v in changes] == ["1", "0", "1", "0"]
    for (t, _), event in zip(changes[1:], (sent[1], sent[2], sent[5])):
        assert event.time < t <= event.time + DT + 1e-9          # at the next mechanics step


@pytest.mark.slow
def test_the_recorder_files_are_complete(run):
    _, out = run
    assert assert_complete_csv(out / "clearances.csv") == round(STOP / DT) + 3 + 1   # + events, t=0
    assert assert_complete_csv(out / "grid.csv") == int(STOP) + 1 + 3
    assert assert_complete_csv(out / "events.csv") == 6
    first = read_table(out / "clearances.csv")[0]
    assert float(first["time_s"]) == 0.0 and float(first[f"{LINE}/A1-B1_m"]) == 1.5


@pytest.mark.slow
def test_a_de_energised_circuit_cannot_flash_over(tmp_path, pandapower_loadings):
    """The grid holds Line 3-4 open from the start: the mechanics learns it from the grid
    and no flashover happens, though the gap falls below D_pp twice."""
    with Launcher(config(tmp_path, stop=4.0, out_of_service=[LINE]), timeout=120.0) as launcher:
        result = launcher.start().wait()
    assert result.ok, result.summary()
    assert read_events(tmp_path / "events.csv") == []
    rows = read_table(tmp_path / "grid.csv")
    assert {r[f"energised:{LINE}"] for r in rows} == {"0"}
    assert float(rows[-1][f"loading_pct:{OTHER}"]) == pytest.approx(
        pandapower_loadings["3-4_out"][OTHER], rel=1e-6)


# -- faults ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_no_broker_gives_a_clear_error_within_the_connect_timeout(tmp_path):
    port = free_port()
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "galloping_grid.recorder", "--broker-port",
                           str(port), "--connect-timeout", "3", "--out", str(tmp_path)],
                          env=dict(os.environ, **ENV), capture_output=True, text=True, timeout=60)
    elapsed = time.monotonic() - t0
    print(f"no broker: error after {elapsed:.2f} s")
    assert done.returncode == 1 and elapsed < 10.0
    assert (f"recorder: no HELICS broker answered at 127.0.0.1:{port} (zmq core) within 3 s"
            in done.stderr)


@pytest.mark.slow
def test_a_federate_that_does_not_join_is_named(tmp_path):
    cfg = config(tmp_path)
    cfg["federates"] = [e for e in cfg["federates"] if e["name"] in ("broker", "recorder")]
    rec = cfg["federates"][1]
    rec["exec"] = rec["exec"].replace("--form-timeout 60.0", "--form-timeout 2")
    with Launcher(cfg, timeout=30.0, grace=3.0) as launcher:
        result = launcher.start().wait()
    assert result.returncodes["recorder"] == 1
    assert "did not form within 2 s" in result.errors["recorder"]
    assert "missing ['mechanics', 'grid']" in result.errors["recorder"]
    assert result.elapsed < 15.0


@pytest.mark.slow
def test_a_killed_federate_ends_the_others_with_its_name(tmp_path):
    with Launcher(config(tmp_path, stop=60.0), timeout=120.0) as launcher:
        launcher.start()
        grid_log = tmp_path / "grid.log"
        deadline = time.monotonic() + 60
        while "executing" not in grid_log.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        os.kill(launcher.pids["grid"], signal.SIGKILL)
        killed_at = time.monotonic()
        result = launcher.wait()
        detected = time.monotonic() - killed_at
    print(f"killed grid: the others ended {detected:.2f} s later")
    assert result.returncodes["grid"] == -signal.SIGKILL
    for name in ("mechanics", "recorder"):
        assert result.returncodes[name] == 1 and name not in result.ended_by_launcher
        assert f"{name}: federate 'grid' stopped answering the broker" in result.errors[name]
    assert detected < 10.0
    for name in ("grid.csv", "clearances.csv", "events.csv"):     # complete lines
        assert_complete_csv(tmp_path / name)


@pytest.mark.slow
def test_a_federate_that_leaves_early_is_named(tmp_path):
    cfg = config(tmp_path, stop=4.0)
    grid = next(e for e in cfg["federates"] if e["name"] == "grid")
    grid["exec"] = grid["exec"].replace("--stop-time 4.0", "--stop-time 2.0")
    with Launcher(cfg, timeout=60.0) as launcher:
        result = launcher.start().wait()
    assert result.returncodes["grid"] == 0
    assert result.returncodes["mechanics"] == 1
    assert "federate 'grid' left the federation before the stop time 4 s" in result.errors["mechanics"]


@pytest.mark.slow
def test_helics_run_runs_the_runner_file(tmp_path):
    """HELICS's own launcher runs the same federation from the runner file."""
    helics_cli = Path(sys.executable).with_name("helics")
    if not helics_cli.exists():
        pytest.skip("no helics command next to this python")
    path = write_runner(tmp_path / "runner.json", config(tmp_path, stop=3.0))
    proc = subprocess.Popen([str(helics_cli), "run", "--path", str(path)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, **ENV), start_new_session=True)
    try:
        output, _ = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)           # helics run then kills its own children
        output, _ = proc.communicate(timeout=20)
        pytest.fail(f"helics run did not end: {output}")
    assert proc.returncode == 0, output
    assert [e.action for e in read_events(tmp_path / "events.csv")] == [
        "flashover", "trip", "reclose"]
    assert assert_complete_csv(tmp_path / "grid.csv") == 3 + 1 + 2
