"""``python -m ggik.solve robot=panda pose=[x,y,z,qw,qx,qy,qz]`` (config: conf/solve.yaml)."""

from __future__ import annotations

import sys
from pathlib import Path

import hydra

from .cli import config_dir


@hydra.main(version_base="1.3", config_path=config_dir(), config_name="solve")
def main(cfg) -> None:
    from hydra.core.hydra_config import HydraConfig

    from .._numerics import tune_malloc
    from ..robots import RobotError
    from ..training.checkpoint import CheckpointError
    from .cli import run_solve

    tune_malloc()
    try:
        run_solve(cfg, output_dir=Path(HydraConfig.get().runtime.output_dir))
    except (RobotError, CheckpointError, ValueError, FileNotFoundError) as exc:
        # one clear line instead of a traceback (RobotError and GoalError are ValueErrors)
        sys.exit(f"ggik.solve: error: {exc}")


if __name__ == "__main__":
    main()
