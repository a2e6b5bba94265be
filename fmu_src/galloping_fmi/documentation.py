"""Deprecated: the documentation page and nomenclature tables moved to
:mod:`galloping_build.documentation` (build time only; this shim goes in the next release)."""
from __future__ import annotations

import warnings

from galloping_build.documentation import (C_HOST_NOTE, STATUS_NOTE, documentation_html,
                                           nomenclature_markdown)

__all__ = ["C_HOST_NOTE", "STATUS_NOTE", "documentation_html", "nomenclature_markdown"]

warnings.warn("galloping_fmi.documentation is deprecated: import from "
              "galloping_build.documentation", DeprecationWarning, stacklevel=2)
