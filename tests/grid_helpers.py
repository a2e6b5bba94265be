"""What the two federation test modules (test_grid_federation, test_grid_flashover) share:
the subprocesses' environment, the CSV completeness check, and the grid's loadings computed
by pandapower directly (the independent answer the grid federate's are checked against)."""
import csv
import os
from pathlib import Path

import galloping_grid
from galloping_grid import interface as itf

PACKAGE_ROOT = str(Path(galloping_grid.__file__).resolve().parent.parent)
#: the subprocesses import the same galloping_grid as the tests
ENV = {"PYTHONPATH": os.pathsep.join(p for p in (PACKAGE_ROOT, os.environ.get("PYTHONPATH"))
                                     if p)}


def assert_complete_csv(path):
    """Every line ends with a newline and has the header's number of fields; returns the
    number of data rows."""
    text = Path(path).read_text()
    assert text.endswith("\n"), path
    rows = list(csv.reader(text.splitlines()))
    assert len(rows) >= 1 and all(len(r) == len(rows[0]) for r in rows), path
    return len(rows) - 1


def pandapower_loadings(line=itf.GALLOPING_CIRCUIT):
    """Loadings [%] of the CIGRE HV lines with every line in ('all_in') and with ``line``
    out ('3-4_out'), from pandapower directly."""
    import pandapower as pp
    import pandapower.networks as pn

    out = {}
    for label, open_line in (("all_in", None), ("3-4_out", line)):
        net = pn.create_cigre_network_hv()
        if open_line:
            net.line.loc[net.line.name == open_line, "in_service"] = False
        pp.runpp(net, numba=False)
        out[label] = dict(zip(net.line.name, net.res_line.loading_percent))
    return out


def run_to_end(config, timeout=120.0):
    """Launch a federation (``galloping_grid.run.Launcher``) from ``config``, wait for its end
    and print its summary; returns the launcher's result."""
    from galloping_grid.run import Launcher

    with Launcher(config, timeout=timeout) as launcher:
        result = launcher.start().wait()
    print(result.summary())
    return result
