"""Process-level numerics helpers."""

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
