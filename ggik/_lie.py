"""Logarithms of rotations and rigid transforms: the one implementation ggik uses.

:func:`so3_angle` is the geodesic angle (``ggik.metrics.rotation_error``), :func:`so3_log`
the rotation vector (the refinement's residual), :func:`se3_log` the twist
(``ggik.metrics.se3_error``). All work on batches in the input's dtype and are accurate near
0 and near π (tested against independent implementations).
"""

from __future__ import annotations

import torch

__all__ = ["so3_angle", "so3_log", "se3_log"]


def _vee_of_skew_part(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 3): vee(R − Rᵀ) = 2 sin θ · axis for a rotation by θ."""
    return torch.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1
    )


def so3_angle(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (...) rotation angles θ in [0, π], radians.

    arccos((tr R − 1) / 2), computed as atan2(‖skew part‖ / 2, (tr R − 1) / 2) so that it stays
    accurate near 0 and π (arccos loses half the digits at small angles).
    """
    cos = (R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    sin = torch.linalg.vector_norm(_vee_of_skew_part(R), dim=-1) / 2
    return torch.atan2(sin, cos)


def so3_log(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (..., 3) rotation vectors θ · axis, θ in [0, π].

    Stable near 0 (series of θ / (2 sin θ)) and near π, where the skew part vanishes: there
    (cos θ < −0.9) the axis comes from the symmetric part, (R + Rᵀ)/2 = cos θ · I + (1 − cos θ)
    · axis axisᵀ, and its sign from the skew part (at θ = π both signs are the same rotation).
    """
    skew = _vee_of_skew_part(R)
    cos = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1.0, 1.0)
    sin = torch.linalg.vector_norm(skew, dim=-1) / 2
    theta = torch.atan2(sin, cos)
    small = sin < 1e-6
    factor = torch.where(
        small, 0.5 + theta**2 / 12, theta / (2 * torch.where(small, torch.ones_like(sin), sin))
    )
    generic = factor.unsqueeze(-1) * skew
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
