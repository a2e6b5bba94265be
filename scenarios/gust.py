"""Gust: the line driven by WindGust.fmu (Kaimal turbulence plus a 1-cosine gust) against
the same mean speed held steady.

    python scenarios/gust.py [--out DIR] [--quick]

Two co-simulations of ``WindGust.fmu -> GallopingLine.fmu`` (connection ``wind.U ->
line.U``, the project's master): the turbulent wind with a gust, and the same mean speed
held steady. Both start near the limit cycle (q_v1 = 0.25 m, the other modal coordinates
at the FMU's default 0.01 m). Writes
``gust.csv`` (both time histories), ``gust.json`` (the wind parameters and the summary)
and ``gust.png`` (U, q_v1, tau and midspan v of both runs) and prints the amplitude
statistics of both runs over the kept window (after the start-up transient), before,
during and after the gust.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from galloping.wind import WindParameters
from galloping_build import ensure_fmu
from galloping_cosim.master import CoSimulation
from galloping_cosim.scenario import Scenario, settings

SIGNALS = ["U", "q_v1", "q_v2", "tau", "v_l2", "w_l2", "theta_l2"]
LINE_SIGNALS = SIGNALS[1:]
#: the full run and the --quick form: stop time, step, when the kept window starts, gust
FULL = dict(stop_time=600.0, step=0.01, keep_from=200.0, U_mean=6.0, turbulence_intensity=0.1,
            gust_start=400.0, gust_duration=20.0, gust_amplitude=4.0, seed=1,
            q_v1_start=0.25, fmu_dir=None)
QUICK = dict(FULL, stop_time=60.0, step=0.02, keep_from=20.0, gust_start=30.0,
             gust_duration=10.0)


def wind_parameters(s: dict, steady: bool = False) -> WindParameters:
    """The wind of the gust run (or of the steady run: the mean speed alone)."""
    if steady:
        return WindParameters(U_mean=s["U_mean"])
    return WindParameters(U_mean=s["U_mean"], turbulence_intensity=s["turbulence_intensity"],
                          gust_start=s["gust_start"], gust_duration=s["gust_duration"],
                          gust_amplitude=s["gust_amplitude"], seed=int(s["seed"]))


def simulate(wind: WindParameters, s: dict, quick: bool):
    """WindGust -> GallopingLine through the master; the recorded signals."""
    fmus = {"wind": ensure_fmu("WindGust", out_dir=s["fmu_dir"]),
            "line": ensure_fmu("GallopingLine", out_dir=s["fmu_dir"])}
    values = {f.name: getattr(wind, f.name) for f in dataclasses.fields(wind)
              if getattr(wind, f.name) != ""}
    with CoSimulation(fmus=fmus, connections=["wind.U -> line.U"],
                      start_values={"wind": values, "line": {"q_v1_start": s["q_v1_start"]}},
                      log_level="error") as cosim:
        return cosim.run(s["stop_time"], s["step"], progress=not quick,
                         record=["wind.U"] + [f"line.{n}" for n in LINE_SIGNALS])


def amplitude_stats(t, r, s: dict) -> dict:
    """Amplitude statistics of one run: over the kept window, and in the windows before,
    during (+ 2 gust durations for the response to build up) and after the gust."""
    g0, g1 = s["gust_start"], s["gust_start"] + 3.0 * s["gust_duration"]
    windows = {"kept": t >= s["keep_from"], "before gust": (t >= s["keep_from"]) & (t < g0),
               "gust": (t >= g0) & (t <= g1), "after gust": t > g1}
    out = {}
    for label, m in windows.items():
        if m.sum() < 2:
            continue
        v, q = r["line.v_l2"][m], r["line.q_v1"][m]
        out[label] = {"max |v_l2| [m]": float(np.max(np.abs(v))),
                      "rms v_l2 [m]": float(np.sqrt(np.mean((v - v.mean()) ** 2))),
                      "half ptp q_v1 [m]": float(0.5 * np.ptp(q)),
                      "max tau [N]": float(np.max(r["line.tau"][m])),
                      "mean U [m/s]": float(np.mean(r["wind.U"][m]))}
    return out


def run(out=None, quick=False, **overrides) -> dict:
    sc = Scenario("gust", out, quick)
    s = settings("gust", FULL, QUICK, quick, **overrides)
    runs = {"gust": simulate(wind_parameters(s), s, quick),
            "steady": simulate(wind_parameters(s, steady=True), s, quick)}
    t = runs["gust"].time
    stats = {k: amplitude_stats(t, r, s) for k, r in runs.items()}

    names = [("time", float)] + [(f"{n}_{k}", float) for k in runs for n in SIGNALS]
    table = np.zeros(len(t), dtype=names)
    table["time"] = t
    for k, r in runs.items():
        for n in SIGNALS:
            table[f"{n}_{k}"] = r[f"wind.{n}" if n == "U" else f"line.{n}"]
    sc.save_csv(table, "gust.csv")
    sc.save_json({"settings": s, "wind": dataclasses.asdict(wind_parameters(s)),
                  "steady_wind": dataclasses.asdict(wind_parameters(s, steady=True)),
                  "stats": stats}, "gust.json")
    plot(sc, t, runs, s)

    summary = {"mean speed [m/s]": s["U_mean"], "turbulence intensity": s["turbulence_intensity"],
               "gust": f"{s['gust_amplitude']:+g} m/s, {s['gust_start']:g}-"
                       f"{s['gust_start'] + s['gust_duration']:g} s",
               "simulated [s]": s["stop_time"], "step [s]": s["step"]}
    for k in runs:
        for label, d in stats[k].items():
            summary[f"{k}, {label}: max |v_l2| / rms v_l2 / half ptp q_v1 [m]"] = (
                f"{d['max |v_l2| [m]']:.4g} / {d['rms v_l2 [m]']:.4g} / {d['half ptp q_v1 [m]']:.4g}")
    summary["peak U, gust run [m/s]"] = float(np.max(runs["gust"]["wind.U"]))
    for k, r in runs.items():
        summary[f"coupled steps, {k} run"] = r.stats.steps
    result = sc.finish(summary)
    result["stats"] = stats
    return result


def envelope(x, n: int):
    """Upper and lower envelope: running max and min over n samples (about one period)."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    return maximum_filter1d(x, n), minimum_filter1d(x, n)


