"""Refusals the user sees: an FMU's warnings, discards and errors reach the importer with
logging off (FMI 2.0: loggingOn governs debug messages), and the project's own entry
points (Slave, results.simulate) fail with the FMU's message, not a bare status."""
import ctypes

import fmpy
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from galloping.kernel import INPUT_U_MAX
from galloping_cosim import fmu_log
from galloping_cosim.results import simulate
from galloping_cosim.slave import Slave

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
U_RULE = f"input U = -1.0: must be in [0, {INPUT_U_MAX:g}] m/s"
PERCENT_FILE = "/nonexistent/wind_100%_%s_%d.csv"


def _fmpy_run(fmu, start_values, debug_logging=False):
    """fmpy.simulate_fmu with a logger: (status, text) of every message, and the error."""
    messages = []

    def logger(environment, instance_name, status, category, message):
        messages.append((status, message.decode()))

    try:
        fmpy.simulate_fmu(str(fmu), start_values=start_values, stop_time=0.2, output_interval=0.05,
                          logger=logger, debug_logging=debug_logging)
        error = None
    except FMICallException as err:
        error = err
    finally:
        fmu_log.reinstall()   # fmpy's proxy would keep the freed logger
    return messages, error


def _d_range(fmu):
    d = next(v for v in read_model_description(str(fmu)).modelVariables if v.name == "D")
    return f"must be in (0, {float(d.max):g}]"


# -- the FMU: messages reach the importer's logger with logging off ----------------------------
def test_a_discarded_input_reaches_the_logger_with_logging_off(line_fmu):
    messages, error = _fmpy_run(line_fmu, {"U": -1.0})
    assert error is None          # fmpy ends the run quietly at the discard ...
    discards = [text for status, text in messages if status == DISCARD]
    assert len(discards) == 1 and U_RULE in discards[0], messages   # ... but the logger heard why
    assert all(status >= WARNING for status, _ in messages), messages   # no debug messages


def test_an_invalid_parameter_reaches_the_logger_with_logging_off(line_fmu):
    messages, error = _fmpy_run(line_fmu, {"D": 0.0})
    assert error is not None and error.status == FATAL
    errors = [text for status, text in messages if status == ERROR]
    assert errors and "D = 0.0" in errors[0] and _d_range(line_fmu) in errors[0], messages


def test_with_logging_on_each_message_arrives_once(line_fmu):
    messages, _ = _fmpy_run(line_fmu, {"U": -1.0}, debug_logging=True)
    discards = [text for status, text in messages if status == DISCARD]
    assert len(discards) == 1 and U_RULE in discards[0], messages   # not twice


def test_a_percent_sign_arrives_intact_with_logging_off(wind_fmu):
    messages, error = _fmpy_run(wind_fmu, {"series_file": PERCENT_FILE})
    assert error is not None and error.status == FATAL
    assert any(PERCENT_FILE in text for status, text in messages if status >= ERROR), messages


def test_the_work_around_attaches_to_nothing_but_a_pythonfmu_logger(monkeypatch):
    from galloping_fmi.pythonfmu_workarounds import importer_log

    fake = (ctypes.c_uint8 * 80)()   # zeros: no vtable of pythonfmu's Fmi2Logger
    for address in (None, 0, True, "123", ctypes.addressof(fake)):
        assert importer_log.ImporterLog.attach(address, "x") is None
        assert importer_log.last_note().startswith("importer log not attached")
    monkeypatch.setattr(importer_log, "applies", lambda: False)
    assert importer_log.ImporterLog.attach(ctypes.addressof(fake), "x") is None
    assert "version" in importer_log.last_note()


# -- the project's entry points fail with the FMU's message -----------------------------------
def test_slave_quotes_the_invalid_parameter(line_fmu):
    with pytest.raises(FMICallException) as err:
        Slave(line_fmu, {"D": 0.0})
    assert isinstance(err.value, fmu_log.FmuRefusal) and err.value.status == FATAL
    assert "fmi2ExitInitializationMode" in str(err.value)
    assert "D = 0.0" in str(err.value) and _d_range(line_fmu) in str(err.value)


