"""The study executor (galloping_cosim.study) and the wind sweep (galloping_cosim.sweep):
the same numbers on the local process pool and on a two-worker dask LocalCluster, a
failing case recorded without losing the others, the CSV written as cases finish."""
import csv
import os
import time
from pathlib import Path

import numpy as np
import pytest

from galloping_cosim import study, sweep as wind_sweep

SPEEDS = [3.0, 5.0, 8.0]


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _numbers(rows):
    """The rows without their wall times (the only column allowed to differ)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


@pytest.fixture(scope="module")
def pool_sweep(line_fmu, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "pool.csv"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(wind_sweep, "ensure_fmu", lambda name, modes=2: line_fmu)
        rows = wind_sweep.run(SPEEDS, stop_time=20.0, step=0.05, out_csv=out, progress=False)
    return rows, out


def test_wind_sweep_writes_amplitude_and_mean_per_speed_and_coordinate(pool_sweep):
    rows, out = pool_sweep
    assert [r["U"] for r in rows] == SPEEDS and all(r["status"] == "ok" for r in rows)
    table = _read_csv(out)
    assert sorted(float(r["U"]) for r in table) == SPEEDS
    for name in ("q_v1", "q_v2", "q_w1", "q_w2", "q_theta1", "q_theta2"):
        for r in table:
            assert float(r[f"{name}_amplitude"]) > 0.0 and np.isfinite(float(r[f"{name}_mean"]))
    assert float(table[0]["keep_from"]) == pytest.approx(20.0 * 2 / 3)


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_numbers(pool_sweep, line_fmu, tmp_path, monkeypatch):
    rows, out = pool_sweep
    monkeypatch.setattr(wind_sweep, "ensure_fmu", lambda name, modes=2: line_fmu)
    dask_rows = wind_sweep.run(SPEEDS, stop_time=20.0, step=0.05, out_csv=tmp_path / "dask.csv",
                               local_cluster=True, n_workers=2, progress=False)
    assert _numbers(dask_rows) == _numbers(rows)            # bit-identical floats
    by_case = lambda table: sorted(_numbers(table), key=lambda r: int(r["case"]))  # noqa: E731
    assert by_case(_read_csv(tmp_path / "dask.csv")) == by_case(_read_csv(out))


def toy_worker(case):
    """Module-level (importable by worker processes). A case with ``wait_rows`` waits
    until the CSV holds that many finished rows, which only an incremental writer gives,
    and then fails on purpose."""
    if case.get("wait_rows"):
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            if Path(case["csv"]).stat().st_size and len(_read_csv(case["csv"])) >= case["wait_rows"]:
                break
            time.sleep(0.05)
        else:
            raise TimeoutError("the finished cases never reached the CSV")
        raise ValueError(f"deliberate failure of case x={case['x']}")
    if case.get("interrupt"):
        raise KeyboardInterrupt
    if case.get("crash"):
        time.sleep(0.2)
        os._exit(3)            # the worker process dies (as a segfault would)
    return {"y": case["x"] ** 2, "z": -case["x"]}


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["pool", "dask"])
def test_failing_case_is_recorded_and_the_others_are_kept(tmp_path, capsys, executor):
    out = tmp_path / "study.csv"
    cases = [{"x": 1.0, "csv": str(out)}, {"x": 2.0, "csv": str(out)},
             {"x": 3.0, "csv": str(out), "wait_rows": 2}, {"x": 4.0, "csv": str(out)}]
    rows = study.run_study(cases, toy_worker, out, local_cluster=(executor == "dask"),
                           n_workers=2)
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "ok"]
    assert [r.get("y") for r in rows] == [1.0, 4.0, None, 16.0]
    assert rows[2]["error"].startswith("ValueError: deliberate failure of case x=3.0")
    table = {int(r["case"]): r for r in _read_csv(out)}
    assert sorted(table) == [0, 1, 2, 3]
    assert table[2]["status"] == "failed" and "deliberate failure" in table[2]["error"]
    assert table[2]["y"] == "" and float(table[3]["y"]) == 16.0
    err = capsys.readouterr().err
    assert "[4/4]" in err and "FAILED: ValueError: deliberate failure" in err
    assert all(float(r["wall_s"]) >= 0.0 for r in table.values())


def test_an_interrupted_study_keeps_the_finished_cases(tmp_path):
    out = tmp_path / "study.csv"
    cases = [{"x": 1.0}, {"x": 2.0}, {"x": 0.0, "interrupt": True}, {"x": 5.0}]
    # one worker, in order: the third case raises KeyboardInterrupt (as Ctrl-C would)
    with pytest.raises(KeyboardInterrupt):
        study.run_study(cases, toy_worker, out, n_workers=1, progress=False)
    table = {int(r["case"]): r for r in _read_csv(out)}
    assert {0, 1} <= set(table) and 2 not in table   # case 3 too, if it finished in time
    assert all(r["status"] == "ok" and float(r["y"]) == float(r["x"]) ** 2 for r in table.values())


@pytest.mark.slow
def test_a_case_that_kills_its_process_fails_alone(tmp_path):
    out = tmp_path / "study.csv"
    cases = [{"x": 1.0}, {"x": 2.0, "crash": True}, {"x": 3.0}, {"x": 4.0}, {"x": 5.0}]
    rows = study.run_study(cases, toy_worker, out, n_workers=2, progress=False)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok", "ok", "ok"]
    assert "worker process died" in rows[1]["error"]
    assert [r.get("y") for r in rows] == [1.0, None, 9.0, 16.0, 25.0]
    assert len(_read_csv(out)) == 5


def test_no_case_no_file_content_and_bad_arguments(tmp_path):
    assert study.run_study([], toy_worker, tmp_path / "empty.csv", progress=False) == []
    with pytest.raises(ValueError):
        study.run_study([{"x": 1}], toy_worker, tmp_path / "x.csv", scheduler="tcp://h:1",
                        local_cluster=True)


def test_speed_lists():
    assert wind_sweep.parse_speeds("1:2:0.5") == [1.0, 1.5, 2.0]
    assert wind_sweep.parse_speeds("3,5,8") == SPEEDS
    assert len(wind_sweep.DEFAULT_SPEEDS) == 40
    assert wind_sweep.DEFAULT_SPEEDS[0] == 0.5 and wind_sweep.DEFAULT_SPEEDS[-1] == 20.0
    assert wind_sweep.DEFAULT_SPEEDS[1] == 1.0


def counting_worker(case):
    """Module-level: appends the case's x to the file ``log`` (one line per call), so a test
    sees which cases actually ran; ``interrupt`` raises KeyboardInterrupt (Ctrl-C)."""
    with open(case["log"], "a") as fh:
        fh.write(f"{case['x']!r}\n")
    if case.get("interrupt"):
        raise KeyboardInterrupt
    return {"y": case["x"] ** 2 + 0.1}


def _ran(log):
    return sorted(float(x) for x in Path(log).read_text().split()) if Path(log).exists() else []


@pytest.mark.slow
def test_a_rerun_resumes_from_the_cases_done(tmp_path):
    out, log = tmp_path / "study.csv", str(tmp_path / "calls.txt")
    cases = [{"x": float(x), "log": log} for x in (1, 2, 3, 4)]
    interrupted = [dict(c, interrupt=True) if c["x"] == 3.0 else c for c in cases]
    with pytest.raises(KeyboardInterrupt):
        study.run_study(interrupted, counting_worker, out, n_workers=1, progress=False)
    assert {1.0, 2.0, 3.0} <= set(_ran(log))   # the pool may have started case 4 too
    done = [float(r["x"]) for r in _read_csv(out)]   # complete rows only, none of case 3
    assert done in ([1.0, 2.0], [1.0, 2.0, 4.0])
    assert not list(tmp_path.glob("*.tmp"))     # the temporary file was renamed
    Path(log).unlink()
    rows = study.run_study(cases, counting_worker, out, n_workers=2, progress=False)
    assert _ran(log) == sorted({3.0, 4.0} - set(done))   # only the cases not done
    assert [r["y"] for r in rows] == [1.1, 4.1, 9.1, 16.1]   # bit-exact through the CSV
    assert [int(r["case"]) for r in _read_csv(out)] == [0, 1, 2, 3]
    Path(log).unlink()
    more = cases + [{"x": 5.0, "log": log}]
    study.run_study(more, counting_worker, out, n_workers=1, progress=False)
    assert _ran(log) == [5.0]                   # a new case alone
    Path(log).unlink()
    study.run_study(more, counting_worker, out, n_workers=1, progress=False, resume=False)
    assert _ran(log) == [1.0, 2.0, 3.0, 4.0, 5.0]


@pytest.mark.slow
def test_resume_needs_the_same_fingerprint(tmp_path):
    """A sweep passes the FMU's GUID: results of another build are run again."""
    out, log = tmp_path / "study.csv", str(tmp_path / "calls.txt")
    cases = [{"x": 1.0, "log": log}, {"x": 2.0, "log": log}]
    study.run_study(cases, counting_worker, out, n_workers=1, progress=False, fingerprint="build-a")
    assert {r["fingerprint"] for r in _read_csv(out)} == {"build-a"}
    Path(log).unlink()
    study.run_study(cases, counting_worker, out, n_workers=1, progress=False, fingerprint="build-a")
    assert _ran(log) == []
    study.run_study(cases, counting_worker, out, n_workers=1, progress=False, fingerprint="build-b")
    assert _ran(log) == [1.0, 2.0]
