"""Validation of goal poses at the solver's API boundary."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["GoalError", "check_goals", "check_rigid", "as_goal_tensor", "pose_from_xyz_quat"]


class GoalError(ValueError):
    """A goal pose the solver cannot use (the message says why)."""


# A rotation read from float32 data is orthonormal to ~1e-6; anything off by more than this is
# a wrong input (a scaled or sheared matrix, a transposed layout), not rounding.
_RIGID_TOL = 1e-4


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
            bottom row other than [0, 0, 0, 1].
    """
    T_goal = as_goal_tensor(T_goal, dtype)
    single = T_goal.ndim == 2
    if T_goal.ndim not in (2, 3) or T_goal.shape[-2:] != (4, 4):
        raise GoalError(f"T_goal must have shape (4, 4) or (B, 4, 4), got {tuple(T_goal.shape)}")
    if single:
        T_goal = T_goal.unsqueeze(0)
    check_rigid(T_goal)
    return T_goal, single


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


def check_rigid(T_goal: torch.Tensor) -> None:
    """Raise :class:`GoalError` unless every (4, 4) pose of ``T_goal`` (..., 4, 4) is a finite
    rigid transform (a rotation block and a bottom row [0, 0, 0, 1]). A host sync."""
    if T_goal.ndim < 2 or T_goal.shape[-2:] != (4, 4):
        raise GoalError(f"T_goal must have shape (..., 4, 4), got {tuple(T_goal.shape)}")
    T64 = T_goal.detach().to(torch.float64).reshape(-1, 4, 4)
    if T64.shape[0] == 0:
        return
    finite = torch.isfinite(T64).flatten(1).all(1)
    if not bool(finite.all()):
        bad = torch.nonzero(~finite).flatten()[:5].tolist()
        raise GoalError(f"T_goal contains NaN or inf (goal indices {bad})")
    R = T64[:, :3, :3]
    eye = torch.eye(3, dtype=torch.float64, device=R.device)
    ortho = (R.transpose(-1, -2) @ R - eye).abs().flatten(1).amax(1)
    det = torch.linalg.det(R)
    bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64, device=R.device)
    bottom_err = (T64[:, 3] - bottom).abs().amax(1)
    bad = (ortho > _RIGID_TOL) | (det < 0) | (bottom_err > _RIGID_TOL)
    if bool(bad.any()):
        i = int(torch.nonzero(bad)[0])
        raise GoalError(
            f"T_goal[{i}] is not a rigid transform: |RᵀR − I| = {float(ortho[i]):.2e}, "
            f"det R = {float(det[i]):.4f}, bottom row {T64[i, 3].tolist()} "
            "(expected a rotation block and a bottom row [0, 0, 0, 1])"
        )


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
