"""Child of benchmarks/benchmark.py, sections 4 and 6 (sweep, its memory): the wind sweep
in a fresh process.

Runs ``galloping_cosim.sweep.run`` (the local process pool, 0.05 s communication steps)
over the given wind speeds, writes its CSV, and measures its wall time, the CPU time of
its worker processes and the peak resident memory of this process and of its largest
worker.

    python benchmarks/children/sweep.py SPEEDS_JSON STOP_TIME OUT_CSV

Arguments: the wind speeds [m/s] as a JSON list; the stop time of each run [s]; the CSV
file to write. Prints one JSON line::

    {"wall": s, "ok": runs with status "ok", "children_cpu": s,
     "self_maxrss_kib": KiB, "children_maxrss_kib": KiB}

(``children_cpu``: user + system time of the finished workers; the two ``maxrss``:
``ru_maxrss`` of ``getrusage`` for RUSAGE_SELF and RUSAGE_CHILDREN, the largest single
worker, kibibytes on Linux).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

from galloping_cosim import sweep as wind_sweep


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("speeds", type=json.loads, help="wind speeds [m/s], a JSON list")
    ap.add_argument("stop_time", type=float, help="simulated time of each run [s]")
    ap.add_argument("out_csv", help="the sweep's CSV file")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    c0 = os.times()
    rows = wind_sweep.run(a.speeds, stop_time=a.stop_time, step=0.05, out_csv=a.out_csv,
                          progress=False)
    wall = time.perf_counter() - t0
    c1 = os.times()
    print(json.dumps({"wall": wall, "ok": sum(r["status"] == "ok" for r in rows),
                      "children_cpu": (c1.children_user - c0.children_user)
                                      + (c1.children_system - c0.children_system),
                      "self_maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                      "children_maxrss_kib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
