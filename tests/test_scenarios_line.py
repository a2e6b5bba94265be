"""The line-only scenarios (double_mode, envelope, convergence) in their --quick forms: the
files exist, the values are finite, and what each prints is recomputed here from the CSV it
saved (or from a direct simulation) with plain numpy."""
import math

import numpy as np
import pytest

from conftest import load_script
from galloping import LineParameters, static_configuration
from galloping_build import ensure_fmu
from galloping_cosim import analysis, sweep
from galloping_cosim.results import simulate


@pytest.fixture
def in_session_folder(fmu_dir, line_fmu, monkeypatch):
    """Make a loaded scenario build and use its FMUs in this session's folder (the default
    GallopingLine.fmu there is line_fmu), not in the shared dist/."""
    def use(module):
        monkeypatch.setattr(module, "ensure_fmu",
                            lambda name="GallopingLine", modes=None: ensure_fmu(name, modes, fmu_dir))
        return module
    return use


def read_csv(path):
    return np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")


def hann_spectrum(time, values, pad=16):
    x = values - values.mean()
    w = np.hanning(len(x))
    amp = np.abs(np.fft.rfft(x * w, pad * len(x))) * 2.0 / w.sum()
    return np.fft.rfftfreq(pad * len(x), np.mean(np.diff(time))), amp


def numeric_columns(table):
    return [n for n in table.dtype.names if np.issubdtype(table[n].dtype, np.number)]


