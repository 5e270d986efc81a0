"""``python -m ggik.train``: train a GGIK model with Lightning, configured by Hydra.

    python -m ggik.train                                  # CPU-friendly default (~15 min)
    python -m ggik.train arch=sage data.robots=[panda]    # another layer, one robot
    python -m ggik.train -m arch=egnn,sage,gat,gcn,mpnn   # the ablation (one multirun)
    python -m ggik.train experiment=paper                 # the paper's settings (GPU)
    python -m ggik.train ckpt_path=.../last.ckpt          # resume an interrupted run
    python -m ggik.train init_from=.../best.ckpt data.robots=[arm.urdf]   # fine-tune

The configs live in the top-level ``conf/`` of the source tree and are installed as
``ggik/conf``; ``--cfg job`` prints the composed config, ``--help`` lists the groups.
"""

from __future__ import annotations

import logging
import netrc
import os
import socket
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from urllib.parse import urlparse

__all__ = ["train", "main", "config_dir", "TrainError"]

log = logging.getLogger("ggik.train")


class TrainError(ValueError):
    """A bad training configuration (the message says which setting and why)."""


def config_dir() -> Path:
    """The Hydra config directory: ``ggik/conf`` of an installed package, else the top-level
    ``conf/`` of the source checkout this module runs from."""
    here = Path(__file__).resolve().parent
    packaged = here / "conf"
    if (packaged / "train.yaml").is_file():
        return packaged
    checkout = here.parent
    if (checkout / "conf" / "train.yaml").is_file() and (checkout / "pyproject.toml").is_file():
        return checkout / "conf"
    raise RuntimeError(
        f"ggik's Hydra configs are missing (looked in {packaged} and {checkout / 'conf'}); "
        "reinstall ggik"
    )


# -- wandb: offline unless the user can reach a server -----------------------------------------


def _wandb_host() -> str:
    url = os.environ.get("WANDB_BASE_URL", "https://api.wandb.ai")
    return urlparse(url).hostname or "api.wandb.ai"


def _wandb_logged_in() -> bool:
    if os.environ.get("WANDB_API_KEY"):
        return True
    path = os.environ.get("NETRC") or str(Path.home() / ".netrc")
    try:
        return netrc.netrc(path).authenticators(_wandb_host()) is not None
    except (OSError, netrc.NetrcParseError):
        return False


def _reachable(host: str, port: int = 443, timeout: float = 3.0) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def wandb_offline(requested: bool | None) -> bool:
    """Decide whether W&B logs offline: ``WANDB_MODE`` wins, then an explicit ``offline``;
    otherwise offline unless there are credentials and the server answers within 3 s (so a
    run never waits for, or dies of, a missing network)."""
    mode = os.environ.get("WANDB_MODE", "").lower()
    if mode in ("offline", "dryrun", "disabled"):
        return True
    if mode == "online":
        return False
    if requested is not None:
        return bool(requested)
    if not _wandb_logged_in():
        log.info("wandb: not logged in; logging offline")
        return True
    if not _reachable(_wandb_host()):
        log.warning("wandb: %s is unreachable; logging offline", _wandb_host())
        return True
    return False


def _make_loggers(cfg) -> list:
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    loggers = []
    for name, spec in (cfg.get("logger") or {}).items():
        if spec is None:
            continue
        spec = OmegaConf.to_container(spec, resolve=True)
        if not isinstance(spec, Mapping) or "_target_" not in spec:
            raise TrainError(f"logger.{name} must be a mapping with a _target_")
        if spec["_target_"].endswith("WandbLogger"):
            offline = wandb_offline(spec.get("offline"))
            spec["offline"] = offline
            if offline:
                os.environ.setdefault("WANDB_MODE", "offline")
            # bounded start-up wait even when online
            os.environ.setdefault("WANDB_INIT_TIMEOUT", "30")
        loggers.append(instantiate(spec))
    return loggers


def _make_callbacks(cfg, has_logger: bool) -> list:
    from hydra.utils import instantiate
    from lightning.pytorch.callbacks import LearningRateMonitor, ProgressBar

    show_progress = bool(cfg.trainer.get("enable_progress_bar", True))
    callbacks = []
    for name, spec in (cfg.get("callbacks") or {}).items():
        if spec is None:
            continue
        if "_target_" not in spec:
            raise TrainError(f"callbacks.{name} must be a mapping with a _target_")
        callback = instantiate(spec)
        if isinstance(callback, LearningRateMonitor) and not has_logger:
            continue  # it needs a logger to write to
        if isinstance(callback, ProgressBar) and not show_progress:
            continue  # trainer.enable_progress_bar=false switches every progress bar off
        callbacks.append(callback)
    return callbacks


