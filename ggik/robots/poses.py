"""The one check of goal poses: shape, finiteness and rigidity, with one tolerance.

Graphs (:func:`ggik.graph.partial_graph`), joint recovery, the solver and refinement all call
:func:`check_pose`; it lives here, beside the robots, because it needs nothing but torch.
"""

from __future__ import annotations

import torch

__all__ = ["GoalError", "RIGID_TOL", "check_pose"]

#: Goal poses must be rigid to within this, whatever their dtype: the largest entry of
#: |RᵀR - I| and of the bottom row's deviation from [0, 0, 0, 1] (and det R > 0). Rounding
#: leaves a float32 rotation orthonormal to ~1e-7 and one typed with 6 decimals to ~1e-6;
#: a wrong input (a scaled, sheared, mirrored or transposed matrix) is off by far more.
RIGID_TOL = 1e-4


class GoalError(ValueError):
    """A goal pose that cannot be used: wrong shape, NaN/inf entries, or not a rigid transform
    (the message says which pose and why)."""


def check_pose(T: torch.Tensor, name: str = "T_goal") -> torch.Tensor:
    """Validate homogeneous transforms at an API boundary: the one goal check of ggik (graphs,
    joint recovery, the solver and refinement all call it). A host sync.

    Args:
        T: (..., 4, 4) floating tensor.
        name: how the argument is called in error messages.
    Returns:
        ``T`` unchanged.
    Raises:
        GoalError (a ValueError): not a floating tensor of shape (..., 4, 4), NaN/inf entries,
            or a matrix that is not a rigid transform within :data:`RIGID_TOL` (rotation block
            not orthonormal or a reflection, bottom row not [0, 0, 0, 1]), checked in float64.
            The message names the first bad matrix (``T_goal[i]``) and its deviations.
    """
    if not isinstance(T, torch.Tensor):
        raise GoalError(f"{name} must be a torch.Tensor of shape (..., 4, 4), got {type(T)}")
    if T.ndim < 2 or tuple(T.shape[-2:]) != (4, 4):
        raise GoalError(f"{name} must have shape (..., 4, 4), got {tuple(T.shape)}")
    if not T.is_floating_point():
        raise GoalError(f"{name} must be a floating-point tensor, got {T.dtype}")
    if T.numel() == 0:
        return T
    flat = T.detach().reshape(-1, 4, 4).to(torch.float64)
    finite = torch.isfinite(flat).flatten(1).all(1)
    if not bool(finite.all()):
        i = int((~finite).nonzero()[0])
        raise GoalError(f"{_where(T, name, i)} contains NaN or inf")
    R = flat[:, :3, :3]
    eye = torch.eye(3, dtype=flat.dtype, device=flat.device)
    ortho = (R.transpose(1, 2) @ R - eye).abs().flatten(1).amax(1)
    det = torch.linalg.det(R)
    bottom_ref = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=flat.dtype, device=flat.device)
    bottom = (flat[:, 3] - bottom_ref).abs().amax(1)
    bad = (ortho > RIGID_TOL) | (det <= 0) | (bottom > RIGID_TOL)
    if bool(bad.any()):
        i = int(bad.nonzero()[0])
        raise GoalError(
            f"{_where(T, name, i)} is not a rigid transform: |RᵀR - I| = {float(ortho[i]):.2e}, "
            f"det R = {float(det[i]):.4f}, bottom row off by {float(bottom[i]):.2e} "
            f"(tolerance {RIGID_TOL:g}; expected a rotation block and a bottom row [0, 0, 0, 1])"
        )
    return T


def _where(T: torch.Tensor, name: str, flat_index: int) -> str:
    """``name`` with the index of matrix ``flat_index`` of T (..., 4, 4): ``T_goal[2]``,
    ``T_goal[1, 0]``, or ``T_goal`` for a single matrix."""
    lead = T.shape[:-2]
    if not lead:
        return name
    idx = []
    for size in reversed(lead):
        idx.append(flat_index % size)
        flat_index //= size
    return f"{name}[{', '.join(str(i) for i in reversed(idx))}]"
