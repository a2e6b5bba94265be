"""pythonfmu slave script of the GallopingLine FMU.

A shim: it constructs the adapter that this FMU carries in its own resources folder
(galloping_fmi/line.py over the galloping physics package), imported under a
content-derived name, so that the FMU runs the code it carries even when the host has
another version imported, and each of several FMUs in one process runs its own.
pythonfmu finds the class by the literal line ``class <Name>(Fmi2Slave):``.
"""
import importlib.util
import os
import sys

from pythonfmu import Fmi2Slave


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
        return _carried_adapter(resources).GallopingLineAdapter(**kwargs)

    def do_step(self, current_time, step_size):  # never called: __new__ returns the adapter
        raise NotImplementedError
