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
