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
                                    find_c_compiler, generated_headers, kernel_header,
                                    model_table_header, native_file_name, native_identifier,
                                    range_of)
from galloping_build.registry import REGISTRY

#: The pythonfmu FMUs that have a native twin (old name; see galloping_build.registry).
NATIVE_FMUS = tuple(e.twin_of for e in REGISTRY.values() if e.kind == "native")
#: Model file of each native FMU in C_SOURCES, by its twin's name (old name).
MODEL_FILES = {e.twin_of: e.model_file for e in REGISTRY.values() if e.kind == "native"}

__all__ = ["C_SOURCES", "MODEL_FILES", "NATIVE_FMUS", "NATIVE_HOST_NOTE", "NATIVE_STATUS_NOTE",
           "NativeBuildError", "base_model_description", "build_native_fmu", "find_c_compiler",
           "generated_headers", "kernel_header", "model_table_header", "native_file_name",
           "native_identifier", "range_of"]

warnings.warn("galloping_native.build is deprecated: import from galloping_build.native",
              DeprecationWarning, stacklevel=2)
