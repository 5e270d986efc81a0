"""Training: the GGIK LightningModule and checkpoint helpers."""

from __future__ import annotations

from .checkpoint import CheckpointError, read_checkpoint
from .module import GGIK, summarize_errors

__all__ = ["GGIK", "CheckpointError", "read_checkpoint", "summarize_errors"]
