"""Training: the GGIK LightningModule and checkpoint helpers."""

from __future__ import annotations

from .checkpoint import CheckpointError, read_checkpoint

__all__ = [
    "GGIK",
    "AtomicCheckpointIO",
    "CheckpointError",
    "NonFiniteTrainingError",
    "read_checkpoint",
    "summarize_errors",
]

_LAZY = {
    "GGIK": "module",
    "NonFiniteTrainingError": "module",
    "summarize_errors": "module",
    "AtomicCheckpointIO": "checkpoint_io",
}


def __getattr__(name):
    # The module needs Lightning (~2 s to import): load it on first use, so that
    # `import ggik.solve` (which only needs the checkpoint helpers to start) stays light.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'ggik.training' has no attribute {name!r}")