# -- checkpoints ---------------------------------------------------------------------------------


def _check_model_matches(ckpt: dict, model, path: str, what: str) -> None:
    from .training.checkpoint import TUNABLE_OPTIONS, compare_model_configs

    saved = ckpt["hyper_parameters"]["model"]
    current = model.hparams.model
    if saved.get("arch") != current.get("arch"):
        raise TrainError(
            f"{what}={path} holds a model with arch={saved.get('arch')!r}, but this run builds "
            f"arch={current.get('arch')!r}: pass arch={saved.get('arch')} (and the same model "
            "settings) or another checkpoint"
        )
    # fine-tuning may change the training objective; resuming continues the same run
    diffs = compare_model_configs(saved, current, TUNABLE_OPTIONS if what == "init_from" else ())
    if diffs:
        raise TrainError(
            f"{what}={path} was trained with other model settings: " + "; ".join(diffs)
        )


def _read_setting(path: str, what: str) -> dict:
    """read_checkpoint for the setting ``what``; a missing or damaged file is one error that
    names the setting and the newest intact checkpoint beside it (to resume from instead)."""
    from .training.checkpoint import CheckpointError, newest_intact_checkpoint, read_checkpoint

    try:
        return read_checkpoint(path)
    except CheckpointError as err:
        message = f"{what}: {err}"
        folder = Path(path).parent
        if folder.is_dir():
            found = newest_intact_checkpoint(folder, exclude=[path])
            if found is None:
                message += f"; there is no intact checkpoint beside it in {folder}"
            else:
                other, step = found
                at = "" if step is None else f" (step {step})"
                message += (
                    f"; the newest intact checkpoint beside it is {other}{at}: use {what}={other}"
                )
        raise CheckpointError(message) from None


def _plugins(cfg) -> list:
    """``trainer.plugins`` plus ggik's atomic checkpoint writer, unless a CheckpointIO is
    given there."""
    from hydra.utils import instantiate
    from lightning.pytorch.plugins.io import CheckpointIO

    from .training.checkpoint_io import AtomicCheckpointIO

    given = cfg.trainer.get("plugins")
    plugins = list(instantiate(given)) if given else []
    if not any(isinstance(p, CheckpointIO) for p in plugins):
        plugins.append(AtomicCheckpointIO())
    return plugins


def _init_weights(module, path: str) -> None:
    ckpt = _read_setting(path, "init_from")
    _check_model_matches(ckpt, module, path, "init_from")
    try:
        module.load_state_dict(ckpt["state_dict"])
    except RuntimeError as err:
        raise TrainError(f"init_from={path}: weights do not fit this model ({err})") from None
    log.info("initialised the model from %s", path)


# -- the run ---------------------------------------------------------------------------------------


def set_threads(option) -> int:
    """Set torch's intra-op threads: a positive number, or ``"auto"``/None = the CPU cores this
    process may run on (its affinity mask, e.g. as limited by ``taskset`` or a container).
    ``auto`` does not look at the load: what ran minutes before must not change a run."""
    import torch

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
            raise TrainError(f"threads must be a positive integer or auto, got {option!r}")
    torch.set_num_threads(n)
    return n


