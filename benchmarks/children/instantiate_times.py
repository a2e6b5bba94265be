"""Child of benchmarks/native_fmu.py, section 1 (instantiate): six FMU instances in a
fresh process.

Times ``fmi2Instantiate`` .. ``fmi2ExitInitializationMode`` through fmpy's ``FMU2Slave``
(a new ``FMU2Slave`` per instance, so fmpy loads the library each time) six times in a
row from one extraction folder: the first also loads the library (for the pythonfmu FMU,
the embedded interpreter and the kernel's cache), the next five are the steady cost.

    python benchmarks/children/instantiate_times.py FMU

Argument: the .fmu file. Prints one JSON line: the list of the six wall times [s].
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu", help="the .fmu file")
    a = ap.parse_args(argv)
    md = read_model_description(a.fmu)
    folder = extract(a.fmu)
    times = []
    for i in range(6):
        t = time.perf_counter()
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"i{i}")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        times.append(time.perf_counter() - t)
        fmu.terminate()
        fmu.freeInstance()
    print(json.dumps(times))
    return 0


if __name__ == "__main__":
    sys.exit(main())
