"""Solving IK: the learned sampler (Algorithm 1 of the paper) and a numerical polish.

- :class:`IKSolver` samples many configurations per goal with a trained model.
- :func:`refine` polishes configurations (batched Levenberg–Marquardt inside the joint limits).
- :func:`random_restart_ik` is the numerical baseline: :func:`refine` from random starts.
"""

from __future__ import annotations

from ._goals import GoalError, pose_from_xyz_quat
from .refine import RefineResult, random_restart_ik, refine
from .solution import RAW_TOL, REFINED_TOL, IKSolution
from .solver import CheckpointError, IKSolver

__all__ = [
    "CheckpointError",
    "GoalError",
    "IKSolution",
    "IKSolver",
    "RAW_TOL",
    "REFINED_TOL",
    "RefineResult",
    "pose_from_xyz_quat",
    "random_restart_ik",
    "refine",
]
