"""Logarithms of rotations and rigid transforms: the one implementation ggik uses.

:func:`so3_angle` is the geodesic angle (``ggik.metrics.rotation_error``), :func:`so3_log`
the rotation vector (the refinement's residual), :func:`se3_log` the twist
(``ggik.metrics.se3_error``). All work on batches in the input's dtype and are accurate near
0 and near π (tested against independent implementations).
"""

from __future__ import annotations

import torch

__all__ = ["so3_angle", "so3_log", "so3_log_generic", "se3_log"]


# Row-major flat indices of R21, R02, R10 and of R12, R20, R01: vee(R - R^T) is their difference.
_SKEW_INDEX = (7, 2, 3, 5, 6, 1)
_skew_index_on: dict = {}  # device -> the index as a tensor there, made once


def _vee_of_skew_part(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 3): vee(R − Rᵀ) = 2 sin θ · axis for a rotation by θ (one gather:
    the refinement calls this every step, where the count of small kernels is the cost)."""
    index = _skew_index_on.get(R.device)
    if index is None:
        index = _skew_index_on[R.device] = torch.tensor(_SKEW_INDEX, device=R.device)
    pm = R.reshape(R.shape[:-2] + (9,)).index_select(-1, index)
    return pm[..., :3] - pm[..., 3:]


def so3_angle(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (...) rotation angles θ in [0, π], radians.

    arccos((tr R − 1) / 2), computed as atan2(‖skew part‖ / 2, (tr R − 1) / 2) so that it stays
    accurate near 0 and π (arccos loses half the digits at small angles).
    """
    cos = (R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    sin = torch.linalg.vector_norm(_vee_of_skew_part(R), dim=-1) / 2
    return torch.atan2(sin, cos)


def _log_parts(R: torch.Tensor):
    """The rotation vector θ / (2 sin θ) · vee(R − Rᵀ) with its skew part, cos θ and θ: exact
    except within about 1e-8 rad of π (where the skew part, 2 sin θ · axis, is down to the
    rounding of R's entries; :func:`so3_log` replaces it there)."""
    skew = _vee_of_skew_part(R)
    cos = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1.0, 1.0)
    sin = torch.linalg.vector_norm(skew, dim=-1) / 2
    theta = torch.atan2(sin, cos)
    factor = theta / (2 * sin).clamp_min(torch.finfo(sin.dtype).tiny)
    return factor.unsqueeze(-1) * skew, skew, cos, theta


def so3_log_generic(R: torch.Tensor) -> torch.Tensor:
    """:func:`so3_log` without its branch near π: the same rotation vectors up to rounding
    where θ < π − 1e-8 or so; within that of π the direction is the skew part's rounding, and
    at θ = π exactly the result is 0. For iterations that only need a descent direction and
    ‖e‖ = θ (the refinement's residual): no device sync, and none of the ~30 kernels of the
    replacement near π, which a batch of random starts needs almost every step (28 % of
    uniformly random rotations are more than arccos(−0.9) = 154° from a goal)."""
    return _log_parts(R)[0]


def so3_log(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (..., 3) rotation vectors θ · axis, θ in [0, π].

    θ / (2 sin θ) times the skew part, with θ = atan2(sin θ, cos θ) from the same sin θ, so the
    ratio stays accurate down to the smallest angles (it tends to 1/2; sin θ = 0 exactly only
    where the skew part is 0). Near π, where the skew part vanishes
    (cos θ < −0.9), the axis comes from the symmetric part, (R + Rᵀ)/2 = cos θ · I + (1 − cos θ)
    · axis axisᵀ, and its sign from the skew part (at θ = π both signs are the same rotation).
    """
    generic, skew, cos, theta = _log_parts(R)
    near = cos < -0.9
    if not bool(near.any()):  # the common case: no rotation near π, nothing to replace
        return generic

    # near π: the best-conditioned column of axis axisᵀ, scaled to unit length
    sym = (R + R.transpose(-1, -2)) / 2
    eye = torch.eye(3, dtype=R.dtype, device=R.device)
    aat = (sym - cos[..., None, None] * eye) / (1 - cos).clamp_min(1e-12)[..., None, None]
    diag = aat.diagonal(dim1=-2, dim2=-1)
    j = diag.argmax(-1, keepdim=True)
    col = torch.gather(aat, -1, j.unsqueeze(-2).expand(aat.shape[:-1] + (1,))).squeeze(-1)
    axis = col / torch.gather(diag, -1, j).clamp_min(1e-12).sqrt()
    sign = torch.where((axis * skew).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(R.dtype)
    near_pi = theta.unsqueeze(-1) * sign * axis
    return torch.where(near.unsqueeze(-1), near_pi, generic)


def se3_log(R: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The twist of the rigid transform with rotation R (..., 3, 3) and translation t (..., 3):
    (ρ (..., 3), φ (..., 3)) with exp([ρ; φ]^) = [R t; 0 1]. φ = :func:`so3_log` (R), ρ =
    V(φ)⁻¹ t with V⁻¹ = I − ½[φ]× + c(θ)[φ]×², c(θ) = (1 − θ sin θ / (2 (1 − cos θ))) / θ² (its
    series below θ = 0.05, where the closed form cancels badly; error < 1e-12)."""
    phi = so3_log(R)
    theta = torch.linalg.vector_norm(phi, dim=-1)
    series = theta < 0.05
    safe = torch.where(series, torch.ones_like(theta), theta)
    th2 = theta.square()
    c = torch.where(
        series,
        1.0 / 12.0 + th2 / 720.0 + th2.square() / 30240.0,
        (1 - safe * torch.sin(safe) / (2 * (1 - torch.cos(safe)))) / safe.square(),
    )
    cross1 = torch.linalg.cross(phi, t)
    cross2 = torch.linalg.cross(phi, cross1)
    rho = t - cross1 / 2 + c.unsqueeze(-1) * cross2
    return rho, phi
