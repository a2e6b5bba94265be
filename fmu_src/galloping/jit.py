"""Load the compiled kernel so that numba's on-disk cache is hit in every process.

numba keys its cache on the source file's location. fmpy extracts each FMU into a new
temporary folder, so a kernel imported from there would recompile (1-3 s) on every
simulation. ``load_kernel`` therefore copies ``kernel.py`` once into a per-user cache
folder named by the file's SHA-256 and imports it from there under a module name derived
from the same hash: the same in every process and every extraction folder, and different
for any other version of the kernel. If no cache folder is writable, the kernel is
imported from a fresh temporary folder (it still works; it only compiles each time).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType

_KERNEL_SOURCE = Path(__file__).with_name("kernel.py")
# read at import: an FMU's extraction folder may be deleted while this module lives on
# in sys.modules (fmpy deletes it after simulate_fmu; pythonfmu caches modules)
_KERNEL_BYTES = _KERNEL_SOURCE.read_bytes()
_loaded: dict[str, ModuleType] = {}


def cache_root() -> Path:
    """Per-user cache folder: $GALLOPING_CACHE_DIR, else $XDG_CACHE_HOME or ~/.cache."""
    env = os.environ.get("GALLOPING_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "galloping-line"


def _stable_copy(source: bytes, digest: str, folder: Path | None = None) -> Path | None:
    folder = cache_root() / f"kernel-{digest[:16]}" if folder is None else folder
    target = folder / f"galloping_kernel_{digest[:16]}.py"
    try:
        if target.is_file() and target.read_bytes() == source:
            return target
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(source)
        os.replace(tmp, target)  # atomic: concurrent processes see old or new, never half
        return target
    except OSError:
        return None


def load_kernel() -> ModuleType:
    """The kernel module (see module docstring); one import per process and version."""
    source = _KERNEL_BYTES
    digest = hashlib.sha256(source).hexdigest()
    if digest in _loaded:
        return _loaded[digest]
    name = f"galloping_kernel_{digest[:16]}"
    module = sys.modules.get(name)
    if module is None:
        path = (_stable_copy(source, digest)
                or _stable_copy(source, digest, Path(tempfile.mkdtemp(prefix="galloping_kernel_"))))
        if path is None:
            raise OSError("no writable folder for the compiled kernel: set GALLOPING_CACHE_DIR")
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    _loaded[digest] = module
    return module
