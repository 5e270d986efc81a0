"""Lightning checkpoint I/O that never leaves a half-written checkpoint under its name."""

from __future__ import annotations

from pathlib import Path

import fsspec.utils
import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO

from .._io import atomic_write

__all__ = ["AtomicCheckpointIO"]


class AtomicCheckpointIO(TorchCheckpointIO):
    """:class:`~lightning.pytorch.plugins.io.TorchCheckpointIO` whose local saves are atomic.

    A local checkpoint is serialised straight into a temporary file beside its target,
    flushed to disk and renamed over the target (:func:`ggik._io.atomic_write`), so a process
    killed at any moment leaves the previous ``last.ckpt`` or the new one, never a truncated
    one. Lightning's own saver writes the temporary file into the system temp directory
    (an fsspec transaction) and moves it into place, which is a copy, not a rename, when that
    directory is on another filesystem. Remote paths (``s3://``, ...) keep Lightning's saver.

    ``python -m ggik.train`` adds it to the Trainer unless ``trainer.plugins`` names another
    ``CheckpointIO``; with your own Trainer: ``Trainer(plugins=[AtomicCheckpointIO()])``.
    """

    def save_checkpoint(self, checkpoint: dict, path, storage_options=None) -> None:
        if storage_options is not None or fsspec.utils.get_protocol(str(path)) != "file":
            super().save_checkpoint(checkpoint, path, storage_options=storage_options)
            return
        atomic_write(Path(path), lambda f: torch.save(checkpoint, f))
