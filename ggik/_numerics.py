"""Process-level numerics helpers: threads, allocator settings, a trig warm-up."""

from __future__ import annotations

import ctypes
import os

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
