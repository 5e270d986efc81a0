"""The result type shared by the learned solver and the numerical baseline."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from ..metrics import M_TO_MM, RAD_TO_DEG, greedy_distinct, is_success

__all__ = ["IKSolution", "RAW_TOL", "REFINED_TOL", "sort_solutions"]

# Success criteria of the paper's protocol as (millimetres, degrees).
RAW_TOL = (10.0, 1.0)
REFINED_TOL = (1.0, 0.1)


@dataclass
class IKSolution:
    """Solutions for B goals, S per goal, sorted best first.

    The shapes follow the goals that were asked: for a batch of B goals (B may be 0) as below,
    for one unbatched (4, 4) goal without the leading B (``q`` (S, dof), errors and flags
    (S,), ``T_ee`` (S, 4, 4); ``batched`` is False).

    Attributes:
        q: (B, S, dof) joint angles, radians.
        position_error: (B, S) ‖t_ee − t_goal‖, metres.
        rotation_error: (B, S) geodesic angle between R_ee and R_goal, radians.
        success: (B, S) bool, within ``tolerance``.
        within_limits: (B, S) bool, every joint inside the robot's limits.
        T_ee: (B, S, 4, 4) poses of the end effector in the base frame reached by ``q``.
        tolerance: (millimetres, degrees) of the success criterion used: 1 cm / 1° for raw
            samples, 1 mm / 0.1° after refinement (the paper's protocol).
        refined: whether the samples were polished by :func:`ggik.solve.refine`.

    Order: by the score max(pos_mm / tol_mm, rot_deg / tol_deg), so successes (score ≤ 1) come
    first and the closest solution is ``q[:, 0]``.
    """

    q: torch.Tensor
    position_error: torch.Tensor
    rotation_error: torch.Tensor
    success: torch.Tensor
    within_limits: torch.Tensor
    T_ee: torch.Tensor
    tolerance: tuple[float, float]
    refined: bool

    @property
    def batched(self) -> bool:
        """Whether the solutions have the leading goal dimension B."""
        return self.q.ndim == 3

    @property
    def num_goals(self) -> int:
        """B (1 for an unbatched solution)."""
        return self.q.shape[0] if self.batched else 1

    @property
    def num_solutions(self) -> int:
        return self.q.shape[-2]

    @property
    def any_success(self) -> torch.Tensor:
        """(B,) bool (a 0-dim bool unbatched): some solution of the goal meets the tolerance."""
        return self.success.any(-1)

    def as_batched(self) -> IKSolution:
        """The same solutions with the leading goal dimension (a batch of one if unbatched)."""
        if self.batched:
            return self
        return self._map(lambda x: x.unsqueeze(0))

    def _map(self, fn) -> IKSolution:
        return IKSolution(
            q=fn(self.q),
            position_error=fn(self.position_error),
            rotation_error=fn(self.rotation_error),
            success=fn(self.success),
            within_limits=fn(self.within_limits),
            T_ee=fn(self.T_ee),
            tolerance=self.tolerance,
            refined=self.refined,
        )

    @property
    def position_error_mm(self) -> torch.Tensor:
        return self.position_error * M_TO_MM

    @property
    def rotation_error_deg(self) -> torch.Tensor:
        return self.rotation_error * RAD_TO_DEG

    def __getitem__(self, goal) -> IKSolution:
        """Select goals of a batched solution (an int keeps a leading dimension of 1)."""
        if not self.batched:
            raise TypeError("an unbatched IKSolution (of one (4, 4) goal) has no goals to select")
        if isinstance(goal, int):
            goal = slice(goal, goal + 1 if goal != -1 else None)
        return self._map(lambda x: x[goal])

    def cpu(self) -> IKSolution:
        return self._map(lambda x: x.cpu())


def sort_solutions(
    q: torch.Tensor,
    T_ee: torch.Tensor,
    position_error: torch.Tensor,
    rotation_error: torch.Tensor,
    within_limits: torch.Tensor,
    tolerance: tuple[float, float],
    refined: bool,
    k: int | None = None,
    out_dtype: torch.dtype | None = None,
    distinct: float | None = None,
) -> IKSolution:
    """Sort each goal's samples best first, keep the best ``k`` and build an :class:`IKSolution`.

    Args:
        q: (B, L, dof); T_ee: (B, L, 4, 4); position_error, rotation_error, within_limits: (B, L);
            B may be 0.
        k: number to keep (all when None).
        out_dtype: floating dtype of the returned tensors (default: that of ``q``).
        distinct: a joint-space distance (rad, :func:`ggik.metrics.wrapped_distances`): the
            successful solutions that are at least this far from every better one kept
            (greedy, best first) come first, then all the others, each group best first.
    """
    tol_mm, tol_deg = tolerance
    score = torch.maximum(
        position_error * (M_TO_MM / tol_mm), rotation_error * (RAD_TO_DEG / tol_deg)
    )
    # NaN (a degenerate sample) sorts last instead of poisoning the order.
    score = torch.nan_to_num(score, nan=float("inf"))
    success = is_success(position_error, rotation_error, tol_mm, tol_deg)
    order = torch.sort(score, dim=-1, stable=True).indices

    def take(x, order):
        idx = order.reshape(order.shape + (1,) * (x.ndim - 2)).expand(order.shape + x.shape[2:])
        return torch.gather(x, 1, idx)

    if distinct is not None:
        kept = greedy_distinct(take(q, order), take(success, order), distinct)
        # stable: the kept ones keep their order, and so do the rest after them
        order = take(order, torch.sort((~kept).to(torch.uint8), dim=1, stable=True).indices)
    if k is not None:
        order = order[:, :k]

    dtype = out_dtype or q.dtype
    position_error, rotation_error = take(position_error, order), take(rotation_error, order)
    return IKSolution(
        q=take(q, order).to(dtype),
        position_error=position_error.to(dtype),
        rotation_error=rotation_error.to(dtype),
        success=take(success, order),
        within_limits=take(within_limits, order),
        T_ee=take(T_ee, order).to(dtype),
        tolerance=tuple(tolerance),
        refined=refined,
    )
