"""Training: the GGIK LightningModule and checkpoint helpers."""

from __future__ import annotations

from .checkpoint import CheckpointError, read_checkpoint

__all__ = ["GGIK", "CheckpointError", "read_checkpoint", "summarize_errors"]

_LAZY = {"GGIK", "summarize_errors"}


def __getattr__(name):
    # The module needs Lightning (~2 s to import): load it on first use, so that
    # `import ggik.solve` (which only needs the checkpoint helpers to start) stays light.
    if name in _LAZY:
        from . import module

        return getattr(module, name)
    raise AttributeError(f"module 'ggik.training' has no attribute {name!r}")