def test_slave_quotes_the_discarded_input(line_fmu):
    with Slave(line_fmu, {"U": -1.0}) as s:
        with pytest.raises(FMICallException) as err:
            s.step(0.05)
        assert err.value.status == DISCARD and U_RULE in str(err.value)
        assert s.time == 0.0
        s.set(U=5.0)
        s.step(0.05)   # a good input again: it steps on
        assert [m for m in s.messages if m[0] >= DISCARD][-1][1].endswith(
            "(wind toward +z; the ice on the windward side)")


def test_simulate_fails_with_the_fmu_message(line_fmu):
    with pytest.raises(FMICallException) as err:
        simulate(line_fmu, 0.2, 0.05, start_values={"U": -1.0})
    assert err.value.status == DISCARD and U_RULE in str(err.value)
    with pytest.raises(FMICallException) as err:
        simulate(line_fmu, 0.2, 0.05, start_values={"D": 0.0})
    assert err.value.status == FATAL and "D = 0.0" in str(err.value)
    assert _d_range(line_fmu) in str(err.value)


def test_simulate_runs_good_values_to_the_end_and_hands_messages_on(line_fmu, capsys):
    seen = []
    result = simulate(line_fmu, 0.2, 0.05, start_values={"U": 5.0},
                      logger=lambda *args: seen.append(args[2]))
    assert result["time"][-1] == pytest.approx(0.2) and len(result) == 5
    # the process's logger is the dispatcher again: an FMU with fmpy's default callbacks
    # still prints its messages (fmpy.simulate_fmu(logger=...) left a freed one there)
    capsys.readouterr()
    fmpy.simulate_fmu(str(line_fmu), start_values={"U": -1.0}, stop_time=0.1)
    assert U_RULE in capsys.readouterr().out


@pytest.mark.slow
def test_a_c_importer_with_logging_off_gets_the_message(line_fmu, tmp_path):
    """The C host's logger formats with vfprintf (a real variadic callee): the message of
    the discarded step arrives whole with loggingOn = fmi2False, and the host exits."""
    from exit_helpers import compile_c_host, run_c_host_fmus, unzip_fmu

    host = compile_c_host(tmp_path)
    p = run_c_host_fmus(host, [(unzip_fmu(line_fmu, tmp_path), {"U": -1.0}, ["q_v1"])], 2, 0.05,
                        instances=1)
    assert "fmi2Discard" in p.stderr and U_RULE in p.stderr, (p.returncode, p.stderr[-2000:])


