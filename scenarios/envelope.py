"""Galloping envelope of the midspan over wind speed, against the empirical envelopes of
clearance design.

    python scenarios/envelope.py [--out DIR] [--quick] [--speeds 1:16:1]

One run of the default line FMU per wind speed (default 1 to 16 m/s by 1; 600 s at 0.02 s
steps, the last 200 s kept; --quick: 4 and 9 m/s, 60 s, the last 20 s). The galloping
envelope is the midspan orbit in the (w, v) plane over the kept window, reduced to its
principal axes (PCA of the centred samples of (w_l2, v_l2)): the major axis A is the
peak-to-peak extent of the orbit along the first principal direction, the minor axis the
extent along the second, the tilt the angle of the major axis from the vertical (+ when its
top leans downwind). Each speed is checked for a limit cycle: the half peak-to-peak of q_v1
and q_v2 in the two halves (in time) of the window agree within 1 % ("drift", the drift of
galloping_cosim.sweep: half_window_amplitudes, relative_drift; a coordinate below 1 mm or
below 10 % of the largest half-window amplitude does not count). A speed that still drifts
is run again 2.5 and then 6.25 times longer (near 9-12 m/s the second mode's transient lasts 500-2000 s).
The second in-plane mode has a node at midspan: where it gallops alone (12-16 m/s) the
midspan hardly moves, so the table also gives the largest major axis along the span
(orbits of w(x, t), v(x, t) = sum_k q_k(t) sin(k pi x / l) at 39 inner points).

Empirical envelopes (peak-to-peak amplitude A of single-loop galloping; d = midspan sag of
the span, from galloping.static_configuration; D = bare conductor diameter):

* A = d. CIGRE Technical Brochure 322, *State of the art of conductor galloping* (Task
  Force B2.11.06, convenor J.-L. Lilien, June 2007), foreword: conductor motions "are
  characterised by amplitudes that may approach or exceed the conductor sag (possibly
  > 10 m)". An order of magnitude, not a fit.
* 20 D <= A <= 300 D: the range of galloping amplitudes "about 20~300 times conductor
  diameter" quoted by H. Xu, K. Zhu, B. Liu, C. Liu, J. Yang, *A study of influencing
  parameters on conductor galloping for transmission lines*, J. Vibroengineering 16(1),
  2014 (introduction).

Not used: an earlier version of this script also drew a maximum-amplitude fit attributed to
J.-L. Lilien and D. G. Havard (*Galloping data base on single and bundle conductors:
prediction of maximum amplitudes*, IEEE Trans. Power Delivery, 2000) via TB 322. It had
been quoted from memory, and neither its form nor its coefficients could be checked against
the paper or the brochure, so it was removed from the script, its figure and its test.

These are envelopes of observed maxima over many lines, storms and ice shapes; the model is
one span with one (calibrated, not measured) set of aerodynamic coefficients, so the
comparison places its amplitudes within the field range rather than validating them.

Writes envelope.csv (one row per speed), envelope_trajectories.csv (t_rel, the time from
the start of the kept window [s], and w_l2, v_l2 per speed over the kept window, columns
w_l2_U<speed>, v_l2_U<speed> [m]), envelope.json and envelope.png to the output folder
(default results/envelope/).
"""
from __future__ import annotations

import dataclasses
import sys
import time as _time

import numpy as np

from galloping import LineParameters, coordinate_names, static_configuration
from galloping_build import ensure_fmu
from galloping_cosim.analysis import limit_cycle_drift, principal_axes, span_major_axis
from galloping_cosim.results import simulate
from galloping_cosim.scenario import Scenario, progress_line, speeds

DEFAULT_SPEEDS = tuple(float(u) for u in range(1, 17))
QUICK_SPEEDS = (4.0, 9.0)
OUTPUTS = ["v_l2", "w_l2"]
#: scalar LineParameters that a start value of the same name changes (span, tension, D, ...)
SCALARS = {f.name for f in dataclasses.fields(LineParameters) if f.type == "float"}
EXTEND = 2.5        # a run that still drifts is run again this many times longer (twice)


def empirical_envelopes(sag: float, D: float) -> dict[str, float]:
    """Peak-to-peak amplitudes [m] of the empirical envelopes of the module docstring, from
    the midspan sag d [m] and the conductor diameter D [m]."""
    return {"sag": sag, "xu_20D": 20.0 * D, "xu_300D": 300.0 * D}


