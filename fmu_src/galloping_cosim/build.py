"""Deprecated: the build moved to :mod:`galloping_build` (this shim goes in the next release).

    from galloping_build import build_fmu, ensure_fmu, FMUS      # instead of galloping_cosim.build

Every name this module had is re-exported from its new place: the registry
(:mod:`galloping_build.registry`), the pythonfmu build (:mod:`galloping_build.pythonfmu`),
the XML completion (:mod:`galloping_build.model_description`) and the documentation
(:mod:`galloping_build.documentation`).
"""
from __future__ import annotations

import warnings

from galloping_build.documentation import documentation_html, nomenclature, nomenclature_markdown
from galloping_build.model_description import complete_model_description
from galloping_build.pythonfmu import (PACKAGES, RUNTIME_DISTRIBUTIONS, SLAVE_SCRIPT, build_all,
                                       build_fmu, ensure_fmu, runtime_requirements)
from galloping_build.registry import FMUS, build_config, default_dist, fmu_file_name, variable_table

__all__ = ["FMUS", "PACKAGES", "RUNTIME_DISTRIBUTIONS", "SLAVE_SCRIPT", "build_all", "build_config",
           "build_fmu", "complete_model_description", "default_dist", "documentation_html",
           "ensure_fmu", "fmu_file_name", "nomenclature", "nomenclature_markdown",
           "runtime_requirements", "variable_table"]

warnings.warn("galloping_cosim.build is deprecated: import from galloping_build "
              "(galloping_build.registry, galloping_build.pythonfmu, "
              "galloping_build.model_description)", DeprecationWarning, stacklevel=2)
