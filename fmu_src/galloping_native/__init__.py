"""Native FMUs: the package's kernel compiled ahead of time with a C FMI layer, so that the
FMU runs in any FMI importer without Python (``python build_fmu.py --native``).

``aot``: the kernel's entry points as position-independent object code (numba, llvmlite);
``build``: the FMU (variable table, generated C header, compile, pack); ``c/``: the one
FMI core and the model files.
"""