@pytest.mark.slow
def test_double_mode_quick(tmp_path, in_session_folder):
    dm = in_session_folder(load_script("scenarios/double_mode.py"))
    rep = dm.run(out=tmp_path, quick=True)
    for name in ("double_mode_history.csv", "double_mode_envelope.csv", "double_mode_spectra.csv",
                 "double_mode.json", "double_mode_envelope.png", "double_mode_signals.png",
                 "double_mode_orbits.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    hist = read_csv(tmp_path / "double_mode_history.csv")
    env = read_csv(tmp_path / "double_mode_envelope.csv")
    for table in (hist, env, read_csv(tmp_path / "double_mode_spectra.csv")):
        assert all(np.isfinite(table[n]).all() for n in table.dtype.names)
    assert hist["time"][-1] == pytest.approx(80.0)
    kept = hist[hist["time"] >= rep["keep_from"] - 1e-9]

    # the printed peak frequencies: the largest peak of a Hann spectrum of the saved v
    for key in ("l2", "3l4"):
        f, a = hann_spectrum(kept["time"], kept[f"v_{key}"])
        f_top, a_top = rep["peaks"][key][0]
        assert f[np.argmax(a)] == pytest.approx(f_top, abs=1e-12)
        assert a.max() == pytest.approx(a_top, rel=1e-9)
        for fp, ap in rep["peaks"][key][1:]:   # the others are smaller local maxima
            assert ap < a_top and a[np.argmin(abs(f - fp))] == pytest.approx(ap, rel=1e-9)
    # the quick window (t = 50-80 s) is the transient in which both modes gallop: the
    # second in-plane mode shows at 3l/4 and not at l/2 (its node)
    assert rep["q_v2_over_q_v1"] == pytest.approx(np.ptp(kept["q_v2"]) / np.ptp(kept["q_v1"]))
    f34 = [p[0] for p in rep["peaks"]["3l4"]]
    assert any(abs(fp - rep["linear_frequencies"]["v2"]) < 0.1 for fp in f34)
    assert all(abs(fp - rep["linear_frequencies"]["v2"]) > 0.1 for fp, _ in rep["peaks"]["l2"])

    # the spatial envelope from the modal histories equals the FMU's own span outputs
    length = LineParameters().l
    for key, frac in (("l2", 0.5), ("3l4", 0.75)):
        i = int(np.argmin(abs(env["x"] - frac * length)))
        assert env["x"][i] == pytest.approx(frac * length)
        assert env["v_max"][i] == pytest.approx(kept[f"v_{key}"].max(), abs=1e-12)
        assert env["v_min"][i] == pytest.approx(kept[f"v_{key}"].min(), abs=1e-12)
        assert env["w_max"][i] == pytest.approx(kept[f"w_{key}"].max(), abs=1e-12)
    assert env["v_max"][0] == 0.0 and env["v_max"][-1] == pytest.approx(0.0, abs=1e-12)

    # the limit-cycle claim: the drift is the halves' amplitude change it says it is
    assert rep["drift"] > 0.01          # 80 s is a transient; the summary says so
    assert "NO" in rep["limit cycle"]
    # the orbit shapes are what the defined classifier gives
    for key in ("l2", "3l4"):
        o = rep["orbits"][key]
        assert o["shape"] == {0: "ellipse", 1: "figure 8"}.get(o["intersections"], "multi-loop")


def test_orbit_classifier_tells_an_ellipse_from_a_figure_8():
    dm = analysis
    t = np.arange(0.0, 60.0, 0.02)
    w1 = 2 * np.pi * 0.55
    ellipse = dm.classify_orbit(t, 0.05 * np.cos(w1 * t), 0.3 * np.sin(w1 * t + 0.2))
    eight = dm.classify_orbit(t, 0.05 * np.sin(w1 * t), 0.3 * np.sin(2 * w1 * t))
    assert (ellipse["shape"], ellipse["intersections"]) == ("ellipse", 0)
    assert eight["intersections"] == 1 and eight["shape"] == "figure 8"
    assert ellipse["f_dom"] == pytest.approx(0.55, abs=2e-3)
    assert ellipse["second_peak_ratio"] < 0.01 and eight["second_peak_ratio"] < 0.01
    major, minor, tilt = dm.principal_axes(0.1 * np.sin(w1 * t), 0.3 * np.sin(w1 * t))
    assert major == pytest.approx(2 * math.hypot(0.1, 0.3), rel=1e-3)
    assert minor == pytest.approx(0.0, abs=1e-9)
    assert tilt == pytest.approx(math.degrees(math.atan2(0.1, 0.3)))


def test_limit_cycle_drift_is_the_sweep_criterion():
    t = np.arange(0.0, 100.0, 0.02)
    grow = (1.0 + 0.001 * t) * 0.01 * np.sin(2 * np.pi * 0.5 * t)
    small = 1e-4 * np.sin(2 * np.pi * 0.5 * t) * np.exp(-0.05 * t)    # below the floor
    rec = {"time": t, "a": grow, "b": small}
    first, second = sweep.half_window_amplitudes(t, grow, 20.0)
    assert analysis.limit_cycle_drift(rec, ["a", "b"], keep_from=20.0) == pytest.approx(
        sweep.relative_drift(first, second))
    assert analysis.limit_cycle_drift(rec, ["b"]) == 0.0
    assert analysis.dominant_frequency(t, grow) == pytest.approx(0.5, abs=2e-3)


def test_envelope_quick(tmp_path, in_session_folder):
    envelope = in_session_folder(load_script("scenarios/envelope.py"))
    rep = envelope.run(out=tmp_path, quick=True)
    for name in ("envelope.csv", "envelope_trajectories.csv", "envelope.json", "envelope.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    table = read_csv(tmp_path / "envelope.csv")
    traj = read_csv(tmp_path / "envelope_trajectories.csv")
    assert all(np.isfinite(table[n]).all() for n in numeric_columns(table))
    assert all(np.isfinite(traj[n]).all() for n in traj.dtype.names)
    assert list(table["U"]) == [4.0, 9.0]
    assert traj["t_rel"][-1] == pytest.approx(20.0)

    # the axes: a direct PCA (SVD of the centred samples) of the saved midspan orbit
    for row in table:
        w, v = traj[f"w_l2_U{row['U']:g}"], traj[f"v_l2_U{row['U']:g}"]
        X = np.column_stack([w - w.mean(), v - v.mean()])
        _, _, vt = np.linalg.svd(X, full_matrices=False)
        major, minor = np.ptp(X @ vt[0]), np.ptp(X @ vt[1])
        assert row["major_axis"] == pytest.approx(major, rel=1e-9)
        assert row["minor_axis"] == pytest.approx(minor, rel=1e-9)
        e = vt[0] * np.sign(vt[0][1])
        assert row["tilt_deg"] == pytest.approx(math.degrees(math.atan2(e[0], e[1])), abs=1e-6)
        assert row["major_axis"] <= np.hypot(np.ptp(w), np.ptp(v)) + 1e-12
        assert row["span_major_axis"] >= row["major_axis"] - 1e-12   # the span includes l/2

    # the empirical envelopes, from the formulas of the docstring
    p = LineParameters()
    sag = static_configuration(p).sag
    refs = rep["references"]
    assert refs["sag"] == pytest.approx(sag)
    assert set(refs) == {"sag", "xu_20D", "xu_300D"}       # only the verified references
    assert (refs["xu_20D"], refs["xu_300D"]) == pytest.approx((20 * p.D, 300 * p.D))
    best = table[np.argmax(table["major_axis"])]
    assert rep["largest major axis A [m]"].startswith(f"{best['major_axis']:.4g} at {best['U']:g}")
    assert best["major_over_sag"] == pytest.approx(best["major_axis"] / sag)


def test_convergence_quick_n2_column_is_the_default_fmu(tmp_path, in_session_folder, line_fmu):
    convergence = in_session_folder(load_script("scenarios/convergence.py"))
    rep = convergence.run(out=tmp_path, quick=True)
    for name in ("convergence.csv", "convergence.json", "convergence.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    table = read_csv(tmp_path / "convergence.csv")
    assert all(np.isfinite(table[n]).all() for n in table.dtype.names)
    assert sorted(set(table["N"])) == [1, 2] and sorted(set(table["U"])) == [5.0, 9.0]
    assert list(table["n_quad"]) == [16, 16, 16, 16]           # max(16, 8 N)
    assert all(table["f_v_3l4_rel"][table["N"] == 2] == 0.0)   # N = 2 is the reference here

    # the N = 2 column: the default FMU, simulated here directly with the same settings
    assert list(table["stop_time"]) == [60.0] * 4             # quick runs are never extended
    for row in table[table["N"] == 2]:
        r = simulate(line_fmu, row["stop_time"], rep["step"], start_values={"U": row["U"]},
                     outputs=["v_l2", "v_3l4", "w_l2", "theta_l2"])
        kept = r[r["time"] >= row["stop_time"] - rep["keep"] - 1e-9]
        for name in ("v_l2", "v_3l4", "w_l2", "theta_l2"):
            assert row[f"amp_{name}"] == pytest.approx(0.5 * np.ptp(kept[name]), rel=1e-12, abs=1e-15)
        f, a = hann_spectrum(kept["time"], kept["v_3l4"])
        assert row["f_v_3l4"] == pytest.approx(f[1:][np.argmax(a[1:])], abs=1e-12)
    # N = 1 has no antisymmetric mode: at 9 m/s its 3l/4 frequency is the first mode's,
    # while N = 2 lets the second mode (about 0.9 Hz) dominate there in this transient
    row1 = table[(table["N"] == 1) & (table["U"] == 9.0)][0]
    row2 = table[(table["N"] == 2) & (table["U"] == 9.0)][0]
    assert row1["f_v_3l4"] < 0.7 < row2["f_v_3l4"]