def plot(sc: Scenario, t, runs, s):
    """Left: the whole run (wind, and the envelopes of the oscillating signals); right:
    the signals themselves around the gust."""
    fig, ax = sc.figure(4, 2, figsize=(13, 10), sharex="col",
                        gridspec_kw={"width_ratios": [2.2, 1]})
    rows = [("wind.U", "U [m/s]", "wind speed at the span"),
            ("line.q_v1", "q_v1 [m]", "first in-plane modal coordinate"),
            ("line.tau", "tau [kN]", "dynamic tension increment"),
            ("line.v_l2", "v(l/2) [m]", "midspan vertical displacement (+ up)")]
    g0, g1 = s["gust_start"], s["gust_start"] + s["gust_duration"]
    zoom = (t >= g0 - 1.0 * s["gust_duration"]) & (t <= g1 + 2.5 * s["gust_duration"])
    n = max(3, int(round(2.0 / s["step"])))         # 2 s: a little more than one period
    gust_label = (f"turbulence I = {s['turbulence_intensity']:g} + 1-cosine gust "
                  f"{s['gust_amplitude']:+g} m/s")
    for i, (name, ylabel, title) in enumerate(rows):
        scale = 1e-3 if name == "line.tau" else 1.0
        a = ax[i, 0]
        g, st = runs["gust"][name] * scale, runs["steady"][name] * scale
        if name == "wind.U":
            a.plot(t, g, color="C3", lw=0.6, label=gust_label)
            a.plot(t, st, color="k", lw=1.0, label=f"steady {s['U_mean']:g} m/s")
        else:
            inner = slice(n // 2, len(t) - n // 2)       # full windows only
            hi, lo = envelope(st, n)
            a.fill_between(t[inner], lo[inner], hi[inner], color="0.75", lw=0,
                           label=f"steady {s['U_mean']:g} m/s (band)")
            hi, lo = envelope(g, n)
            a.plot(t[inner], hi[inner], color="C3", lw=0.8, label=gust_label + " (envelope)")
            a.plot(t[inner], lo[inner], color="C3", lw=0.8)
        a.set(ylabel=ylabel, title=title + ("" if name == "wind.U" else
                                            " (running max/min over 2 s)"))
        b = ax[i, 1]
        b.plot(t[zoom], st[zoom], color="k", lw=0.8, alpha=0.7, label="steady")
        b.plot(t[zoom], g[zoom], color="C3", lw=0.8, label="turbulence + gust")
        b.set(title=f"{ylabel.split(' [')[0]} around the gust")
        for c in (a, b):
            c.axvspan(g0, g1, color="C1", alpha=0.15, label="gust")
            c.grid(alpha=0.3)
    ax[0, 0].legend(loc="upper left", fontsize=8, ncol=3)
    ax[1, 0].legend(loc="upper center", fontsize=8, ncol=2, framealpha=0.9)
    lo, hi = ax[1, 0].get_ylim()
    ax[1, 0].set_ylim(lo, hi + 0.45 * (hi - lo))
    ax[0, 1].legend(loc="upper left", fontsize=8)
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(f"GallopingLine driven by WindGust.fmu at a mean of {s['U_mean']:g} m/s "
                 f"(Kaimal, L_u = 78 m), against the steady mean speed; step {s['step']:g} s")
    sc.save_figure(fig, "gust.png")


if __name__ == "__main__":
    Scenario.main(run, __doc__)
