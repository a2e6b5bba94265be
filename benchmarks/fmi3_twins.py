"""The FMI 3.0 native FMUs against their FMI 2.0 twins: the same core behind another front
end, so the cost should be the same; this prints it.

For GallopingLineNative (2 modes), TowerNative and WindGustNative, both versions built
from the working tree in one run (same machine, same moment):

1. **600 s at 0.01 s through fmpy.simulate_fmu**: wall time of each version (best of
   ``--repeat``) recording all its outputs (FMI 3.0: the arrays too), and the FMI 3.0 FMU
   recording only its twin's outputs; the ratios to FMI 2.0, and whether the outputs are
   identical;
2. **one doStep + one get of every output** through fmpy's low-level slaves
   (``FMU2Slave.doStep`` + ``getReal``, ``FMU3Slave.doStep`` + ``getFloat64``; ctypes
   included), mean over ``--steps`` steps of 0.01 s, and the ratio.

    python benchmarks/fmi3_twins.py [--steps 20000] [--repeat 3]

Needs a C compiler (as ``build_fmu.py --fmi3``). Timings are noisy on a shared machine:
read the ratios, measured in one run.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

NAMES = ("GallopingLine", "Tower", "WindGust")


def simulate_seconds(path: Path, repeat: int, output=None):
    """(best wall time [s] of a 600 s run at 0.01 s, its result); ``output``: the
    variables recorded (None: every output)."""
    from fmpy import simulate_fmu

    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = simulate_fmu(str(path), stop_time=600.0, output_interval=0.01, output=output)
        best = min(best, time.perf_counter() - start)
    return best, result


def step_microseconds(path: Path, steps: int) -> float:
    """Mean wall time [us] of one doStep of 0.01 s and one get of every output."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(path))
    fmi3 = md.fmiVersion == "3.0"
    outputs = [v.valueReference for v in md.modelVariables
               if v.causality == "output" and not getattr(v, "dimensions", None)]
    cls = FMU3Slave if fmi3 else FMU2Slave
    fmu = cls(guid=md.guid, unzipDirectory=extract(str(path)),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    get = fmu.getFloat64 if fmi3 else fmu.getReal
    t, h = 0.0, 0.01
    start = time.perf_counter()
    for _ in range(steps):
        fmu.doStep(t, h)
        get(outputs)
        t += h
    elapsed = time.perf_counter() - start
    fmu.terminate()
    fmu.freeInstance()
    return 1e6 * elapsed / steps


def main(argv=None) -> int:
    from galloping_build import build_native_fmu

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps of the doStep timing")
    parser.add_argument("--repeat", type=int, default=3, help="600 s runs per FMU (best taken)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="fmi3_twins_") as tmp:
        print(f"{'FMU':<22}{'600 s FMI 2.0':>14}{'FMI 3.0':>10}{'ratio':>7}{'twin outputs':>14}"
              f"{'ratio':>7}{'identical':>11}{'step FMI 2.0':>14}{'FMI 3.0':>10}{'ratio':>7}")
        for name in NAMES:
            fmi2 = build_native_fmu(name, tmp)
            fmi3 = build_native_fmu(name, tmp, fmi_version=3)
            s2, r2 = simulate_seconds(fmi2, args.repeat)
            s3, _ = simulate_seconds(fmi3, args.repeat)
            t3, r3 = simulate_seconds(fmi3, args.repeat, output=list(r2.dtype.names[1:]))
            same = len(r2) == len(r3) and all(np.array_equal(r2[f], r3[f]) for f in r2.dtype.names)
            u2 = step_microseconds(fmi2, args.steps)
            u3 = step_microseconds(fmi3, args.steps)
            print(f"{name + 'Native':<22}{s2:>12.3f} s{s3:>8.3f} s{s3 / s2:>7.2f}{t3:>12.3f} s"
                  f"{t3 / s2:>7.2f}{str(same):>11}"
                  f"{u2:>11.1f} us{u3:>7.1f} us{u3 / u2:>7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
