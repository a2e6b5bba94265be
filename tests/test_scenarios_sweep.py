"""The amplitude sweep (the paper's Fig. 2) and the onset map in their --quick forms: their
files exist, their values are finite, and the claims they print hold (recomputed here
from their own CSV, or from galloping.linear); and the sweep's drift criterion and
window extraction (galloping_cosim.sweep) on known signals."""
import contextlib
import csv
import io
import json

import numpy as np
import pytest

from conftest import load_script
from galloping import AeroCoefficients, GallopingModel, LineParameters
from galloping.linear import onset_speeds
from galloping_cosim import sweep

NAMES = ["q_v1", "q_v2", "q_w1", "q_w2", "q_theta1", "q_theta2"]
THRESHOLD = {"v": 0.005, "w": 0.005, "theta": 0.01}


def _read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _run(script, **kwargs):
    """run(...) of a scenario script with its printed summary captured."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        result = load_script(script).run(quick=True, **kwargs)
    return result, printed.getvalue()


def _window(speeds, above):
    inside = [u for u, a in zip(speeds, above) if a]
    return (min(inside), max(inside)) if inside else None


def _text(window):
    return "none" if window is None else f"{window[0]:g} to {window[1]:g}"


# -- amplitude_sweep ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def amplitude_sweep(line_fmu, tmp_path_factory):
    out = tmp_path_factory.mktemp("amplitude_sweep")
    result, printed = _run("scenarios/amplitude_sweep.py", out=out, fmu=line_fmu)
    return result, printed, out


@pytest.mark.slow
def test_sweep_writes_its_files_with_finite_amplitudes(amplitude_sweep):
    result, printed, out = amplitude_sweep
    for name in ("amplitude_sweep.csv", "reruns.csv", "amplitude_sweep.png", "summary.json",
                 "runs_60s.csv"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    rows = _read(out / "amplitude_sweep.csv")
    assert [float(r["U"]) for r in rows] == [3.0, 8.0, 12.0]
    for r in rows:
        for n in NAMES:
            for k in ("amplitude", "first", "second"):
                assert np.isfinite(float(r[f"{n}_{k}"])) and float(r[f"{n}_{k}"]) >= 0.0
            assert np.isfinite(float(r[f"{n}_mean"]))
    # galloping at 8 m/s in the first in-plane mode (0.33 m after 240 s)
    assert float(rows[1]["q_v1_amplitude"]) > 0.1
    assert json.loads((out / "summary.json").read_text())["windows"].keys() == set(NAMES)
    assert "wall time" in printed and result["wall_time_s"] > 0.0


@pytest.mark.slow
def test_printed_windows_and_ratio_equal_those_of_the_csv(amplitude_sweep):
    result, printed, out = amplitude_sweep
    rows = _read(out / "amplitude_sweep.csv")
    U = [float(r["U"]) for r in rows]
    amp = {n: [float(r[f"{n}_amplitude"]) for r in rows] for n in NAMES}
    for n in NAMES:
        thr = THRESHOLD[n[2:].rstrip("12")]
        window = _window(U, [a > thr for a in amp[n]])
        assert result["windows"][n] == window
        assert f"galloping window {n} [m/s]: {_text(window)}\n" in printed
    double = _window(U, [a > 0.005 and b > 0.005 for a, b in zip(amp["q_v1"], amp["q_v2"])])
    assert result["double_mode_window"] == double
    assert f"double-mode window, q_v1 and q_v2 > 5 mm [m/s]: {_text(double)}\n" in printed
    ratio = max(amp["q_v2"]) / max(amp["q_v1"])
    assert result["ratio_v2_v1"] == pytest.approx(ratio, rel=1e-12)
    assert f"max q_v2 / max q_v1: {ratio:.4g}\n" in printed


@pytest.mark.slow
def test_drifting_speeds_were_rerun_until_settled_or_the_cap(amplitude_sweep):
    result, printed, out = amplitude_sweep
    rows = _read(out / "amplitude_sweep.csv")
    reruns = _read(out / "reruns.csv")
    first = {float(r["U"]): r for r in _read(out / "runs_60s.csv")}
    for r in rows:
        U, stop = float(r["U"]), float(r["stop_time"])
        # the kept window keeps its length (20 s) at the end of each run
        assert stop - float(r["keep_from"]) == pytest.approx(20.0)
        moving = [n for n in NAMES if sweep.drifts(float(first[U][f"{n}_first"]),
                                                   float(first[U][f"{n}_second"]),
                                                   THRESHOLD[n[2:].rstrip("12")])]
        history = [h for h in reruns if float(h["U"]) == U]
        assert bool(moving) == (len(history) > 1) == (int(r["runs"]) > 1)
        assert [float(h["stop_time"]) for h in history] == [60.0, 120.0, 240.0][:len(history)]
        assert (int(r["settled"]) == 1) == (r["drifting"] == "")
        if not int(r["settled"]):
            assert stop == 240.0                 # rerun up to the cap, no further
        for before, after in zip(history, history[1:]):
            assert before["drifting"] != ""      # only a drifting run is run again
    drifted = [U for U, r in first.items() if any(
        sweep.drifts(float(r[f"{n}_first"]), float(r[f"{n}_second"]), THRESHOLD[n[2:].rstrip("12")])
        for n in NAMES)]
    listed = ", ".join(f"{u:g}" for u in sorted(drifted)) or "none"
    assert f"drifting after 60 s [m/s]: {listed}\n" in printed
    unsettled = [float(r["U"]) for r in rows if not int(r["settled"])]
    assert result["unsettled"] == unsettled
    listed = ", ".join(f"{u:g}" for u in unsettled) or "none"
    assert f"still drifting at the longest run [m/s]: {listed}\n" in printed


def test_drift_criterion_on_known_signals():
    t = np.arange(0.0, 600.0, 0.05)
    steady = 0.2 * np.sin(3.5 * t)
    decaying = 0.2 * np.exp(-1e-3 * t) * np.sin(3.5 * t)      # 10 % per 100 s
    a, b = sweep.half_window_amplitudes(t, steady, 400.0)
    assert a == pytest.approx(0.2, rel=1e-3) and b == pytest.approx(a, rel=1e-4)
    assert not sweep.drifts(a, b, 0.005)
    a, b = sweep.half_window_amplitudes(t, decaying, 400.0)
    assert sweep.relative_drift(a, b) == pytest.approx(1 - np.exp(-0.1), abs=5e-3)
    assert sweep.drifts(a, b, 0.005)
    assert not sweep.drifts(1e-4, 5e-5, 0.005)          # shrunk below a tenth of the threshold: at rest
    assert not sweep.drifts(1e-3, 4e-4, 0.005) and sweep.drifts(1e-3, 6e-4, 0.005)
    assert not sweep.drifts(0.2, 0.2 * 1.009, 0.005)     # within 1 %
    assert sweep.drifts(1e-6, 2e-6, 0.005)              # growing from small: drifts
    assert sweep.galloping_threshold("q_theta2") == 0.01 and sweep.galloping_threshold("q_w1") == 0.005


def test_window_extraction():
    U = [5.0, 1.0, 2.0, 3.0, 4.0]
    amp = [0.3, 0.0, 0.2, 0.001, 0.1]
    assert sweep.galloping_window(U, amp, 0.005) == (2.0, 5.0)
    assert sweep.galloping_intervals(U, amp, 0.005) == [(2.0, 2.0), (4.0, 5.0)]
    assert sweep.galloping_window(U, [amp, [0.0, 0.1, 0.1, 0.1, 0.0]], [0.005, 0.005]) == (2.0, 2.0)
    assert sweep.galloping_window(U, [0.0] * 5, 0.005) is None
    assert sweep.galloping_intervals([1.0, 2.0], [np.nan, 1.0], 0.5) == [(2.0, 2.0)]


# -- onset_map ---------------------------------------------------------------------------
def test_onset_map_matches_the_eigen_onsets(tmp_path):
    result, printed = _run("scenarios/onset_map.py", out=tmp_path)
    for name in ("onset_map.csv", "onset_map.png", "summary.json"):
        assert (tmp_path / name).is_file() and (tmp_path / name).stat().st_size > 0
    rows = _read(tmp_path / "onset_map.csv")
    assert len(rows) == 41 and float(rows[-1]["U"]) == 20.0
    assert all(np.isfinite(float(v)) for r in rows for v in r.values())
    expected = onset_speeds(GallopingModel(LineParameters()))
    for lab, u in result["grid_onsets"].items():
        if expected[lab] is None or expected[lab] > 20.0:
            assert u is None
        else:
            assert u == pytest.approx(expected[lab], abs=0.02)      # 0.5 m/s grid, linear
            assert f"eigen onset {lab} [m/s]: {u:.3f} on the grid (onset_speeds: {expected[lab]:.4f})" in printed
    # the default aerodynamics: only the in-plane modes gallop, Den Hartog within 3 %
    assert {lab for lab, u in result["grid_onsets"].items() if u is not None} == {"v1", "v2"}
    for lab in ("v1", "v2"):
        assert result["den_hartog"][lab] == pytest.approx(expected[lab], rel=0.03)
        assert f"Den Hartog onset {lab} [m/s]: {result['den_hartog'][lab]:.4f}" in printed


def test_den_hartog_equals_the_onset_of_a_pure_r_y1_line(tmp_path):
    params = LineParameters(e_r=0.0, aero=AeroCoefficients.zero(r_y1=-6.0))
    result, _ = _run("scenarios/onset_map.py", out=tmp_path, params=params, U_max=8.0)
    for lab, known in (("v1", 1.58949), ("v2", 3.08335)):   # the README's figures, 5 decimals
        assert result["den_hartog"][lab] == pytest.approx(known, abs=5e-6)
        # the README: eigen-analysis = formula to 1e-9 (tests/test_den_hartog.py says why)
        assert result["onset_speeds"][lab] == pytest.approx(result["den_hartog"][lab], rel=1e-9)
        assert result["grid_onsets"][lab] == pytest.approx(result["den_hartog"][lab], abs=0.01)
    assert all(result["grid_onsets"][lab] is None for lab in ("w1", "w2", "theta1", "theta2"))
    rows = _read(tmp_path / "onset_map.csv")
    for r in rows:       # the Den Hartog growth rate is the exact growth rate of this line
        assert float(r["growth_v1"]) == pytest.approx(float(r["den_hartog_growth_v1"]), abs=1e-7)
