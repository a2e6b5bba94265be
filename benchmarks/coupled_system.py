"""Speed of the coupled system: wind + line + two towers against the line alone, through
the same master in the same run (goal: the coupled system costs <= 3x the line alone),
and the master's own cost per coupling step.

    python benchmarks/coupled_system.py            # 600 s at 0.01 s coupling steps
    python benchmarks/coupled_system.py --quick    # 60 s

Prints figures; asserts nothing about time (the machines are noisy). The FMUs are built
into a temporary folder from the working tree.
"""
from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from galloping_build import build_fmu
from galloping_cosim.master import CoSimulation
from galloping_cosim.system import COUPLING, system_description

#: goal name -> (comparison, limit): the printout and the verdict read this one table
GOALS = {"coupled / line alone": ("<=", 3.0)}


def _verdict(name: str, value: float) -> str:
    op, limit = GOALS[name]
    ok = value <= limit if op == "<=" else value >= limit
    return f"{'PASS' if ok else 'MISS'} (goal {op} {limit:g})"


def run(stop_time: float = 600.0, step: float = 0.01, repeats: int = 2) -> dict:
    """Best-of-``repeats`` wall times [s] of both runs and the master's cost per step."""
    with tempfile.TemporaryDirectory(prefix="coupled_bench_") as tmp:
        for name in ("GallopingLine", "Tower", "WindGust"):
            build_fmu(name, tmp)
        system = system_description()
        args = system.coupling_arguments(tmp)
        alone = {"fmus": {"line": args["fmus"]["line"]},
                 "start_values": {"line": {"U": 5.0, **args["start_values"]["line"]}}}
        record_coupled = ["line.q_v1", "line.tau", "towerA.u", "towerA.v", "towerB.w"]
        best = {"alone": None, "coupled": None}
        for _ in range(repeats):
            for label, kwargs, record in (("alone", alone, ["line.q_v1", "line.tau"]),
                                          ("coupled", args, record_coupled)):
                with CoSimulation(**kwargs, log_level="error") as cosim:
                    t0 = time.perf_counter()
                    result = cosim.run(stop_time, step, record=record, progress=False,
                                       **COUPLING)
                    wall = time.perf_counter() - t0
                stats = result.stats
                if best[label] is None or wall < best[label]["wall"]:
                    best[label] = {"wall": wall, "steps": stats.steps,
                                   "master_per_step_us": 1e6 * stats.master_time_per_step,
                                   "q_v1_amplitude": 0.5 * float(np.ptp(result["line.q_v1"]))}
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="60 s instead of 600 s")
    ap.add_argument("--step", type=float, default=0.01, help="coupling step [s]")
    a = ap.parse_args(argv)
    stop = 60.0 if a.quick else 600.0
    best = run(stop, a.step)
    ratio = best["coupled"]["wall"] / best["alone"]["wall"]
    print(f"coupled system benchmark: {stop:g} s simulated at {a.step:g} s coupling steps "
          f"(galloping_cosim.ssp.COUPLING: {COUPLING}), best of 2")
    for label in ("alone", "coupled"):
        b = best[label]
        print(f"  {label:8s} wall {b['wall']:7.2f} s = {stop / b['wall']:6.0f}x real time, "
              f"{b['steps']} steps, master's own cost {b['master_per_step_us']:6.1f} us/step, "
              f"q_v1 amplitude {b['q_v1_amplitude']:.4f} m")
    print(f"  coupled / line alone: {ratio:.2f}  {_verdict('coupled / line alone', ratio)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