class _DropTips(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return "Tip:" not in str(record.msg)


def _tidy_output() -> None:
    """One line per message and no warnings that are expected and harmless here."""
    import warnings

    root = logging.getLogger()
    for name in ("lightning", "lightning.pytorch", "lightning.fabric"):
        logger = logging.getLogger(name)
        if root.handlers:  # Hydra's console/file handlers are set: let messages reach them once
            for handler in list(logger.handlers):
                if isinstance(handler, logging.StreamHandler):
                    logger.removeHandler(handler)
            logger.propagate = True
    rank_zero = logging.getLogger("lightning.pytorch.utilities.rank_zero")
    if not any(isinstance(f, _DropTips) for f in rank_zero.filters):
        rank_zero.addFilter(_DropTips())
    # the stream splits batches over workers itself (see ProblemStream)
    warnings.filterwarnings("ignore", message=r"Your `IterableDataset` has `__len__` defined")
    # a Lightning 2.6 internal call deprecated by torch 2.13
    warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated")
    # batches are made in the main process on purpose (cheap FK); see data.num_workers
    warnings.filterwarnings("ignore", message=r".*does not have many workers.*")
    warnings.filterwarnings("ignore", message=r"`torch.jit.script` is deprecated")


def train(cfg, callbacks: list | None = None) -> dict:
    """Train with a composed config (the body of ``python -m ggik.train``).

    Args:
        cfg: the Hydra/OmegaConf config (see ``conf/train.yaml``).
        callbacks: extra Lightning callbacks (tests use them to watch a run).
    Returns:
        a dict with ``metrics`` (final validation metrics as floats), ``best_ckpt``,
        ``last_ckpt``, ``output_dir``, ``global_step``, ``seconds`` (the whole call),
        ``fit_seconds`` (training and validation), also written to ``summary.json`` in the
        run directory.
    Raises:
        TrainError, RobotError, CheckpointError (all ValueError): bad input, one message each.
        NonFiniteTrainingError: ``max_consecutive_bad_steps`` steps in a row were skipped for a
            non-finite loss or gradient (the message names the newest intact checkpoint).
    """
    import lightning.pytorch as pl
    import torch
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from .data import GGIKDataModule
    from .training import GGIK
    from .training.module import _check_limit, check_optim

    t0 = time.perf_counter()
    _tidy_output()
    threads = set_threads(cfg.get("threads", "auto"))
    log.info("using %d CPU thread(s) for torch", threads)
    pl.seed_everything(int(cfg.seed), workers=True, verbose=False)
    plain = OmegaConf.to_container(cfg, resolve=True)

    from .robots import RobotError

    try:
        datamodule = GGIKDataModule.from_config(plain["data"])
    except RobotError:
        raise
    except (ValueError, TypeError) as err:
        raise TrainError(_named("data", err)) from None
    from .nn import LAYERS

    arch = (plain.get("model") or {}).get("arch", "egnn")
    if arch not in LAYERS:
        raise TrainError(
            f"model.arch={arch!r} is not a registered layer; known: {sorted(LAYERS)} "
            "(choose one with arch=NAME)"
        )
    try:
        optim = check_optim(plain.get("optim"))
        max_bad = _check_limit(plain.get("max_consecutive_bad_steps", 20))
    except ValueError as err:
        raise TrainError(str(err)) from None
    try:
        module = GGIK(
            model=plain["model"],
            optim=optim,
            data=datamodule.info(),
            val=plain.get("val"),
            seed=int(cfg.seed),
            max_consecutive_bad_steps=max_bad,
        )
    except (ValueError, KeyError) as err:
        if isinstance(err, TrainError):
            raise
        raise TrainError(_named("model", err)) from None

    ckpt_path = cfg.get("ckpt_path")
    if ckpt_path and cfg.get("init_from"):
        raise TrainError("give either ckpt_path (resume) or init_from (fine-tune), not both")
    if ckpt_path:
        ckpt_path = str(Path(ckpt_path).expanduser().resolve())
        _check_model_matches(_read_setting(ckpt_path, "ckpt_path"), module, ckpt_path, "ckpt_path")
    if cfg.get("init_from"):
        _init_weights(module, str(Path(cfg.init_from).expanduser().resolve()))

    loggers = _make_loggers(cfg)
    all_callbacks = _make_callbacks(cfg, has_logger=bool(loggers)) + list(callbacks or [])
    trainer = instantiate(
        cfg.trainer, callbacks=all_callbacks, logger=loggers or False, plugins=_plugins(cfg)
    )
    t_fit = time.perf_counter()
    trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path or None)
    fit_seconds = time.perf_counter() - t_fit

    checkpoint = trainer.checkpoint_callback
    best = getattr(checkpoint, "best_model_path", "") or None
    last = getattr(checkpoint, "last_model_path", "") or None
    metrics = {
        k: float(v)
        for k, v in trainer.callback_metrics.items()
        if isinstance(v, torch.Tensor | float | int) and torch.as_tensor(v).numel() == 1
    }
    result = {
        "metrics": metrics,
        "best_ckpt": best,
        "last_ckpt": last,
        "output_dir": str(cfg.paths.output_dir),
        "global_step": int(trainer.global_step),
        "epochs": int(trainer.current_epoch),
        "seconds": time.perf_counter() - t0,
        "fit_seconds": fit_seconds,
        "interrupted": bool(trainer.interrupted),
        "robots": [r.name for r in datamodule.robots],
        "val_problems": len(datamodule.val_set) if datamodule.val_set is not None else 0,
        "num_samples": int(module.hparams.val["num_samples"]),
        "arch": module.hparams.model.get("arch"),
        "parameters": sum(p.numel() for p in module.parameters()),
    }
    if cfg.get("test") and not trainer.interrupted:
        trainer.test(module, datamodule=datamodule, ckpt_path=best or None, verbose=False)
        result["test_metrics"] = {
            k: float(v) for k, v in trainer.callback_metrics.items() if k.startswith("test/")
        }
    if trainer.is_global_zero:
        _write_json(Path(cfg.paths.output_dir) / "summary.json", result)
        print(format_summary(result), flush=True)
    return result


