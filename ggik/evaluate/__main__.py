"""``python -m ggik.evaluate ckpt=PATH`` (config: conf/evaluate.yaml)."""

from __future__ import annotations

import sys
from pathlib import Path

import hydra

from ..solve.cli import config_dir


@hydra.main(version_base="1.3", config_path=config_dir(), config_name="evaluate")
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    from .._numerics import tune_malloc
    from ..robots import RobotError
    from ..training.checkpoint import CheckpointError
    from .cli import run_evaluate

    tune_malloc()
    try:
        run_evaluate(cfg, output_dir=Path(HydraConfig.get().runtime.output_dir))
    except (RobotError, CheckpointError, ValueError, FileNotFoundError) as exc:
        sys.exit(f"ggik.evaluate: error: {exc}")


if __name__ == "__main__":
    main()
