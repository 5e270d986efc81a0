"""Random IK problems (robot, q, T_goal) and their graph pairs."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from ..robots import Robot, sample_uniform

__all__ = ["derive_seed", "make_generator", "sample_problems", "build_graphs", "split_counts"]


def derive_seed(*keys: int | str) -> int:
    """A 63-bit seed derived from a tuple of integers and strings (stable across processes and
    platforms, unlike ``hash``). Used so that batch ``i`` of a stream, or the problems of one
    robot in a fixed set, depend only on their own key."""
    words: list[int] = []
    for key in keys:
        if isinstance(key, str):
            words.extend(key.encode())
            words.append(0x100)  # separator: ("ab", "c") != ("a", "bc")
        else:
            words.append(int(key) & 0xFFFFFFFFFFFFFFFF)
    state = np.random.SeedSequence(words).generate_state(2, dtype=np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1])) & 0x7FFFFFFFFFFFFFFF


def make_generator(*keys: int | str, device: torch.device | str = "cpu") -> torch.Generator:
    """A fresh ``torch.Generator`` seeded with :func:`derive_seed` of ``keys``."""
    return torch.Generator(device=device).manual_seed(derive_seed(*keys))


def sample_problems(
    robot: Robot, n: int, generator: torch.Generator, dtype: torch.dtype = torch.float64
) -> tuple[torch.Tensor, torch.Tensor]:
    """Draw ``n`` configurations uniformly within the joint limits and their goal poses.

    Returns:
        q (n, dof) and T_goal = FK(q) (n, 4, 4) in the robot's base frame, both ``dtype``.
    """
    q = sample_uniform(robot.lower, robot.upper, n, generator, dtype)  # on the generator's device
    return q, robot.fk(q)


def split_counts(total: int, num_parts: int, offset: int = 0) -> list[int]:
    """Split ``total`` into ``num_parts`` near-equal integers; the ``total % num_parts`` parts
    that get one more start at ``offset`` (so rotating the offset gives every part the same
    share over time)."""
    base, extra = divmod(total, num_parts)
    return [base + int((i - offset) % num_parts < extra) for i in range(num_parts)]


def build_graphs(robots: Sequence[Robot], qs: Sequence[torch.Tensor]):
    """Complete and partial graphs of problems over several robots, in one Batch each.

    Args:
        robots: R robots.
        qs: R tensors (n_r, dof_r) of joint angles (n_r may be 0 for some robots).
    Returns:
        (full, partial): two ``torch_geometric`` Batches holding the same sum(n_r) problems in
        the same order (robot by robot); the goals are FK(q) in each robot's base frame.
    """
    from ..graph import concat_batches, problem_graphs

    fulls, partials = [], []
    for robot, q in zip(robots, qs, strict=True):
        if q.shape[0] == 0:
            continue
        full, partial = problem_graphs(robot, q)  # the chain evaluated once for both
        fulls.append(full)
        partials.append(partial)
    if not fulls:
        raise ValueError("build_graphs: no problems (every robot got 0)")
    if len(fulls) == 1:
        return fulls[0], partials[0]
    return concat_batches(fulls), concat_batches(partials)
