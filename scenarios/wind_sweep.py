"""Wind-speed sweep of the GallopingLine FMU: limit-cycle amplitude and mean of every
modal coordinate against the wind speed (the data of the paper's Fig. 2).

    python scenarios/wind_sweep.py                                  # 40 speeds, 0.5..20 m/s
    python scenarios/wind_sweep.py --speeds 1:20:0.5 --stop-time 600
    python scenarios/wind_sweep.py --speeds 3,5,8 --local-cluster --workers 4
    python scenarios/wind_sweep.py --scheduler tcp://HOST:8786
    python scenarios/wind_sweep.py --set theta0=0.5 --set q_v1_start=0.02

One case per wind speed, run through fmpy ``simulate_fmu`` (communication step ``step``),
in parallel through :func:`study.run_study` (a local process pool, or dask). Per speed
and per modal coordinate (q_v1..q_thetaN) the CSV holds ``<name>_amplitude`` (half peak-
to-peak over t >= keep_from, default the last third) and ``<name>_mean`` (mean over the
same window) [m or rad], with the case's ``U``, ``stop_time``, ``step``, ``keep_from`` and
start values, written to results/wind_sweep.csv as the speeds finish.
"""
from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402  (also puts the repository and fmu_src/ on sys.path)
from galloping import coordinate_names  # noqa: E402

#: the default sweep: 40 speeds, 0.5 to 20 m/s
DEFAULT_SPEEDS = tuple(float(u) for u in np.round(np.linspace(0.5, 20.0, 40), 12))
CASE_SETTINGS = ("stop_time", "step", "keep_from")


def sweep_case(case: dict, fmu: str, modes: int = 2) -> dict:
    """Worker: one wind speed. ``case`` has U [m/s], stop_time [s], step [s], keep_from
    [s] and any FMU start values; returns {name_amplitude, name_mean} per coordinate."""
    names = coordinate_names(modes)
    start = {k: v for k, v in case.items() if k not in CASE_SETTINGS}
    result = common.simulate(fmu, case["stop_time"], case["step"], start_values=start,
                             outputs=names)
    keep = result["time"] >= case["keep_from"]
    amplitudes = common.amplitude_table(result, case["keep_from"], names)
    out = {}
    for name in names:
        out[f"{name}_amplitude"] = amplitudes[name]
        out[f"{name}_mean"] = float(np.mean(result[name][keep]))
    return out


def warm_up_kernel(modes: int = 2) -> None:
    """Load (or compile) the compiled kernel in this process: the FMU's carried physics
    finds it by its content hash, so processes forked from here start without it."""
    from galloping import GallopingModel, LineParameters

    import fmpy.fmi2  # noqa: F401  (the workers inherit it, too)

    GallopingModel(LineParameters(n_modes=modes)).warm_up()


def make_cases(speeds, stop_time: float = 600.0, step: float = 0.05,
               keep_from: float | None = None, **start_values) -> list[dict]:
    """One case dict per wind speed (keep_from None -> the last third)."""
    keep_from = stop_time * 2.0 / 3.0 if keep_from is None else float(keep_from)
    return [{"U": float(U), "stop_time": float(stop_time), "step": float(step),
             "keep_from": keep_from, **start_values} for U in speeds]


def run(speeds=DEFAULT_SPEEDS, stop_time: float = 600.0, step: float = 0.05,
        keep_from: float | None = None, out_csv=common.RESULTS / "wind_sweep.csv",
        scheduler: str | None = None, local_cluster: bool = False,
        n_workers: int | None = None, modes: int = 2, progress: bool = True,
        **start_values) -> list[dict]:
    """Run the sweep (see module docstring); returns the study's rows in speed order."""
    import study
    from wind_sweep import sweep_case as worker   # by its module name, also from __main__

    fmu = common.ensure_fmu(modes)   # built once here, never concurrently by the workers
    if not (scheduler or local_cluster):
        warm_up_kernel(modes)        # forked pool workers inherit the loaded kernel
    cases = make_cases(speeds, stop_time, step, keep_from, **start_values)
    return study.run_study(cases, partial(worker, fmu=str(fmu), modes=modes), Path(out_csv),
                           scheduler=scheduler, local_cluster=local_cluster,
                           n_workers=n_workers, progress=progress)


def parse_speeds(text: str) -> list[float]:
    """'1:20:0.5' (start:stop:step, stop included) or '3,5,8' -> wind speeds [m/s]."""
    if ":" in text:
        start, stop, inc = (float(x) for x in text.split(":"))
        if not inc > 0:
            raise argparse.ArgumentTypeError(f"step {inc} in {text!r}: must be > 0")
        n = int(np.floor((stop - start) / inc + 1e-9)) + 1
        return [float(u) for u in np.round(start + inc * np.arange(max(n, 0)), 12)]
    return [float(x) for x in text.split(",") if x.strip()]


def _setting(text: str):
    name, _, value = text.partition("=")
    if not name or not value:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE")
    return name.strip(), float(value)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speeds", type=parse_speeds, default=list(DEFAULT_SPEEDS),
                    help="start:stop:step or a comma list [m/s] (default 0.5:20:0.5)")
    ap.add_argument("--stop-time", type=float, default=600.0, help="simulated time [s]")
    ap.add_argument("--step", type=float, default=0.05, help="communication step [s]")
    ap.add_argument("--keep-from", type=float, default=None,
                    help="start of the amplitude window [s] (default: the last third)")
    ap.add_argument("--out", default=str(common.RESULTS / "wind_sweep.csv"), help="CSV file")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, help="dask scheduler, tcp://HOST:PORT")
    where.add_argument("--local-cluster", action="store_true", help="run on a dask LocalCluster")
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: cores)")
    ap.add_argument("--modes", type=int, default=2, help="modes per direction of the FMU")
    ap.add_argument("--set", type=_setting, action="append", default=[], metavar="NAME=VALUE",
                    help="FMU start value for every case (repeatable)")
    a = ap.parse_args(argv)
    rows = run(a.speeds, a.stop_time, a.step, a.keep_from, a.out, a.scheduler, a.local_cluster,
               a.workers, a.modes, **dict(a.set))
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
