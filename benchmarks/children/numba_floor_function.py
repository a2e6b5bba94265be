"""Not a child: the one cached numba function that ``numba_floor.py`` loads.

benchmarks/benchmark.py copies this file into a fresh temporary folder (numba writes its
cache beside the source, in ``__pycache__``), so that the first child run compiles it and
the second only loads it. ``f(x) = x + 1`` (dimensionless): the smallest work that still
goes through numba's dispatcher and cache.
"""
from numba import njit


@njit(cache=True)
def f(x):
    return x + 1.0
