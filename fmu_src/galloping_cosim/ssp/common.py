"""What the two SSP runners share: their error and their result array.

Both :func:`~galloping_cosim.ssp.run_ssp_libcosim` and
:func:`~galloping_cosim.ssp.run_ssp_fmpy` return a structured array with ``time`` [s] and
one float field per recorded ``"component.variable"`` (in that variable's own unit), and
raise :class:`SspRunError` when a run stops before its stop time.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np


class SspRunError(RuntimeError):
    """A co-simulation of an SSP package stopped before its stop time."""


def _structured(rows: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Rows ``(time [s], value per name...)`` as a structured array with fields ``time``
    and ``names`` (float64 each)."""
    dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in names])
    out = np.empty(len(rows), dtype=dtype)
    out["time"] = rows[:, 0]
    for i, n in enumerate(names, start=1):
        out[n] = rows[:, i]
    return out


__all__ = ["SspRunError"]
