"""Convergence in the number of modes: limit cycles with 1, 2, 4 and 8 modes per direction.

    python scenarios/convergence.py [--out DIR] [--quick] [--speeds 3,5,9,12] [--modes 1,2,4,8]

How much does the paper's two-mode truncation change the answer? The line FMU built with N
sine modes per direction (GallopingLine_<N>modes.fmu; N = 2 is the default
GallopingLine.fmu), at steady winds of 3, 5, 9 and 12 m/s, 600 s at 0.02 s steps, the last
200 s kept; a run that is not yet a limit cycle (below) is run again 2.5 and then 6.25 times
longer (--quick: N = 1 and 2 at 5 and 9 m/s, 60 s, the last 20 s, never longer). Every run
starts from the FMU's default initial state (q_v1 = q_v2 = q_w1 = q_w2 = 0.01, the other
modes at rest).

The aerodynamic integrals take n_quad = max(16, 8 N) Gauss points (set through the start
values): the FMU's default of 16 for every N under-resolves the higher sine modes (an open
issue); with N = 1 and 2 this is the default of 16, so the N = 2 column is the default FMU
with its default settings.

Reported per (U, N), over the kept window: the amplitude (half peak-to-peak) of v at l/2 and
3l/4 [m], of w at l/2 [m] and of theta at l/2 [rad], and the dominant frequency of v at 3l/4
[Hz] (the largest peak of its amplitude spectrum: mean removed, Hann window, zero-padded to
16 times the length; resolution about 1/(window) before padding) and the in-plane mode v_k
whose linear natural frequency (galloping.linear) is nearest to it; the drift (the largest
relative change of the half peak-to-peak of v at l/2 or 3l/4 between the two halves (in
time) of the window, over those whose larger half-window amplitude is above 1 mm and above
10 % of the largest of the four: the drift of galloping_cosim.sweep, half_window_amplitudes
and relative_drift; more than 1 % is not yet a limit cycle); the length of the run; and
each quantity relative to the same with the largest N.

Writes convergence.csv (one row per run), convergence.json and convergence.png to the
output folder (default results/convergence/).
"""
from __future__ import annotations

import dataclasses
import sys
import time as _time

import numpy as np

from galloping import LineParameters
from galloping.linear import natural_frequencies
from galloping_build import ensure_fmu
from galloping_cosim.analysis import dominant_frequency, limit_cycle_drift
from galloping_cosim.results import simulate
from galloping_cosim.scenario import Scenario, mode_list, progress_line, speeds

DEFAULT_SPEEDS = (3.0, 5.0, 9.0, 12.0)
DEFAULT_MODES = (1, 2, 4, 8)
QUICK_SPEEDS = (5.0, 9.0)
QUICK_MODES = (1, 2)
OUTPUTS = ["v_l2", "v_3l4", "w_l2", "theta_l2"]
#: the table's quantities: (column, what, unit)
QUANTITIES = [("amp_v_l2", "v at l/2", "m"), ("amp_v_3l4", "v at 3l/4", "m"),
              ("amp_w_l2", "w at l/2", "m"), ("amp_theta_l2", "theta at l/2", "rad"),
              ("f_v_3l4", "dominant frequency of v at 3l/4", "Hz")]
EXTEND = 2.5        # a run that still drifts is run again this many times longer (twice)


def n_quad_for(modes: int) -> int:
    """Gauss points of the aerodynamic integrals used for N modes: max(16, 8 N)."""
    return max(16, 8 * int(modes))


def limit_cycle_metrics(result, keep_from: float) -> dict[str, float]:
    """The table's quantities over time >= keep_from and the drift (see module docstring)."""
    kept = result[result["time"] >= keep_from - 1e-9]
    out = {f"amp_{n}": 0.5 * float(np.ptp(kept[n])) for n in OUTPUTS}
    out["f_v_3l4"] = dominant_frequency(kept["time"], kept["v_3l4"])
    out["drift"] = limit_cycle_drift(kept, ("v_l2", "v_3l4"), floor=1e-3, share=0.1)
    return out


