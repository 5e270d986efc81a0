"""Process-level helpers: threads, allocator settings, a trig warm-up, a deferred import."""

from __future__ import annotations

import ctypes
import importlib
import importlib.util
import os
import sys
import types

import torch


def warm_up_trig() -> None:
    """Run cos/sin once per float dtype.

    Seen with torch 2.13 CPU: in a few percent of fresh processes the first multi-threaded
    cos/sin of a dtype returns part of its output at low precision; later calls are exact.
    A one-element call per dtype avoids it and costs microseconds.
    """
    for dtype in (torch.float32, torch.float64):
        x = torch.zeros(1, dtype=dtype)
        torch.cos(x)
        torch.sin(x)


def tune_malloc(threshold: int = 1 << 30) -> bool:
    """Keep large buffers mapped (glibc only) so each training step does not page-fault them
    back in; a no-op where the user set the variables or where glibc is absent. Called by the
    entry points, never at import."""
    if os.environ.get("MALLOC_MMAP_THRESHOLD_") or os.environ.get("MALLOC_TRIM_THRESHOLD_"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
    ok = libc.mallopt(M_MMAP_THRESHOLD, threshold) == 1
    ok &= libc.mallopt(M_TRIM_THRESHOLD, threshold) == 1
    return bool(ok)


def set_threads(option) -> int:
    """Set torch's intra-op threads: a positive number, or ``"auto"``/None = the CPU cores this
    process may run on (its affinity mask, e.g. as limited by ``taskset`` or a container).
    ``auto`` does not look at the load: what ran minutes before must not change a run.

    Returns:
        the number of threads set.
    Raises:
        ValueError: ``threads must be a positive integer or auto, got ...``.
    """
    if option in (None, "auto"):
        try:
            n = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            n = os.cpu_count() or 1
    else:
        try:
            n = int(option)
        except (TypeError, ValueError):
            n = 0
        if n < 1 or isinstance(option, bool) or str(n) != str(option).strip():
            raise ValueError(f"threads must be a positive integer or auto, got {option!r}")
    torch.set_num_threads(n)
    return n


class _Deferred(types.ModuleType):
    """Stands in ``sys.modules`` for a module that is not imported yet: an ``import`` of it
    returns this stand-in at no cost, and the first attribute read imports the real module,
    which then replaces the stand-in everywhere it is looked up (``sys.modules``, the parent
    package's attribute)."""

    # dunder names that import the real module; other dunders are what code that walks
    # sys.modules probes (inspect.getmodule reads every module's __file__, also in the middle
    # of torch's own imports, where importing torch._dynamo would be circular)
    _LOADING_DUNDERS = ("__path__", "__all__")

    def __init__(self, name: str, spec):
        super().__init__(name)
        self.__spec__ = spec  # what the import system and find_spec read of a loaded module
        self.__file__ = spec.origin

    def _real(self) -> types.ModuleType:
        name = self.__name__
        if sys.modules.get(name) is self:
            del sys.modules[name]
        parent, _, child = name.rpartition(".")
        if parent and getattr(sys.modules.get(parent), "__dict__", {}).get(child) is self:
            delattr(sys.modules[parent], child)
        return importlib.import_module(name)

    def __getattr__(self, attr):
        if attr.startswith("__") and attr.endswith("__") and attr not in self._LOADING_DUNDERS:
            raise AttributeError(attr)
        return getattr(self._real(), attr)

    def __dir__(self):
        return dir(self._real())


def defer_dynamo() -> bool:
    """Defer ``torch._dynamo`` (torch's compiler front end) until something uses it.

    torch itself imports it lazily, but torch_geometric imports it at its own import, for a
    check that only matters for ``torch.compile``d models; that import is 2-3 s of a
    4-8 s start-up of the solver here. Called by ``import ggik`` (before any PyG import):
    from then on ``import torch._dynamo`` costs nothing and the first use of any of its
    attributes (``torch.compile``, PyG's compile checks, Lightning's) imports it for real.
    A no-op where it is imported already.

    Returns:
        whether the stand-in was installed.
    """
    name = "torch._dynamo"
    if name in sys.modules:
        return False
    spec = importlib.util.find_spec(name)
    if spec is None:
        return False
    sys.modules[name] = _Deferred(name, spec)
    return True
