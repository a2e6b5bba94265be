"""The physics package the adapters run on: ``galloping``, imported once, statically.

``from .physics import galloping`` in an adapter module gives the ``galloping`` package that
lies beside this ``galloping_fmi`` folder: in an FMU, the copy in its own ``resources/``; in
development, ``fmu_src/galloping``. It is imported under a name derived from its content
(``galloping__<digest>``, see ``pythonfmu_workarounds.carried``), so that an FMU runs the
physics it carries even when the host process has imported another version of
``galloping``, and never replaces the host's own. Its modules are the package's (``model``,
``parameters``, ``rules``, ``line_rules``, ``tower``, ``wind``, ...) under that name.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from .pythonfmu_workarounds.carried import physics_package

if TYPE_CHECKING:   # for readers and tools: it is this package
    import galloping
else:
    galloping = physics_package()

tower = galloping.tower
wind = galloping.wind

__all__ = ["galloping", "tower", "wind"]