def run(out=None, quick: bool = False, speeds=None, stop_time: float | None = None,
        keep: float | None = None, step: float = 0.02, **start_values) -> dict:
    """One run per speed, PCA of the midspan orbit, comparison; returns the summary."""
    sc = Scenario("envelope", out, quick)
    speeds = [float(u) for u in (speeds or (QUICK_SPEEDS if quick else DEFAULT_SPEEDS))]
    stop_time = float(stop_time if stop_time is not None else (60.0 if quick else 600.0))
    keep = float(keep if keep is not None else (20.0 if quick else 200.0))
    params = LineParameters(**{k: float(v) for k, v in start_values.items() if k in SCALARS})
    sag = static_configuration(params).sag
    refs = empirical_envelopes(sag, params.D)
    names = coordinate_names(2)
    fmu = ensure_fmu("GallopingLine")

    longest = stop_time if quick else stop_time * EXTEND ** 2
    n_keep = int(round(keep / step)) + 1
    rows, traj, started = [], {}, _time.perf_counter()
    for i, U in enumerate(speeds):
        stop = stop_time
        while True:
            r = simulate(fmu, stop, step, start_values={"U": U, **start_values},
                         outputs=OUTPUTS + names)
            kept = r[-n_keep:]            # the last keep [s]: the same samples at every speed
            drift = limit_cycle_drift(kept, ("q_v1", "q_v2"), floor=1e-3, share=0.1)
            if drift <= 0.01 or stop >= longest - 1e-9:
                break
            stop *= EXTEND
            print(f"  U = {U:g} m/s: amplitudes still drift by {100 * drift:.2g} %: "
                  f"running {stop:g} s", file=sys.stderr, flush=True)
        major, minor, tilt = principal_axes(kept["w_l2"], kept["v_l2"])
        span_major, x_major = span_major_axis(kept, params.l)
        a1, a2 = (0.5 * float(np.ptp(kept[n])) for n in ("q_v1", "q_v2"))
        mode = ("-" if max(a1, a2) < 1e-3 else "v1" if a2 < 0.1 * a1
                else "v2" if a1 < 0.1 * a2 else "v1+v2")
        rows.append({"U": U, "major_axis": major, "minor_axis": minor, "tilt_deg": tilt,
                     "v_ptp": float(np.ptp(kept["v_l2"])), "w_ptp": float(np.ptp(kept["w_l2"])),
                     "q_v1_amplitude": a1, "q_v2_amplitude": a2, "mode": mode,
                     "drift": drift, "stop_time": stop, "major_over_sag": major / sag,
                     "major_over_D": major / params.D, "span_major_axis": span_major,
                     "x_span_major": x_major})
        traj["t_rel"] = kept["time"] - kept["time"][0]
        traj[f"w_l2_U{U:g}"], traj[f"v_l2_U{U:g}"] = kept["w_l2"], kept["v_l2"]
        progress_line(i + 1, len(speeds), started, f"U = {U:g} m/s: ")

    table = np.zeros(len(rows), dtype=[(k, "U8" if k == "mode" else float) for k in rows[0]])
    for k in rows[0]:
        table[k] = [r[k] for r in rows]
    sc.save_csv(table, "envelope.csv")
    tr = np.zeros(len(traj["t_rel"]), dtype=[(k, float) for k in traj])
    for k, col in traj.items():
        tr[k] = col
    sc.save_csv(tr, "envelope_trajectories.csv")
    _plot(sc, rows, traj, refs, sag, params.D, params.l, keep)

    print("midspan: major axis A, minor axis [m], tilt [deg]; span: largest major axis [m] at x [m]")
    print("    U  major A   minor   tilt   A/sag    A/D   span max at x    mode   drift  run [s]")
    for r in rows:
        print(f"{r['U']:5.1f} {r['major_axis']:8.4f} {r['minor_axis']:7.4f} {r['tilt_deg']:6.1f}"
              f" {r['major_over_sag']:7.3f} {r['major_over_D']:6.1f} {r['span_major_axis']:8.4f}"
              f" {r['x_span_major']:6.1f}  {r['mode']:6s} {100 * r['drift']:6.2g} % {r['stop_time']:6g}")
    best = max(rows, key=lambda r: r["major_axis"])
    best_span = max(rows, key=lambda r: r["span_major_axis"])
    galloping = [r["U"] for r in rows if r["mode"] != "-"]
    summary = {
        "speeds [m/s]": ", ".join(f"{u:g}" for u in speeds),
        "kept window": f"the last {keep:g} s of {stop_time:g} s",
        "runs made longer (drift > 1 % after {:g} s)".format(stop_time):
            ", ".join(f"{r['U']:g} m/s: {r['stop_time']:g} s" for r in rows
                      if r["stop_time"] > stop_time) or "none",
        "sag d [m]": sag,
        "conductor diameter D [m]": params.D,
        "largest major axis A [m]": f"{best['major_axis']:.4g} at {best['U']:g} m/s "
                                    f"(A/d = {best['major_over_sag']:.3g}, "
                                    f"A/D = {best['major_over_D']:.3g})",
        "largest major axis along the span [m]": (
            f"{best_span['span_major_axis']:.4g} at {best_span['U']:g} m/s, "
            f"x = {best_span['x_span_major']:.1f} m"),
        "galloping (q_v > 1 mm) at [m/s]": ", ".join(f"{u:g}" for u in galloping) or "none",
        "still not a limit cycle (drift > 1 %) at [m/s]":
            ", ".join(f"{r['U']:g}" for r in rows if r["drift"] > 0.01) or "none",
        "TB 322 foreword, A ~ d [m]": sag,
        "Xu et al. range 20 D .. 300 D [m]": f"{refs['xu_20D']:.3g} .. {refs['xu_300D']:.3g}",
    }
    sc.save_json({"rows": rows, "references": refs, "keep": keep, "stop_time": stop_time,
                  "step": step}, "envelope.json")
    report = sc.finish(summary)
    report.update({"rows": rows, "references": refs, "keep": keep})
    return report