# -- the scenarios' command lines -------------------------------------------------------------
def _script(relative, *args, cwd=None):
    import subprocess
    import sys

    from conftest import ROOT

    return subprocess.run([sys.executable, str(ROOT / relative), *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def test_default_run_ends_with_the_fmus_refusal_of_U(tmp_path, line_fmu):
    (tmp_path / "default_run.csv").write_text("kept\n")   # a result of an earlier run
    p = _script("scenarios/default_run.py", "--U", "-1", "--stop-time", "0.2", "--step", "0.05",
                "--out", str(tmp_path))
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and "keep_from" not in p.stderr, p.stderr
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("default_run.py: error: ") and U_RULE in last, p.stderr
    assert (p.stdout + p.stderr).count("U = -1.0") == 1, (p.stdout, p.stderr)   # said once
    assert (tmp_path / "default_run.csv").read_text() == "kept\n"   # nothing lost
    assert sorted(f.name for f in tmp_path.iterdir()) == ["default_run.csv"]


SCRIPTS = ["amplitude_sweep", "convergence", "default_run", "double_mode", "envelope", "gust",
           "onset_map", "storm", "tower_coupled", "wind_sweep"]


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS)
def test_every_scenario_refuses_an_unwritable_out_before_running(script):
    p = _script(f"scenarios/{script}.py", "--out", "/proc/forbidden/x")
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    assert p.stderr.strip().splitlines()[-1] == (
        f"{script}.py: error: argument --out: '/proc/forbidden/x': cannot write there "
        "(No such file or directory)"), p.stderr


@pytest.mark.slow
@pytest.mark.parametrize("script,args,words", [
    ("default_run", ["--stop-time", "-5"], "argument --stop-time: -5.0 s: must be > 0 s"),
    ("default_run", ["--step", "2", "--stop-time", "1"], "argument --step: 2.0 s: must be <= --stop-time"),
    ("double_mode", ["--U", "fast"], "argument --U: 'fast': not a number"),
    ("amplitude_sweep", ["--step", "0"], "argument --step: 0.0 s: must be > 0 s"),
    ("amplitude_sweep", ["--workers", "0"], "argument --workers: 0: must be >= 1"),
    ("amplitude_sweep", ["--keep-from", "700"], "keep_from = 700.0: must be in [0, stop_time = 600.0)"),
    ("convergence", ["--modes", "1,0"], "argument --modes: 0: must be >= 1 and <= 64"),
    ("envelope", ["--speeds", "1:5:0"], "argument --speeds: step 0.0 in '1:5:0': must be > 0"),
    ("envelope", ["--speeds", "3,200"],
     f"argument --speeds: U = 200.0 m/s in '3,200': must be in [0, {INPUT_U_MAX:g}] m/s"),
    ("wind_sweep", ["--speeds", "-1"], "argument --speeds: U = -1.0 m/s in '-1': must be in [0,"),
    ("wind_sweep", ["--modes", "0"], "argument --modes: 0: must be >= 1 and <= 64"),
    ("wind_sweep", ["--out", "/proc"], "argument --out: '/proc': cannot write there (it is a folder"),
])
def test_a_bad_option_is_one_clear_line(tmp_path, script, args, words):
    out = [] if "--out" in args else ["--out", str(tmp_path / "out")]
    p = _script(f"scenarios/{script}.py", *out, *args)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    assert words in p.stderr.strip().splitlines()[-1], p.stderr


def test_the_shared_command_line_refuses_clearly(tmp_path, capsys):
    from galloping_cosim.scenario import Scenario

    ran = []
    with pytest.raises(SystemExit) as exit_:
        Scenario.main(lambda **a: ran.append(a), "doc", ["--out", "/proc/forbidden"])
    assert exit_.value.code == 2 and not ran
    assert "argument --out: '/proc/forbidden': cannot write there" in capsys.readouterr().err

    def unwritable(**_):
        raise PermissionError(13, "Permission denied", str(tmp_path / "a.csv"))

    with pytest.raises(SystemExit) as exit_:
        Scenario.main(unwritable, "doc", ["--out", str(tmp_path)])
    assert exit_.value.code == 1
    assert capsys.readouterr().err.endswith(f"error: {tmp_path / 'a.csv'}: Permission denied\n")

    def refused(**_):
        raise fmu_log.FmuRefusal("fmi2DoStep", DISCARD, "M", [(DISCARD, "M: input U = -1.0: no")])

    with pytest.raises(SystemExit) as exit_:
        Scenario.main(refused, "doc", ["--out", str(tmp_path)])
    assert exit_.value.code == 2
    assert capsys.readouterr().err.endswith(
        "error: M: fmi2DoStep failed with status 2 (discard): M: input U = -1.0: no\n")


def test_a_failed_write_keeps_the_earlier_file(tmp_path):
    from galloping_cosim.scenario import Scenario

    sc = Scenario("x", tmp_path)
    sc.save_json({"a": 1}, "summary.json")
    before = (tmp_path / "summary.json").read_text()
    with pytest.raises(TypeError):
        sc.save_json({"a": object()}, "summary.json")   # not JSON: fails half-way
    assert (tmp_path / "summary.json").read_text() == before
    assert sorted(f.name for f in tmp_path.iterdir()) == ["summary.json"]   # no .part left
