"""Deprecated: the native build moved to :mod:`galloping_build.native` (this shim goes in
the next release).

    from galloping_build.native import build_native_fmu     # instead of galloping_native.build

Every name this module had is re-exported from its new place (the variable table's
registry: :mod:`galloping_build.registry`; the notes of the documentation page:
:mod:`galloping_build.documentation`).
"""
from __future__ import annotations

import warnings

from galloping_build.documentation import NATIVE_HOST_NOTE, NATIVE_STATUS_NOTE
from galloping_build.native import (C_SOURCES, NativeBuildError, _c_double, _c_string, _compile,
                                    _platform_folder, base_model_description, build_native_fmu,
                                    contract_headers, find_c_compiler, generated_headers,
                                    kernel_header, model_table_header, native_file_name,
                                    native_identifier)
from galloping_build.registry import REGISTRY

_NATIVE = [e for e in REGISTRY.values() if e.kind == "native"]
#: The pythonfmu FMUs that have a native twin (old name; see galloping_build.registry).
NATIVE_FMUS = tuple(e.twin_of for e in _NATIVE)
#: Model file of each native FMU in C_SOURCES, by its twin's name (old name).
MODEL_FILES = {e.twin_of: e.model_file for e in _NATIVE}
#: per model: its generated contract header and the function that writes it (old name).
CONTRACT_HEADERS = {e.twin_of: e.contract_header for e in _NATIVE}

__all__ = ["CONTRACT_HEADERS", "C_SOURCES", "MODEL_FILES", "NATIVE_FMUS", "NATIVE_HOST_NOTE",
           "NATIVE_STATUS_NOTE", "NativeBuildError", "base_model_description", "build_native_fmu",
           "contract_headers", "find_c_compiler", "generated_headers", "kernel_header",
           "model_table_header", "native_file_name", "native_identifier"]

warnings.warn("galloping_native.build is deprecated: import from galloping_build.native",
              DeprecationWarning, stacklevel=2)
