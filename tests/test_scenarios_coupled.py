"""The coupled scenarios (gust, tower_coupled, storm): each --quick form runs on the FMUs
built for this test session, writes its files, and the claims it prints hold, checked
again from the files it wrote."""
import csv
import json

import numpy as np
import pytest
import rainflow
from conftest import load_script

from galloping.tower import TowerParameters
from galloping.wind import WindModel, WindParameters


def read_csv(path) -> dict:
    """Columns of a CSV with a header row: name -> numpy array (float where possible)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    columns = {}
    for i, name in enumerate(rows[0]):
        values = [r[i] for r in rows[1:]]
        try:
            columns[name] = np.array(values, dtype=float)
        except ValueError:
            columns[name] = np.array(values)
    return columns


@pytest.fixture
def fmus(fmu_dir, line_fmu, tower_fmu, wind_fmu):
    """The folder holding the three FMUs of this session."""
    return fmu_dir


def _files_written(result, tmp_path, names):
    for name in names:
        path = tmp_path / name
        assert path.is_file() and path.stat().st_size > 0, name
    assert np.isfinite(result["wall_time_s"]) and result["wall_time_s"] > 0


def test_gust_quick(tmp_path, fmus):
    gust = load_script("scenarios/gust.py")
    result = gust.run(out=tmp_path, quick=True, fmu_dir=fmus)
    _files_written(result, tmp_path, ["gust.csv", "gust.json", "gust.png"])
    data = read_csv(tmp_path / "gust.csv")
    for name, values in data.items():
        assert np.all(np.isfinite(values)), name
    saved = json.loads((tmp_path / "gust.json").read_text())
    s = saved["settings"]
    assert data["time"][-1] == pytest.approx(s["stop_time"])
    # the line was driven by exactly the wind of galloping.wind (turbulence + gust) ...
    wind = WindParameters(**saved["wind"])
    assert wind.turbulence_intensity > 0 and wind.gust_amplitude != 0
    expected = WindModel(wind).speed(data["time"])
    assert np.max(np.abs(data["U_gust"] - expected)) <= 1e-9
    # ... against the mean speed held steady
    assert np.all(data["U_steady"] == s["U_mean"])
    assert np.max(data["U_gust"]) > s["U_mean"] + 0.8 * s["gust_amplitude"]
    # the line gallops in both runs, and the printed statistics are those of the CSV
    kept = data["time"] >= s["keep_from"]
    for run in ("gust", "steady"):
        stats = result["stats"][run]["kept"]
        assert stats["max |v_l2| [m]"] == pytest.approx(np.max(np.abs(data[f"v_l2_{run}"][kept])))
        assert stats["half ptp q_v1 [m]"] > 0.01
    assert not np.array_equal(data["q_v1_gust"], data["q_v1_steady"])


@pytest.mark.slow
def test_tower_coupled_quick(tmp_path, fmus):
    tc = load_script("scenarios/tower_coupled.py")
    result = tc.run(out=tmp_path, quick=True, fmu_dir=fmus)
    _files_written(result, tmp_path, ["tower_coupled.csv", "tower_coupled_error.csv",
                                      "tower_coupled.json", "tower_coupled.png",
                                      "tower_coupled_checks.png"])
    data = read_csv(tmp_path / "tower_coupled.csv")
    for name, values in data.items():
        assert np.all(np.isfinite(values)), name
    # the flexible towers move, the rigid ones practically do not
    assert np.max(np.abs(data["towerA.u_flexible"])) > 1e-3          # mm along the line
    assert np.max(np.abs(data["towerA.v_flexible"])) > 1e-6
    assert np.max(np.abs(data["towerB.u_flexible"])) > 1e-3
    assert np.max(np.abs(data["towerA.u_rigid"])) < 1e-8
    assert result["flex_rigid_ratio"] > 1e3
    # their recorded forces equal the spring, damper and inertia forces, recomputed here
    # from the CSV with the towers' own parameters (static forces of the default span)
    h = data["time"][1] - data["time"][0]
    for tower, p in (("towerA", TowerParameters.for_spans(before=None)),
                     ("towerB", TowerParameters.for_spans(after=None))):
        for i, (axis, d) in enumerate(zip("xyz", "uvw")):
            col = lambda n: data[f"{tower}.{n}_flexible"]
            dF = (col(f"F1_{axis}") - getattr(p, f"F1_{axis}_static")) + \
                 (col(f"F2_{axis}") - getattr(p, f"F2_{axis}_static"))
            balance = p.modal("mass")[i] * col(f"{d}_ddot") + p.damping[i] * col(f"{d}_dot") \
                + p.stiffness[i] * col(d)
            scale = np.max(np.abs(dF))
            assert scale > 1.0, (tower, axis)
            assert np.max(np.abs(balance - dF)) <= tc.FORCE_TOLERANCE * scale, (tower, axis)
            # and with u_dot, u_ddot from central differences of the displacement alone
            u = col(d)
            fd = p.modal("mass")[i] * (u[2:] - 2 * u[1:-1] + u[:-2]) / h ** 2 \
                + p.damping[i] * (u[2:] - u[:-2]) / (2 * h) + p.stiffness[i] * u[1:-1]
            assert np.max(np.abs(fd - dF[1:-1])) <= tc.FD_TOLERANCE * scale, (tower, axis)
    assert result["balance_residual"] <= tc.FORCE_TOLERANCE
    assert result["balance_residual_differences"] <= tc.FD_TOLERANCE
    # the tower's line end is the line's support: its forces are the line's
    assert np.array_equal(data["towerA.F2_x_flexible"], data["line.FA_x_flexible"])
    # coupling error at 0.01 s against 0.001 s: small, and what the error CSV shows
    err = read_csv(tmp_path / "tower_coupled_error.csv")
    for name, e in result["coupling_error"].items():
        assert 0.0 < e < 0.1, name
    e = np.max(np.abs(err["towerA.u_coarse"] - err["towerA.u_fine"])) / np.max(np.abs(err["towerA.u_fine"]))
    assert e == pytest.approx(result["coupling_error"]["towerA.u"])


@pytest.mark.slow
def test_storm_quick(tmp_path, fmus):
    storm = load_script("scenarios/storm.py")
    result = storm.run(out=tmp_path, quick=True, fmu_dir=fmus)
    _files_written(result, tmp_path, ["storm_wind.csv", "storm_windows.csv", "storm_reversals.csv",
                                      "storm_load_spectrum.csv", "storm.json", "storm.png",
                                      "storm_load_spectrum.png"])
    s = json.loads((tmp_path / "storm.json").read_text())["settings"]
    # the wind: the ramp 2 -> 12 -> 2 m/s with turbulence of constant intensity, never < 0
    wind = read_csv(tmp_path / "storm_wind.csv")
    assert np.all(wind["speed"] >= 0.0)
    assert wind["time"][-1] == pytest.approx(s["duration"])
    U_ref = 0.5 * (s["U_low"] + s["U_high"])
    u = WindModel(WindParameters(U_mean=U_ref, turbulence_intensity=s["turbulence_intensity"],
                                 seed=s["seed"])).turbulence(wind["time"])
    ramp = storm.mean_speed(wind["time"], s)
    assert ramp[0] == s["U_low"] and np.max(ramp) == pytest.approx(s["U_high"], rel=1e-3)
    assert np.max(np.abs(wind["speed"] - np.maximum(0.0, ramp * (1 + u / U_ref)))) <= 1e-12
    # the envelope: finite, and the line gallops in the window
    windows = read_csv(tmp_path / "storm_windows.csv")
    for name, values in windows.items():
        assert np.all(np.isfinite(values)), name
    assert np.max(windows["max_abs_v_l2"]) > 0.1
    assert np.max(windows["max_abs_u_towerA"]) > 1e-4
    # rainflow: the counts of the load spectrum add up to the record's cycles
    rev = read_csv(tmp_path / "storm_reversals.csv")
    table = read_csv(tmp_path / "storm_load_spectrum.csv")
    assert sorted(set(rev["signal"])) == ["FA_x", "FA_y", "FA_z", "T_A"]
    for name in ("T_A", "FA_x", "FA_y", "FA_z"):
        values = rev["value"][rev["signal"] == name]
        steps = np.diff(values)
        assert np.all(steps[1:] * steps[:-1] < 0), name          # turning points alternate
        cycles = list(rainflow.extract_cycles(values))
        ranges = np.array([c[0] for c in cycles])
        counts = np.array([c[2] for c in cycles])
        # every range between two reversals is one half cycle, a full cycle two of them
        assert counts.sum() == pytest.approx((len(values) - 1) / 2), name
        rows = table["signal"] == name
        assert table["cycles"][rows].sum() == pytest.approx(counts.sum()), name
        edges = np.append(table["range_low_N"][rows], table["range_high_N"][rows][-1])
        hist, _ = np.histogram(ranges, bins=edges, weights=counts)
        assert np.allclose(hist, table["cycles"][rows]), name
        spectrum = result["spectra"][f"line.{name}"]
        assert spectrum["max_range"] == pytest.approx(ranges.max())
        assert spectrum["total"] == pytest.approx(counts.sum())
        # the range-weighted sum over the bins brackets that of the cycles themselves
        weighted = np.sum(ranges * counts)
        assert np.sum(table["range_low_N"][rows] * table["cycles"][rows]) <= weighted
        assert weighted <= np.sum(table["range_high_N"][rows] * table["cycles"][rows])
