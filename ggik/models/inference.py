r"""From a trained CVAE to scored joint configurations: the one pipeline that training
validation, the solver and the evaluation all run.

.. code-block:: text

    partial graphs --CVAE.sample--> points (B, S, N, 3) --joints_from_points--> q (B, S, dof)
        --Robot.fk--> T_ee (B, S, 4, 4) --pose_errors--> position (m), rotation (rad) errors

:func:`sample_joints` does the first two arrows, :func:`score_joints` the last two (in
float64). :func:`posterior_mean_points` decodes the posterior mean instead of prior samples
(the decoder's precision when the latent encodes the problem's own solution). Robots are never
moved: FK, graphs and joint recovery run on the device and in the dtype of their inputs.
"""

from __future__ import annotations

from contextlib import contextmanager

import torch
from torch import Tensor
from torch_geometric.data import Batch, Data

from ..graph import joints_from_points
from ..metrics import pose_errors
from ..robots import Robot

__all__ = [
    "sample_points",
    "posterior_mean_points",
    "points_to_joints",
    "sample_joints",
    "score_joints",
]


@contextmanager
def _decoding(cvae):
    """Eval mode for the call, and float32 (no autocast): millimetres matter here."""
    was_training = cvae.training
    device = next(cvae.parameters()).device
    if was_training:  # (train() walks every submodule: 2-3 ms a call, so only when needed)
        cvae.eval()
    try:
        with torch.no_grad(), torch.autocast(device_type=device.type, enabled=False):
            yield
    finally:
        if was_training:
            cvae.train()


def _num_graphs(graph: Data | Batch) -> int:
    return graph.num_graphs if isinstance(graph, Batch) else 1


def sample_points(
    cvae,
    partial: Data | Batch,
    num_samples: int,
    generator: torch.Generator | None = None,
    batch_invariant: bool = False,
) -> Tensor:
    """``num_samples`` completions of each of the B partial graphs of one robot.

    Args:
        cvae: a :class:`~ggik.models.CVAE`.
        partial: B partial graphs of one robot (N nodes each).
        num_samples: S.
        generator, batch_invariant: see :meth:`~ggik.models.CVAE.sample`.
    Returns:
        (B, S, N, 3) positions in F0, in the model's dtype.
    """
    B = _num_graphs(partial)
    with _decoding(cvae):
        pos = cvae.sample(partial, num_samples, generator, batch_invariant)  # (S, B * N, 3)
    return pos.reshape(num_samples, B, -1, 3).transpose(0, 1)


def posterior_mean_points(cvae, full: Data | Batch, partial: Data | Batch) -> Tensor:
    """(B, N, 3) decoding of the posterior mean :math:`\\mu_q` of the complete graphs ``full``
    on the partial graphs ``partial`` of the same B problems (one robot)."""
    B = _num_graphs(partial)
    with _decoding(cvae):
        mu, _ = cvae.posterior(full)
        pos = cvae.decode(mu, partial)  # (B * N, 3)
    return pos.reshape(B, -1, 3)


def _per_goal(T_goal: Tensor, extra_dims: int) -> Tensor:
    """(B, 4, 4) -> (B, 1, ..., 1, 4, 4) with ``extra_dims`` ones: one goal per row."""
    return T_goal.reshape(T_goal.shape[:1] + (1,) * extra_dims + (4, 4))


def points_to_joints(
    robot: Robot, pos: Tensor, T_goal: Tensor, dtype: torch.dtype | None = None
) -> Tensor:
    """Joint angles from decoded points, one goal per row.

    Args:
        robot: the robot of every goal.
        pos: (B, S, N, 3) or (B, N, 3) points in F0.
        T_goal: (B, 4, 4) goals in the base frame, already validated.
        dtype: the dtype of the recovery (default: ``pos``'s); points and goals are cast to it.
    Returns:
        q (B, S, dof) or (B, dof) in ``dtype``.
    """
    dtype = dtype if dtype is not None else pos.dtype
    T = _per_goal(T_goal.to(device=pos.device, dtype=dtype), pos.ndim - 3)
    return joints_from_points(robot, pos.to(dtype), T, validate=False)


def sample_joints(
    cvae,
    robot: Robot,
    partial: Data | Batch,
    T_goal: Tensor,
    num_samples: int,
    generator: torch.Generator | None = None,
    dtype: torch.dtype | None = None,
    batch_invariant: bool = False,
) -> Tensor:
    """:func:`sample_points` then :func:`points_to_joints`: q (B, S, dof) in ``dtype``
    (default: the model's) for the B goals ``T_goal`` (B, 4, 4) of the partial graphs."""
    pos = sample_points(cvae, partial, num_samples, generator, batch_invariant)
    return points_to_joints(robot, pos, T_goal, dtype)


def score_joints(robot: Robot, q: Tensor, T_goal: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """FK and pose errors of configurations, in float64 (float32 FK would blur errors below
    about 1e-6 m).

    Args:
        robot: the robot.
        q: (B, S, dof) or (B, dof) joint angles.
        T_goal: (B, 4, 4) goals in the base frame (one per row of ``q``).
    Returns:
        ``(T_ee, position_error, rotation_error)``: (B, S, 4, 4) or (B, 4, 4) poses reached,
        (B, S) or (B,) errors in metres and radians (:func:`ggik.metrics.pose_errors`).
    """
    q64 = q.to(torch.float64)
    T = _per_goal(T_goal.to(device=q.device, dtype=torch.float64), q.ndim - 2)
    T_ee = robot.fk(q64)
    position_error, rotation_error = pose_errors(T_ee, T)
    return T_ee, position_error, rotation_error
