"""Native FMUs: the package's kernel compiled ahead of time with a C FMI layer, so that the
FMU runs in any FMI importer without Python (``python build_fmu.py --native``).

``aot``: the kernel's entry points as position-independent object code (numba, llvmlite);
``c/``: the one FMI core and the model files. The FMU itself (variable table, generated C
headers, compile, pack) is built by ``galloping_build.native``; ``build`` here is a
deprecated shim over it. This package imports nothing of the build or the helpers above it.
"""
