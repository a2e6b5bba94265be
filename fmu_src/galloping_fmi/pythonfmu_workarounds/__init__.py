"""Work-arounds for defects of pythonfmu 0.7.0, in one place.

Every FMU of the project is built with pythonfmu 0.7.0 and carries its C++ export
library. That version has defects that crash or corrupt the host process; each module
here counters one of them and checks, before it acts, that the running pythonfmu is the
version it was written for (:func:`applies`):

- ``exit_guard``: two reference-counting defects of the export library (a double release
  of its ``PyState`` at exit, one foreign reference released per instantiate);
- ``fatal``: the export library releases its references twice after a Python exception
  (``cleanPyObject()`` on the error path and again in ``fmi2FreeInstance``);
- ``importer_log``: the export library calls the importer's logger only while debug
  logging is on, so with ``loggingOn`` false (fmpy's default) warnings, discards and
  errors vanished; it hands those to the importer's callback itself;
- ``carried``: pythonfmu keeps the FMU's modules in ``sys.modules`` and puts
  ``resources/`` on ``sys.path``, so an FMU would run the host's version of a package it
  carries; it imports the carried packages under content-derived names instead.

When they can go: ``exit_guard``, ``fatal`` and ``importer_log`` once a pythonfmu release
fixes the export library (then :func:`applies` turns them off by itself, since the version
differs, and the exit tests and ``tests/test_refusals.py`` show whether the new release is
clean); ``carried`` stays as long as an FMU
must run its own copy of the physics inside a host that imports another.
This package imports only the standard library.
"""
from __future__ import annotations

import functools

#: The pythonfmu release these work-arounds were written for and measured against.
WRITTEN_FOR = "0.7.0"


@functools.lru_cache(maxsize=1)
def pythonfmu_version() -> str | None:
    """Version of the pythonfmu package importable here, or None when it is absent.

    Read from the package's own ``_version.py`` (found with ``find_spec``, not imported):
    inside an FMU that is the copy in ``resources/pythonfmu``, built together with the
    binary, and a C/C++ importer's ``PYTHONPATH`` usually has no pythonfmu metadata (the
    guard was then off and such hosts crashed at exit). The installed metadata is the
    fallback.
    """
    try:
        import importlib.util
        import os
        import re

        try:
            spec = importlib.util.find_spec("pythonfmu")
        except (ImportError, ValueError):
            spec = None
        if spec is not None and spec.origin:
            path = os.path.join(os.path.dirname(spec.origin), "_version.py")
            try:
                with open(path, encoding="utf-8") as fh:
                    match = re.search(r"__version__\s*=\s*[\"']([^\"']+)[\"']", fh.read())
                if match:
                    return match.group(1)
            except OSError:
                pass
        from importlib.metadata import PackageNotFoundError, version
        try:
            return version("pythonfmu")
        except PackageNotFoundError:
            return None
    except Exception:  # pragma: no cover - never raise inside an FMU
        return None


def applies() -> bool:
    """True when the importable pythonfmu is the version the work-arounds were written for.

    The exit guard and the fatal-path reference fix patch reference counts of pythonfmu's
    binary: on any other version they would be wrong, so they do nothing (and say so).
    """
    return pythonfmu_version() == WRITTEN_FOR
