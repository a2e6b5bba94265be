"""Child of benchmarks/benchmark.py, section 3 (start-up): numba's own start-up in a fresh
process, the floor under the warm instantiate figure.

Loads what an fmpy host has loaded already (numpy, fmpy.fmi2), then times ``import
numba`` plus loading one ``@njit(cache=True)`` function from a module file and calling it
once. The parent copies ``numba_floor_function.py`` (next to this file) into a fresh
folder and runs this child twice there: the first run compiles and caches the function,
the second, the one reported, only loads it from the cache.

    python benchmarks/children/numba_floor.py MODULE_FILE

Argument: the copied module file (it defines ``f``). Prints one JSON line::

    {"seconds": s}

(the wall time [s] of the import, the cache load and the call).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time

import fmpy.fmi2  # noqa: F401   what an fmpy host has loaded already
import numpy  # noqa: F401


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("module_file", help="a copy of numba_floor_function.py (defines f)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    import numba  # noqa: F401
    spec = importlib.util.spec_from_file_location("numba_floor", a.module_file)
    module = importlib.util.module_from_spec(spec)
    sys.modules["numba_floor"] = module
    spec.loader.exec_module(module)
    module.f(1.0)                                # one cached function: load, no compile
    print(json.dumps({"seconds": time.perf_counter() - t0}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
