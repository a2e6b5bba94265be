"""Wind-speed sweep of the GallopingLine FMU: limit-cycle amplitude and mean of every
modal coordinate against the wind speed (the data of the paper's Fig. 2).

    python scenarios/wind_sweep.py                                  # 40 speeds, 0.5..20 m/s
    python scenarios/wind_sweep.py --speeds 1:20:0.5 --stop-time 600
    python scenarios/wind_sweep.py --speeds 3,5,8 --local-cluster --workers 4
    python scenarios/wind_sweep.py --scheduler tcp://HOST:8786
    python scenarios/wind_sweep.py --set theta0=0.5 --set q_v1_start=0.02

One case per wind speed, run through fmpy ``simulate_fmu`` (communication step ``step``),
in parallel through :func:`galloping_cosim.study.run_study` (a local process pool, or dask). Per speed
and per modal coordinate (q_v1..q_thetaN) the CSV holds ``<name>_amplitude`` (half peak-
to-peak over t >= keep_from, default the last third) and ``<name>_mean`` (mean over the
same window) [m or rad], with the case's ``U``, ``stop_time``, ``step``, ``keep_from`` and
start values, written to results/wind_sweep.csv as the speeds finish.
"""
from __future__ import annotations

import argparse
import sys

from galloping import coordinate_names
from galloping.parameters import MAX_MODES
from galloping_cosim import sweep
from galloping_cosim.results import results_dir
from galloping_cosim.scenario import check_out, check_times, failing_clearly, number, speeds


def _setting(text: str):
    name, _, value = text.partition("=")
    if not name or not value:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE")
    return name.strip(), number()(value)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speeds", type=speeds, default=list(sweep.DEFAULT_SPEEDS),
                    help="start:stop:step or a comma list [m/s] (default 0.5:20:0.5)")
    ap.add_argument("--stop-time", type=number("s", above=0), default=600.0,
                    help="simulated time [s]")
    ap.add_argument("--step", type=number("s", above=0), default=0.05,
                    help="communication step [s]")
    ap.add_argument("--keep-from", type=number("s", at_least=0), default=None,
                    help="start of the amplitude window [s] (default: the last third)")
    ap.add_argument("--out", default=str(results_dir() / "wind_sweep.csv"), help="CSV file")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, help="dask scheduler, tcp://HOST:PORT")
    where.add_argument("--local-cluster", action="store_true", help="run on a dask LocalCluster")
    ap.add_argument("--workers", type=number(at_least=1, integer=True), default=None,
                    help="worker processes (default: cores)")
    ap.add_argument("--modes", type=number(at_least=1, at_most=MAX_MODES, integer=True), default=2,
                    help="modes per direction of the FMU")
    ap.add_argument("--set", type=_setting, action="append", default=[], metavar="NAME=VALUE",
                    help="FMU start value for every case (repeatable)")
    a = ap.parse_args(argv)
    check_out(ap, a.out, file=True)
    check_times(ap, vars(a))
    with failing_clearly(ap):
        rows = sweep.run(a.speeds, a.stop_time, a.step, a.keep_from, a.out, a.scheduler,
                         a.local_cluster, a.workers, a.modes, **dict(a.set))
    names = coordinate_names(a.modes)
    print("U [m/s] " + " ".join(f"{n:>10s}" for n in names) + "   (amplitude, m or rad)")
    for r in rows:
        cells = (f"{r[n + '_amplitude']:10.4g}" if r["status"] == "ok" else f"{'failed':>10s}"
                 for n in names)
        print(f"{r['U']:7.2f} " + " ".join(cells))
    print(f"wrote {a.out}")
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
