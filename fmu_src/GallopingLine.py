"""pythonfmu slave script of the GallopingLine FMU.

A shim: it constructs the adapter that this FMU carries in its own resources folder
(galloping_fmi/line.py over the galloping physics package), imported under a
content-derived name, so that the FMU runs the code it carries even when the host has
another version imported, and each of several FMUs in one process runs its own.
pythonfmu finds the class by the literal line ``class <Name>(Fmi2Slave):``.
"""
# first: give back the reference that pythonfmu 0.7.0 takes from this module's globals at
# every instantiate, and hold its PyState (see galloping_fmi/exit_guard.py)
from galloping_fmi.exit_guard import protect_process

protect_process(globals())

import importlib.util  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402

from pythonfmu import Fmi2Slave  # noqa: E402


def _carried_adapter(resources):
    """galloping_fmi.line from this FMU's resources folder (via galloping_fmi/carried.py)."""
    path = os.path.join(resources, "galloping_fmi", "carried.py")
    spec = importlib.util.spec_from_file_location("galloping_fmi_carried_loader", path)
    loader = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(loader)
    package = loader.load_package(os.path.join(resources, "galloping_fmi"))
    return importlib.import_module(package.__name__ + ".line")


class GallopingLine(Fmi2Slave):
    """Entry point for pythonfmu; every instance is a carried GallopingLineAdapter."""

    def __new__(cls, **kwargs):
        resources = kwargs.get("resources") or sys.path[0]
        instance = _carried_adapter(resources).GallopingLineAdapter(**kwargs)
        instance.entry_class = cls  # the class object pythonfmu holds a reference to
        return instance

    def do_step(self, current_time, step_size):  # never called: __new__ returns the adapter
        raise NotImplementedError