def run(out=None, quick: bool = False, speeds=None, modes=None, stop_time: float | None = None,
        keep: float | None = None, step: float = 0.02, **start_values) -> dict:
    """Run every (U, N), tabulate, plot; returns the summary with the rows."""
    sc = Scenario("convergence", out, quick)
    speeds = [float(u) for u in (speeds or (QUICK_SPEEDS if quick else DEFAULT_SPEEDS))]
    modes = sorted(int(n) for n in (modes or (QUICK_MODES if quick else DEFAULT_MODES)))
    stop_time = float(stop_time if stop_time is not None else (60.0 if quick else 600.0))
    keep = float(keep if keep is not None else (20.0 if quick else 200.0))
    fmus = {n: ensure_fmu("GallopingLine", n) for n in modes}
    scalars = {f.name for f in dataclasses.fields(LineParameters) if f.type == "float"}
    linear = {n: [m.frequency for m in sorted(natural_frequencies(LineParameters(
        n_modes=n, **{k: float(v) for k, v in start_values.items() if k in scalars})),
        key=lambda m: m.frequency) if m.label.startswith("v")] for n in modes}

    longest = stop_time if quick else stop_time * EXTEND ** 2
    rows, started, total = [], _time.perf_counter(), len(speeds) * sum(modes)
    done = 0
    for U in speeds:
        for n in modes:
            t, stop = _time.perf_counter(), stop_time
            while True:
                result = simulate(fmus[n], stop, step, start_values={
                    "U": U, "n_quad": n_quad_for(n), **start_values}, outputs=OUTPUTS)
                metrics = limit_cycle_metrics(result, stop - keep)
                if metrics["drift"] <= 0.01 or stop >= longest - 1e-9:
                    break
                stop *= EXTEND
                print(f"  U = {U:g} m/s, N = {n}: still drifting by "
                      f"{100 * metrics['drift']:.2g} %: running {stop:g} s",
                      file=sys.stderr, flush=True)
            k = 1 + int(np.argmin([abs(f - metrics["f_v_3l4"]) for f in linear[n]]))
            rows.append({"U": U, "N": n, "n_quad": n_quad_for(n), **metrics, "mode_k": k,
                         "stop_time": stop, "wall_s": _time.perf_counter() - t})
            done += n       # the cost grows with N: progress weighted by it
            progress_line(done, total, started, f"U = {U:g} m/s, N = {n}: ")
    ref_n = modes[-1]
    for r in rows:
        ref = next(x for x in rows if x["U"] == r["U"] and x["N"] == ref_n)
        for q, _, _ in QUANTITIES:
            r[f"{q}_rel"] = r[q] / ref[q] - 1.0 if ref[q] != 0 else float("nan")

    table = np.zeros(len(rows), dtype=[(k, float) for k in rows[0]])
    for k in rows[0]:
        table[k] = [r[k] for r in rows]
    sc.save_csv(table, "convergence.csv")
    _print_table(rows, speeds, modes, keep)
    _plot(sc, rows, speeds, modes, ref_n, keep)

    summary = {"speeds [m/s]": ", ".join(f"{u:g}" for u in speeds),
               "modes per direction": ", ".join(str(n) for n in modes),
               "n_quad": ", ".join(f"{n_quad_for(n)} (N = {n})" for n in modes),
               "kept window": f"the last {keep:g} s of {stop_time:g} s",
               f"runs made longer (drift > 1 % after {stop_time:g} s)":
                   ", ".join(f"U = {r['U']:g}, N = {r['N']}: {r['stop_time']:g} s"
                             for r in rows if r["stop_time"] > stop_time) or "none",
               "not yet a limit cycle (drift > 1 %)":
                   ", ".join(f"U = {r['U']:g}, N = {r['N']}" for r in rows if r["drift"] > 0.01)
                   or "none"}
    summary["galloping in-plane mode k (nearest linear v_k to the 3l/4 frequency)"] = "; ".join(
        f"{U:g} m/s: " + ", ".join(f"N = {r['N']}: v{r['mode_k']}" for r in rows if r["U"] == U)
        for U in speeds)
    if 2 in modes and ref_n != 2:
        ref_mode = {r["U"]: r["mode_k"] for r in rows if r["N"] == ref_n}
        same = [r for r in rows if r["N"] == 2 and r["mode_k"] == ref_mode[r["U"]]]
        other = sorted({r["U"] for r in rows if r["N"] == 2} - {r["U"] for r in same})
        for q, what, unit in QUANTITIES:
            if same:
                worst = max(same, key=lambda r: abs(r[f"{q}_rel"]))
                summary[f"N = 2 against N = {ref_n}, {what}"] = (
                    f"largest change {100 * worst[f'{q}_rel']:+.3g} % (at {worst['U']:g} m/s) "
                    "where the same mode gallops")
        if other:
            summary[f"N = 2 against N = {ref_n}: another mode gallops at [m/s]"] = (
                ", ".join(f"{u:g} (v{next(r['mode_k'] for r in rows if r['U'] == u and r['N'] == 2)}"
                          f" instead of v{ref_mode[u]})" for u in other))
    sc.save_json({"rows": rows, "keep": keep, "stop_time": stop_time, "step": step,
                  "reference_modes": ref_n}, "convergence.json")
    report = sc.finish(summary)
    report.update({"rows": rows, "keep": keep, "stop_time": stop_time, "step": step})
    return report


