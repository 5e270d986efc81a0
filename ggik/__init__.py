"""ggik: generative graphical inverse kinematics with PyTorch Geometric.

A robot becomes a graph of points whose distances encode its kinematics; a conditional VAE of
graph neural networks completes the partial graph of a goal pose, and the completed points are
turned back into joint angles. See README.md for the commands.
"""

from __future__ import annotations

from ._numerics import defer_dynamo as _defer_dynamo
from ._numerics import warm_up_trig as _warm_up_trig
from .robots import Robot, RobotError, list_robots, load_robot

__version__ = "0.1.0"

__all__ = ["Robot", "RobotError", "list_robots", "load_robot", "GGIK", "IKSolver", "__version__"]

_warm_up_trig()
_defer_dynamo()  # before the first torch_geometric import: see ggik._numerics

_LAZY = {"GGIK": ("ggik.training", "GGIK"), "IKSolver": ("ggik.solve", "IKSolver")}


def __getattr__(name):
    # Lightning and the solver pull in heavy imports; load them on first use.
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'ggik' has no attribute {name!r}")
