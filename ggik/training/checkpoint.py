"""Reading and checking ggik checkpoints with one clear message per problem."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import torch

__all__ = [
    "CheckpointError",
    "CHECKPOINT_FORMAT",
    "read_checkpoint",
    "read_checkpoint_setting",
    "model_mismatch",
    "newest_intact_checkpoint",
    "compare_model_configs",
    "complete_model_config",
    "PREDATING_VALUES",
]

# Stored as checkpoint["ggik"]["format"]; bump on incompatible changes of the module's layout.
CHECKPOINT_FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable, not from ggik, or from an incompatible
    version (the message says which)."""


def read_checkpoint(path: str | Path, map_location="cpu") -> dict:
    """Load a ggik Lightning checkpoint as a dict, or raise :class:`CheckpointError`.

    Checks that the file exists, unpickles, holds a ``state_dict`` and ggik's
    ``hyper_parameters`` (with a ``model`` config), and was written by a compatible version.
    """
    path = Path(path).expanduser()
    if not path.exists():
        raise CheckpointError(f"checkpoint not found: {path}")
    if not path.is_file():
        raise CheckpointError(f"checkpoint path is not a file: {path}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except (
        RuntimeError,
        EOFError,
        OSError,
        pickle.UnpicklingError,
        zipfile.BadZipFile,
        ValueError,
        KeyError,
        AttributeError,
    ) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(
            f"cannot read checkpoint {path}: the file is corrupt or not a PyTorch checkpoint "
            f"({type(err).__name__}: {first[:200]})"
        ) from None
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise CheckpointError(f"{path} is not a Lightning checkpoint (no 'state_dict')")
    hparams = ckpt.get("hyper_parameters")
    if not isinstance(hparams, dict) or not isinstance(hparams.get("model"), dict):
        raise CheckpointError(
            f"{path} is not a ggik checkpoint (no model config in its hyper_parameters)"
        )
    meta = ckpt.get("ggik", {})
    fmt = meta.get("format", CHECKPOINT_FORMAT) if isinstance(meta, dict) else None
    if not isinstance(fmt, int) or fmt > CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{path} was written by ggik {meta.get('version', '?')} in checkpoint format {fmt}; "
            f"this ggik reads format <= {CHECKPOINT_FORMAT}: upgrade ggik"
        )
    return ckpt


def read_checkpoint_setting(path: str | Path, setting: str) -> dict:
    """:func:`read_checkpoint` of the file a setting (``ckpt_path``, ``init_from``) names; a
    missing or damaged file is one :class:`CheckpointError` that names the setting and the
    newest intact checkpoint beside it (to use instead)."""
    try:
        return read_checkpoint(path)
    except CheckpointError as err:
        message = f"{setting}: {err}"
        folder = Path(path).parent
        if folder.is_dir():
            found = newest_intact_checkpoint(folder, exclude=[path])
            if found is None:
                message += f"; there is no intact checkpoint beside it in {folder}"
            else:
                other, step = found
                at = "" if step is None else f" (step {step})"
                message += (
                    f"; the newest intact checkpoint beside it is {other}{at}: "
                    f"use {setting}={other}"
                )
        raise CheckpointError(message) from None


def newest_intact_checkpoint(
    folder: str | Path, exclude=(), pattern: str = "*.ckpt"
) -> tuple[str, int | None] | None:
    """(path, global step) of the newest (by modification time) checkpoint in ``folder`` that
    :func:`read_checkpoint` accepts, skipping the paths in ``exclude``; None if there is none."""
    skip = {Path(p).expanduser().resolve() for p in exclude}
    files = [f for f in Path(folder).expanduser().glob(pattern) if f.is_file()]
    files = [f for f in files if f.resolve() not in skip]
    return first_intact(files)


