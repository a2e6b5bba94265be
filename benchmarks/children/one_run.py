"""Child of benchmarks/benchmark.py, section 6 (memory): peak resident memory of one
simulation in a fresh process.

Runs ``fmpy.simulate_fmu`` on the FMU for STOP_TIME seconds at a 0.05 s output interval,
wind speed U = 5 m/s (all outputs recorded), then reads the process's peak resident set.

    python benchmarks/children/one_run.py FMU STOP_TIME

Arguments: the .fmu file; the stop time [s]. Prints one JSON line::

    {"maxrss_kib": KiB}

(``ru_maxrss`` of ``getrusage(RUSAGE_SELF)``: kibibytes on Linux).
"""
from __future__ import annotations

import argparse
import json
import resource
import sys

from fmpy import simulate_fmu


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu", help="the .fmu file")
    ap.add_argument("stop_time", type=float, help="simulated time [s]")
    a = ap.parse_args(argv)
    simulate_fmu(a.fmu, stop_time=a.stop_time, output_interval=0.05, start_values={"U": 5.0})
    print(json.dumps({"maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
