"""Validation of goal poses at the solver's API boundary."""

from __future__ import annotations

import numpy as np
import torch

from ..robots.poses import GoalError, check_pose

__all__ = ["GoalError", "check_goals", "as_goal_tensor", "pose_from_xyz_quat"]


def check_goals(T_goal, dtype: torch.dtype | None = None) -> tuple[torch.Tensor, bool]:
    """Validate goal poses and bring them to shape (B, 4, 4).

    Args:
        T_goal: (4, 4) or (B, 4, 4) homogeneous transforms (tensor, array or nested lists);
            B may be 0.
        dtype: floating dtype to convert to; by default the input's (float32 for non-floats).
    Returns:
        (T_goal (B, 4, 4), single) where ``single`` says the input was one (4, 4) pose.
    Raises:
        GoalError: wrong shape, NaN/inf entries, a rotation block that is not a rotation, or a
            bottom row other than [0, 0, 0, 1] (:func:`ggik.robots.poses.check_pose`).
    """
    T_goal = as_goal_tensor(T_goal, dtype)
    single = T_goal.ndim == 2
    if T_goal.ndim not in (2, 3) or T_goal.shape[-2:] != (4, 4):
        raise GoalError(f"T_goal must have shape (4, 4) or (B, 4, 4), got {tuple(T_goal.shape)}")
    check_pose(T_goal)
    return (T_goal.unsqueeze(0) if single else T_goal), single


def as_goal_tensor(T_goal, dtype: torch.dtype | None = None) -> torch.Tensor:
    """A floating tensor of any shape from a tensor, array or nested lists (GoalError if the
    input holds something that is not a number)."""
    if not isinstance(T_goal, torch.Tensor):
        try:
            T_goal = torch.as_tensor(np.asarray(T_goal, dtype=np.float64))
        except (TypeError, ValueError) as exc:
            raise GoalError(
                f"T_goal must be a (4, 4) or (B, 4, 4) array of numbers: {exc}"
            ) from None
    if not T_goal.is_floating_point():
        T_goal = T_goal.to(torch.float32)
    if dtype is not None:
        T_goal = T_goal.to(dtype)
    return T_goal


def pose_from_xyz_quat(pose) -> torch.Tensor:
    """(..., 7) [x, y, z, qw, qx, qy, qz] -> (..., 4, 4) float64 poses.

    The quaternion is normalised; a zero or non-finite quaternion raises :class:`GoalError`.
    """
    p = torch.as_tensor(np.asarray(pose, dtype=np.float64))
    if p.ndim == 0 or p.shape[-1] != 7:
        raise GoalError(
            f"a pose is 7 numbers [x, y, z, qw, qx, qy, qz], got shape {tuple(p.shape)}"
        )
    if not bool(torch.isfinite(p).all()):
        raise GoalError("pose contains NaN or inf")
    t, quat = p[..., :3], p[..., 3:]
    norm = torch.linalg.vector_norm(quat, dim=-1, keepdim=True)
    if bool((norm < 1e-9).any()):
        raise GoalError("pose quaternion [qw, qx, qy, qz] has zero length")
    w, x, y, z = (quat / norm).unbind(-1)
    R = torch.stack(
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    T = torch.zeros(p.shape[:-1] + (4, 4), dtype=torch.float64)
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1
    return T
