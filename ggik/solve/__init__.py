"""Solving IK: the learned sampler (Algorithm 1 of the paper) and a numerical polish."""

from __future__ import annotations

from ._goals import GoalError
from .refine import RefineResult, random_restart_ik, refine
from .solution import IKSolution

__all__ = ["GoalError", "IKSolution", "RefineResult", "random_restart_ik", "refine"]
