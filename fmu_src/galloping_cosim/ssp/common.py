"""What the two SSP runners share: their error and their result array.

Both :func:`~galloping_cosim.ssp.run_ssp_libcosim` and
:func:`~galloping_cosim.ssp.run_ssp_fmpy` return a structured array with ``time`` [s] and
one float field per recorded ``"component.variable"`` (in that variable's own unit), and
raise :class:`SspRunError` when a run stops before its stop time.
"""
from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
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


@contextmanager
def _captured_output():
    """Collect what C code writes to file descriptors 1 and 2 (libcosim's Boost.Log and
    ecos's spdlog console sinks write to stdout) while the block runs; yields a function
    returning the text so far (its ``.size()``: the bytes so far, a cheap test for news),
    which keeps the whole text as ``.final`` once the block ends (the runners then give
    it back to the caller's stdout, filtered by level)."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(1), os.dup(2)]
    tmp = tempfile.TemporaryFile(mode="w+b")
    os.dup2(tmp.fileno(), 1)
    os.dup2(tmp.fileno(), 2)

    def text() -> str:
        tmp.flush()
        tmp.seek(0)
        return tmp.read().decode("utf-8", "replace")
    text.size = lambda: os.fstat(tmp.fileno()).st_size
    try:
        yield text
    finally:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        text.final = text()
        tmp.close()


__all__ = ["SspRunError"]


def fmi_versions(ssp_path: Path | str) -> dict[str, str]:
    """The FMUs of an SSP package (their path in it) -> the ``fmiVersion`` of each one's
    modelDescription.xml ("2.0", "3.0")."""
    import io
    import zipfile
    from xml.etree import ElementTree as ET

    versions = {}
    with zipfile.ZipFile(ssp_path) as package:
        for name in package.namelist():
            if name.endswith(".fmu"):
                with zipfile.ZipFile(io.BytesIO(package.read(name))) as fmu:
                    root = ET.fromstring(fmu.read("modelDescription.xml"))
                versions[name] = root.get("fmiVersion")
    return versions


def refuse_fmi3(ssp_path: Path, engine: str) -> None:
    """ValueError naming the FMI 3.0 FMUs of a package, for an engine that runs FMI 1.0 and
    2.0 only (libcosimpy 0.0.6 crashes loading one; fmpy 0.3.32's simulate_ssp makes every
    component an FMI 2.0 slave). A path that is not a file passes (the engine reports it)."""
    if not Path(ssp_path).is_file():
        return
    fmi3 = [name for name, version in fmi_versions(ssp_path).items() if version != "2.0"]
    if fmi3:
        raise ValueError(f"{Path(ssp_path).name}: {engine} cannot run FMI 3.0 FMUs "
                         f"({', '.join(sorted(fmi3))}): run the package with run_ssp_ecos, or "
                         "write the FMI 2.0 package (docs/fmi3.md)")
