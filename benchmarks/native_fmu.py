"""The native FMU against the pythonfmu FMU: start-up, cost per step, a long run.

Prints, for GallopingLineNative.fmu and GallopingLine.fmu built from the working tree in
one run (same machine, same moment):

1. **instantiate**: fmi2Instantiate .. fmi2ExitInitializationMode through fmpy's
   ``FMU2Slave`` (fmpy loads the library for each), in a fresh process (the first
   instance: library and, for pythonfmu, the embedded interpreter and the kernel's cache
   loaded), and the mean of the next 5 instances in that process; for the native FMU also
   in C (the same calls alone, mean of 100);
2. **cost per fmi2DoStep above the physics** (native; goal <= 0.5 us): a C program
   (``native_step_cost.c``) times the compiled kernel's step ``gl_step`` alone and the
   FMU's ``fmi2DoStep``, which calls it, on the same state; one RK4 sub-step per call;
   and, through fmpy (ctypes included), the time per ``doStep`` of both FMUs;
3. **600 s at 0.01 s through fmpy.simulate_fmu**: wall time of each FMU, and the largest
   difference between their outputs.

    python benchmarks/native_fmu.py [--steps 200000] [--repeat 3]

Needs a C compiler (as ``build_fmu.py --native``).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

def instantiate_times(fmu: Path) -> tuple[float, float]:
    """(first, mean of the next 5) instantiate .. exitInitializationMode wall times [s] in
    a fresh process: the child ``children/instantiate_times.py``."""
    p = subprocess.run([sys.executable, str(HERE / "children" / "instantiate_times.py"), str(fmu)],
                       capture_output=True, text=True, check=True)
    times = json.loads(p.stdout.strip().splitlines()[-1])
    return times[0], float(np.mean(times[1:]))


def fmpy_step_time(fmu: Path, steps: int = 20000) -> float:
    """Seconds per doStep through fmpy's FMU2Slave (ctypes), dt = 0.005 s (one sub-step)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    t = time.perf_counter()
    for i in range(steps):
        s.doStep(i * 0.005, 0.005)
    elapsed = (time.perf_counter() - t) / steps
    s.terminate()
    s.freeInstance()
    return elapsed


def kernel_overhead(native_fmu: Path, steps: int) -> dict:
    """Run native_step_cost.c against the FMU's library: kernel step, fmi2DoStep, difference [us]."""
    import fmpy
    from fmpy import read_model_description

    from galloping import GallopingModel, LineParameters
    from galloping_build import find_c_compiler
    from galloping_native import aot

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        objects = aot.compile_objects(tmp)
        exe = tmp / "native_step_cost"
        headers = Path(fmpy.__file__).resolve().parent / "c-code"
        subprocess.run([find_c_compiler(), "-O2", "-std=c99", f"-I{tmp}", f"-I{headers}", "-o", str(exe),
                        str(HERE / "native_step_cost.c"), *map(str, objects), "-lm", "-ldl"],
                       check=True, capture_output=True, text=True)
        import zipfile
        with zipfile.ZipFile(native_fmu) as z:
            z.extractall(tmp / "fmu")
        library = next((tmp / "fmu" / "binaries" / "linux64").glob("*.so"))
        raw = GallopingModel.raw_parameters(LineParameters())
        guid = read_model_description(str(native_fmu)).guid
        p = subprocess.run([str(exe), str(library), guid, str(steps), "0.005", *map(repr, raw.tolist())],
                           capture_output=True, text=True, check=True)
    return {k: float(v) for k, v in (line.split() for line in p.stdout.splitlines())}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200000, help="steps per timing round of the C program")
    parser.add_argument("--repeat", type=int, default=3, help="600 s runs per FMU (best is printed)")
    args = parser.parse_args(argv)
    from fmpy import simulate_fmu

    from galloping_build import build_fmu, build_native_fmu

    with tempfile.TemporaryDirectory() as tmp:
        pythonfmu = build_fmu("GallopingLine", tmp)
        native = build_native_fmu("GallopingLine", tmp)
        print(f"# {native.name} vs {pythonfmu.name}, built from the working tree")
        print("\n## 1. instantiate .. exitInitializationMode (fmpy FMU2Slave)")
        for fmu in (native, pythonfmu):
            first, later = instantiate_times(fmu)
            print(f"{fmu.stem:22s} first in a fresh process {first * 1e3:9.2f} ms, next 5: {later * 1e3:8.3f} ms each")
        cost = kernel_overhead(native, args.steps)
        print(f"{native.stem:22s} in C, fmi2Instantiate .. fmi2ExitInitializationMode: "
              f"{cost['instantiate_ms']:.3f} ms each (mean of 100)")
        print("\n## 2. cost per fmi2DoStep (dt = 5 ms: one RK4 sub-step)")
        print(f"native, in C: kernel gl_step {cost['kernel_step_us']:.3f} us, fmi2DoStep {cost['fmi2DoStep_us']:.3f} us, "
              f"above the physics {cost['overhead_us']:.3f} us (goal <= 0.5 us)")
        for fmu in (native, pythonfmu):
            print(f"{fmu.stem:22s} through fmpy (ctypes) {fmpy_step_time(fmu) * 1e6:8.2f} us per doStep")
        print("\n## 3. 600 s at 0.01 s through fmpy.simulate_fmu (best of %d)" % args.repeat)
        results, best = {}, {}
        for fmu in (native, pythonfmu):
            runs = []
            for _ in range(args.repeat):
                t = time.perf_counter()
                results[fmu.stem] = simulate_fmu(str(fmu), stop_time=600.0, output_interval=0.01)
                runs.append(time.perf_counter() - t)
            best[fmu.stem] = min(runs)
            print(f"{fmu.stem:22s} {best[fmu.stem]:7.3f} s")
        a, b = results[pythonfmu.stem], results[native.stem]
        worst = max(float(np.max(np.abs(a[n] - b[n]))) / max(float(np.max(np.abs(a[n]))), 1e-300)
                    for n in a.dtype.names)
        print(f"ratio pythonfmu / native: {best[pythonfmu.stem] / best[native.stem]:.1f}; "
              f"largest output difference {worst:.3g} (relative to each output's largest value)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
