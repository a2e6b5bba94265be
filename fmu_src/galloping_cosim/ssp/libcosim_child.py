"""The child process of :func:`galloping_cosim.ssp.run_ssp_libcosim` (``isolate=True``).

    python -m galloping_cosim.ssp.libcosim_child JOB.json

``JOB.json`` (written by the parent): ``ssp`` (package path), ``stop_time`` and ``step``
[s], ``record`` (``"component.variable"`` names), ``rows`` (the .npy file to write: one row
``(time [s], recorded values...)`` per communication point after the start) and ``error``
(the .json file to write instead when the run stops: ``{"type", "message"}``). libcosim's
log goes to this process's stdout, which the parent collects and filters. Exit status: 0
(rows written), 3 (error written); libcosimc 0.0.6 aborts the process (rc 134) when an FMU
fails during initialisation, which is why this runs in a child at all.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .common import SspRunError
from .libcosim_runner import _libcosim_rows


def main(job_path: str) -> int:
    """Run the job in ``job_path``; returns the exit status (0: rows written, 3: error)."""
    job = json.loads(Path(job_path).read_text())
    try:
        rows = _libcosim_rows(Path(job["ssp"]), job["stop_time"], job["step"], job["record"],
                              lambda: None)  # the parent adds the log to the message
    except (SspRunError, KeyError, TypeError, ValueError) as err:
        sys.stdout.flush()
        Path(job["error"]).write_text(json.dumps({"type": type(err).__name__,
                                                  "message": str(err).strip("'\"")}))
        return 3
    np.save(job["rows"], rows)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m galloping_cosim.ssp.libcosim_child JOB.json")
    sys.exit(main(sys.argv[1]))