def first_intact(paths) -> tuple[str, int | None] | None:
    """(path, global step) of the newest of ``paths`` (by modification time) that
    :func:`read_checkpoint` accepts; None if none does."""

    def mtime(path: Path) -> float:
        try:
            return path.stat().st_mtime
        except OSError:  # removed meanwhile (e.g. a best checkpoint replaced by a better one)
            return -1.0

    for path in sorted((Path(p) for p in paths), key=mtime, reverse=True):
        try:
            ckpt = read_checkpoint(path)
        except CheckpointError:
            continue
        step = ckpt.get("global_step")
        return str(path), int(step) if isinstance(step, int) else None
    return None


#: CVAE options a fine-tuning run may change (the training objective, pinning the decoder's
#: anchors, how the prior's component is drawn, where unknown nodes start and how many times
#: the decoder runs: the weights keep their shapes and roles); a resumed run may not.
TUNABLE_OPTIONS = frozenset(
    {
        "kl_samples",
        "beta",
        "free_bits",
        "anchor_weight",
        "pose_weight",
        "fix_anchors",
        "mixture",
        "start",
        "decoder_passes",
        "pass_weight",
        "pose_rot_weight",
    }
)


#: What a checkpoint that does not record a CVAE option was trained with, for every option.
#: Loading fills a saved model config from this table, never from ``CVAE()``'s signature, so
#: changing a default does not change how an existing checkpoint loads (a test checks that
#: the table names every CVAE option). Checkpoints record the full config, but older ones lack
#: the options from ``fix_anchors`` on; their models ran with the values here, which are also
#: what ``CVAE()`` built when they were written (e.g. width 128, ``free_bits`` 0.0).
PREDATING_VALUES = {
    "arch": "egnn",
    "hidden_channels": 128,
    "num_layers": 3,
    "latent_channels": 16,
    "num_components": 16,
    "node_channels": 4,
    "edge_channels": 2,
    "layer_options": None,
    "kl_samples": 1,
    "beta": 1.0,
    "free_bits": 0.0,
    "anchor_weight": 1.0,
    "min_scale": 1e-4,
    "fix_anchors": False,
    "decoder_layers": None,
    "pose_weight": 0.0,
    "encoder_layers": None,
    "mixture": "node",
    "recon_sigma": 1.0,
    "start": "origin",
    "decoder_passes": 1,
    "squared_distances": False,
    "context_pos_updates": True,
    "pass_weight": 0.0,
    "pose_rot_weight": 0.0,
}


def complete_model_config(model: dict) -> dict:
    """A saved model config with the options it predates filled in (:data:`PREDATING_VALUES`)."""
    return {**PREDATING_VALUES, **model}


def model_mismatch(saved: dict, current: dict, path: str, setting: str) -> str | None:
    """Why the model of checkpoint ``path`` (its saved model config) cannot be the start of a
    run that builds ``current``, or None when it can. ``setting="init_from"`` (fine-tuning)
    may change :data:`TUNABLE_OPTIONS`; any other (resuming) must match exactly."""
    if saved.get("arch") != current.get("arch"):
        return (
            f"{setting}={path} holds a model with arch={saved.get('arch')!r}, but this run "
            f"builds arch={current.get('arch')!r}: pass arch={saved.get('arch')} (and the same "
            "model settings) or another checkpoint"
        )
    ignore = TUNABLE_OPTIONS if setting == "init_from" else ()
    diffs = compare_model_configs(saved, current, ignore)
    if diffs:
        return f"{setting}={path} was trained with other model settings: " + "; ".join(diffs)
    return None


def compare_model_configs(saved: dict, current: dict, ignore=()) -> list[str]:
    """Human-readable differences ``key: saved -> current`` between two model configs.

    Options ``saved`` does not mention (a checkpoint written before an option existed) count
    as the value the model was trained with (:func:`complete_model_config`). Keys in
    ``ignore`` are not compared (e.g. :data:`TUNABLE_OPTIONS` when fine-tuning)."""
    saved = complete_model_config(saved)
    diffs = []
    for key in sorted((set(saved) | set(current)) - set(ignore)):
        a = saved.get(key, "<unset>")
        b = current.get(key, "<unset>")
        if a != b:
            diffs.append(f"{key}: {a!r} (checkpoint) vs {b!r} (this run)")
    return diffs