def _plot(sc, rows, traj, refs, sag, D, length, keep):
    fig, ax = sc.figure(1, 3, figsize=(16, 5.2), width_ratios=[1.3, 0.8, 1.0])
    U = np.array([r["U"] for r in rows])
    major = np.array([r["major_axis"] for r in rows])
    minor = np.array([r["minor_axis"] for r in rows])
    a = ax[0]
    a.axhspan(refs["xu_20D"], refs["xu_300D"], color="0.85", label="20 D .. 300 D (Xu et al. 2014)")
    a.axhline(sag, color="k", ls=":", label=f"sag d = {sag:.2f} m (TB 322: A may reach d)")
    a.semilogy(U, np.where(major > 0, major, np.nan), "o-", color="C0",
               label="model: major axis A at midspan (peak-to-peak)")
    a.semilogy(U, np.where(minor > 0, minor, np.nan), "s-", color="C1", ms=4,
               label="model: minor axis at midspan")
    span = np.array([r["span_major_axis"] for r in rows])
    a.semilogy(U, np.where(span > 0, span, np.nan), "^--", color="C2", ms=5,
               label="model: largest major axis along the span")
    a.set(xlabel="wind speed U [m/s]", ylabel="peak-to-peak extent of the orbit [m]",
          title=f"Galloping envelope (PCA of (w, v) over the last {keep:g} s)")
    a.set_ylim(1e-4, 20.0)
    a.grid(alpha=0.3, which="both")
    a.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, ncol=2)
    sec = a.secondary_yaxis("right", functions=(lambda y: y / sag, lambda r: r * sag))
    sec.set_ylabel("A / sag")

    ax[1].plot(U, [r["tilt_deg"] if r["major_axis"] > 0.01 else np.nan for r in rows], "o-")
    ax[1].set(xlabel="wind speed U [m/s]", ylabel="tilt of the major axis from vertical [deg]",
              title="midspan orbit: inclination (+: top leans downwind)\n"
                    "(where its major axis exceeds 1 cm)")
    ax[1].grid(alpha=0.3)

    shown = [r for r in rows if r["mode"] in ("v1", "v1+v2")]   # v2 alone: midspan is its node
    step = max(1, len(shown) // 5)
    for j, r in enumerate(shown[::step]):
        w, v = traj[f"w_l2_U{r['U']:g}"], traj[f"v_l2_U{r['U']:g}"]
        last = slice(-int(4.0 / np.mean(np.diff(traj["t_rel"]))), None)   # the last 4 s
        ax[2].plot(w[last] - w.mean(), v[last] - v.mean(), lw=1.0,
                   label=f"{r['U']:g} m/s ({r['mode']})", color=f"C{j}")
    ax[2].set_aspect("equal", adjustable="datalim")
    ax[2].set(xlabel="w - mean, downwind [m]", ylabel="v - mean, up [m]",
              title="midspan orbits, last 4 s (true aspect ratio),\nspeeds where the first mode gallops")
    ax[2].grid(alpha=0.3)
    if shown:
        ax[2].legend(loc="upper left", fontsize=7, title="U (galloping mode)", title_fontsize=7)
    fig.suptitle(f"Galloping envelope of the span (l = {length:g} m, d = {sag:.2f} m, "
                 f"D = {1000 * D:.2f} mm) against empirical envelopes")
    sc.save_figure(fig, "envelope.png")


def _options(parser):
    parser.add_argument("--speeds", type=speeds, default=None,
                        help="start:stop:step or a comma list [m/s] (default 1:16:1)")


if __name__ == "__main__":
    Scenario.main(run, __doc__, extra=_options)
