"""Default scenario: the GallopingLine FMU alone, 600 s at a constant wind of 5 m/s.

    python scenarios/default_run.py [--U 5.0] [--stop-time 600] [--step 0.01] [--show]

Builds the FMU if needed, simulates it through fmpy, prints the limit-cycle amplitudes
of the six modal coordinates (half peak-to-peak over the last third) and the wall time,
and writes results/default_run.csv and results/default_run.png.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from galloping_build import ensure_fmu
from galloping_cosim.results import Stopwatch, amplitude_table, results_dir, save_csv, simulate
from galloping_cosim.scenario import check_out, check_times, failing_clearly, number

MODAL = ["q_v1", "q_v2", "q_w1", "q_w2", "q_theta1", "q_theta2"]
SPAN = ["v_l2", "w_l2", "v_3l4", "w_3l4", "theta_3l4", "tau", "FA_y", "alpha_l2"]
UNITS = {"q_theta1": "rad", "q_theta2": "rad", "theta_3l4": "rad", "tau": "N", "FA_y": "N",
         "alpha_l2": "rad"}


def run(U: float = 5.0, stop_time: float = 600.0, step: float = 0.01, out_dir=None,
        show_plot: bool = False, **start_values):
    """Simulate and report; returns (fmpy result array, amplitudes dict, wall time [s])."""
    fmu = ensure_fmu("GallopingLine")
    with Stopwatch() as sw:
        result = simulate(fmu, stop_time, step, start_values={"U": U, **start_values},
                                 outputs=MODAL + SPAN)
    keep_from = stop_time * 2.0 / 3.0
    amps = amplitude_table(result, keep_from, MODAL + SPAN)
    print(f"GallopingLine, U = {U} m/s, {stop_time:g} s at {step:g} s steps: "
          f"wall time {sw.seconds:.2f} s ({stop_time / sw.seconds:.0f}x real time)")
    print(f"limit-cycle amplitudes (half peak-to-peak, t >= {keep_from:g} s):")
    for name, a in amps.items():
        print(f"  {name:10s} {a:12.5g} {UNITS.get(name, 'm')}")
    out_dir = results_dir() if out_dir is None else Path(out_dir)
    save_csv(result, out_dir / "default_run.csv")
    plot(result, U, out_dir / "default_run.png", show_plot)
    print(f"wrote {out_dir / 'default_run.csv'} and {out_dir / 'default_run.png'}")
    return result, amps, sw.seconds


def plot(result, U, path, show=False):
    """Modal histories and the midspan / 3l/4 trajectories in the cross-section plane."""
    import matplotlib
    if not show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result["time"]
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    for name in ("q_v1", "q_v2"):
        ax[0, 0].plot(t, result[name], label=name, lw=0.8)
    for name in ("q_w1", "q_w2"):
        ax[0, 1].plot(t, result[name], label=name, lw=0.8)
    for name in ("q_theta1", "q_theta2"):
        ax[1, 0].plot(t, result[name], label=name, lw=0.8)
    last = t >= t[-1] - 30.0
    for where, label in (("l2", "x = l/2"), ("3l4", "x = 3l/4")):
        ax[1, 1].plot(result[f"w_{where}"][last], result[f"v_{where}"][last], label=label)
    ax[0, 0].set(title="in-plane modal coordinates", xlabel="t [s]", ylabel="q_v [m]")
    ax[0, 1].set(title="out-of-plane modal coordinates", xlabel="t [s]", ylabel="q_w [m]")
    ax[1, 0].set(title="torsional modal coordinates", xlabel="t [s]", ylabel="q_theta [rad]")
    ax[1, 1].set(title="trajectory, last 30 s", xlabel="w (downwind) [m]", ylabel="v (up) [m]")
    ax[1, 1].set_aspect("equal", adjustable="datalim")
    for a in ax.flat:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(f"GallopingLine FMU, U = {U} m/s (Table 1 span, calibrated default aerodynamics)")
    fig.savefig(path, dpi=110)
    if show:
        plt.show()
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--U", type=number("m/s"), default=5.0,
                    help="wind speed [m/s] (the FMU refuses one out of its range)")
    ap.add_argument("--stop-time", type=number("s", above=0), default=600.0,
                    help="simulated time [s]")
    ap.add_argument("--step", type=number("s", above=0), default=0.01,
                    help="communication step [s]")
    ap.add_argument("--out", default=None, help="output folder (default results/)")
    ap.add_argument("--show", action="store_true", help="show the plot window")
    a = ap.parse_args(argv)
    check_out(ap, results_dir() if a.out is None else a.out)
    check_times(ap, vars(a))
    with failing_clearly(ap):   # the FMU refuses U: its message, exit code 2
        run(a.U, a.stop_time, a.step, a.out, a.show)


if __name__ == "__main__":
    main()
