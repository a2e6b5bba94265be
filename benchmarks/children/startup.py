"""Child of benchmarks/benchmark.py, section 3 (start-up): the first FMU instance of a
fresh process.

Times, through fmpy's ``FMU2Slave``, ``fmi2Instantiate`` alone (for the pythonfmu FMU:
the embedded interpreter, the model module and the kernel loaded, compiled when the
kernel cache is empty) and the first ``fmi2DoStep`` of 0.05 s after
``fmi2SetupExperiment`` .. ``fmi2ExitInitializationMode``.

    python benchmarks/children/startup.py FMU

Argument: the .fmu file. The parent chooses the kernel cache through the environment
(``GALLOPING_CACHE_DIR``). Prints one JSON line::

    {"instantiate": s, "first_step": s, "folder": "fmpy's extraction folder"}

(wall times [s]; the folder is left in place so that the parent can tell two runs used
different ones).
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
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="startup")
    t0 = time.perf_counter()
    fmu.instantiate()
    t1 = time.perf_counter()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t2 = time.perf_counter()
    fmu.doStep(0.0, 0.05)
    t3 = time.perf_counter()
    fmu.terminate()
    fmu.freeInstance()
    print(json.dumps({"instantiate": t1 - t0, "first_step": t3 - t2, "folder": str(folder)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