def _print_table(rows, speeds, modes, keep):
    print(f"limit cycles over the last {keep:g} s of each run (amplitudes: half peak-to-peak)")
    print("  U [m/s]  quantity                            " + "".join(f"   N = {n:<5d}" for n in modes))
    for U in speeds:
        by_n = {n: next(r for r in rows if r["U"] == U and r["N"] == n) for n in modes}
        lines = [(f"{what} [{unit}]", [f"{by_n[n][q]:11.5g}" for n in modes])
                 for q, what, unit in QUANTITIES]
        lines += [("galloping in-plane mode", [f"{'v' + str(by_n[n]['mode_k']):>11s}" for n in modes]),
                  ("limit cycle", [f"{'drifts' if by_n[n]['drift'] > 0.01 else 'ok':>11s}" for n in modes]),
                  ("length of the run [s]", [f"{by_n[n]['stop_time']:11g}" for n in modes])]
        for label, cells in lines:
            print(f"  {U:7g}  {label:36s}" + "".join(f" {c}" for c in cells))


def _plot(sc, rows, speeds, modes, ref_n, keep):
    fig, ax = sc.figure(2, 3, figsize=(15, 8))
    for a, (q, what, unit) in zip(ax.flat, QUANTITIES):
        for j, U in enumerate(speeds):
            sel = [r for r in rows if r["U"] == U]
            a.plot([r["N"] for r in sel], [r[q] for r in sel], "o-", color=f"C{j}",
                   label=f"U = {U:g} m/s")
            for r in sel:
                if r["drift"] > 0.01:
                    a.plot(r["N"], r[q], "x", color="k", ms=9)
        a.set_xscale("log", base=2)
        a.set_xticks(modes, [str(n) for n in modes])
        a.axvline(2, color="grey", ls=":", lw=1.0)
        a.set(xlabel="modes per direction N", ylabel=f"[{unit}]",
              title=("amplitude of " if unit != "Hz" else "") + what)
        a.grid(alpha=0.3)
    drifting = any(r["drift"] > 0.01 for r in rows)
    ax.flat[0].legend(fontsize=8, title="x: still drifting" if drifting else None,
                      title_fontsize=7)
    for r in rows:      # the galloping in-plane mode, on the frequency panel
        if r["mode_k"] != 1:
            ax.flat[4].annotate(f"v{r['mode_k']}", (r["N"], r["f_v_3l4"]),
                                textcoords="offset points", xytext=(5, -10), fontsize=8)
    ax.flat[4].set_title("dominant frequency of v at 3l/4\n(galloping in-plane mode: v1 unless marked)")
    a = ax.flat[5]
    width = 0.8 / len(QUANTITIES)
    if 2 in modes and ref_n != 2:
        for k, (q, what, unit) in enumerate(QUANTITIES):
            vals = [100 * next(r[f"{q}_rel"] for r in rows if r["U"] == U and r["N"] == 2)
                    for U in speeds]
            a.bar(np.arange(len(speeds)) + (k - (len(QUANTITIES) - 1) / 2) * width, vals, width,
                  label=what)
        a.set_xticks(np.arange(len(speeds)), [f"{u:g}" for u in speeds])
        a.axhline(0.0, color="k", lw=0.6)
        a.set_yscale("symlog", linthresh=1.0)
        a.set(xlabel="wind speed U [m/s]", ylabel=f"N = 2 relative to N = {ref_n} [%]",
              title="what the two-mode truncation changes\n(symmetric log scale, linear within 1 %)")
        a.legend(fontsize=7)
        a.grid(alpha=0.3, axis="y")
    else:
        a.axis("off")
    fig.suptitle(f"Limit cycles against the number of sine modes per direction (last {keep:g} s "
                 f"of each run; dotted: the paper's N = 2; n_quad = max(16, 8 N))")
    sc.save_figure(fig, "convergence.png")


def _options(parser):
    parser.add_argument("--speeds", type=speeds, default=None,
                        help="comma list or start:stop:step [m/s] (default 3,5,9,12)")
    parser.add_argument("--modes", type=mode_list, default=None,
                        help="comma list of N (default 1,2,4,8)")


if __name__ == "__main__":
    Scenario.main(run, __doc__, extra=_options)