def _named(setting: str, err: Exception) -> str:
    """The message of ``err``, starting with the setting it is about."""
    message = str(err)
    named = message.startswith((f"{setting}.", f"{setting}:"))
    return message if named else f"{setting}: {message}"


def _write_json(path: Path, data: dict) -> None:
    """Write ``data`` as JSON beside, then move it into place (never a half-written file)."""
    import json

    from ._io import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=1, default=str))


def format_summary(result: dict) -> str:
    """The short report printed at the end of a run."""
    m = result["metrics"]
    minutes, seconds = divmod(int(round(result["seconds"])), 60)
    lines = [
        "",
        f"ggik.train finished in {minutes}m{seconds:02d}s: arch={result['arch']}, "
        f"{result['parameters']:,} parameters, {result['global_step']} steps "
        f"({result['epochs']} epochs){' [interrupted]' if result['interrupted'] else ''}",
        f"  outputs:         {result['output_dir']}",
        f"  last checkpoint: {result['last_ckpt']}",
        f"  best checkpoint: {result['best_ckpt']}",
    ]
    if "val/pos_err_mm" in m:
        n, s = result["val_problems"], result["num_samples"]
        ratio = m.get("val/vs_random", float("nan"))
        lines += [
            f"  validation: {n} problems over {', '.join(result['robots'])}; "
            f"{s} samples per goal (model) vs {s} uniform random configurations (chance)",
            f"    {'':34s}{'model':>10s}{'random':>10s}",
            f"    {'best-of-' + str(s) + ' position error, median':34s}"
            f"{m['val/pos_err_mm']:>8.1f}mm{m['val/random_pos_err_mm']:>8.1f}mm"
            f"   ({ratio:.1f}x lower)",
            f"    {'position error, mean of all':34s}"
            f"{m['val/pos_err_mm_mean']:>8.1f}mm{m['val/random_pos_err_mm_mean']:>8.1f}mm",
            f"    {'best-of-' + str(s) + ' rotation error, median':34s}"
            f"{m['val/rot_err_deg']:>7.2f}deg{m['val/random_rot_err_deg']:>7.2f}deg",
            f"    {'success (1 cm and 1 deg)':34s}"
            f"{100 * m['val/success']:>9.1f}%{100 * m['val/random_success']:>9.1f}%",
        ]
        for robot in result["robots"]:
            key = f"val_robot/{robot}/pos_err_mm"
            if key in m:
                lines.append(
                    f"    {'  ' + robot + ' best-of-' + str(s) + ' median':34s}"
                    f"{m[key]:>8.1f}mm{m[f'val_robot/{robot}/random_pos_err_mm']:>8.1f}mm"
                )
    for key in ("val/elbo", "val/recon", "val/kl"):
        if key in m:
            lines.append(f"  {key}: {m[key]:.4f}")
    if m.get("train/skipped_steps"):
        lines.append(
            f"  skipped steps (non-finite loss or gradient): {int(m['train/skipped_steps'])}"
        )
    return "\n".join(lines)


def main() -> None:
    """Console entry point (Hydra CLI)."""
    import hydra

    from ._numerics import tune_malloc

    tune_malloc()

    @hydra.main(version_base="1.3", config_path=str(config_dir()), config_name="train")
    def _run(cfg) -> float | None:
        from .robots import RobotError
        from .training.checkpoint import CheckpointError
        from .training.module import NonFiniteTrainingError

        try:
            result = train(cfg)
        except (TrainError, RobotError, CheckpointError) as err:
            print(f"ggik.train: error: {err}", file=sys.stderr, flush=True)
            raise SystemExit(2) from None
        except NonFiniteTrainingError as err:  # a fault of the run, not of its settings
            print(f"ggik.train: error: {err}", file=sys.stderr, flush=True)
            raise SystemExit(1) from None
        # the value a Hydra sweeper would minimise
        return result["metrics"].get("val/pos_err_mm")

    _run()


if __name__ == "__main__":
    main()
