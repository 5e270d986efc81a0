r"""Joint angles from node positions (the paper's fromPoints), batched over problems and samples.

Sweep from the base. With frames F0..F(i-1) rebuilt from the angles found so far, joint i's
angle is the rotation about its axis that best maps the zero-angle positions of the points
link i carries (p_i, q_i; on the last link p_n, q_n, r_n) onto the given ones, a 1-D Procrustes
problem with the closed form

.. math:: \theta_i = \operatorname{atan2}\Big(\sum_k (a_k \times u_k)_z,\;
          \sum_k a_{k\perp} \cdot u_{k\perp}\Big)

(a_k zero-angle, u_k given, both in F(i-1); only components perpendicular to the axis enter, so
points on the axis drop out). The last joint adds the three axes of the goal frame to the sum,
so it is defined even when the end effector lies on the last axis.

Joints whose points all lie on their axis sit on a line with the next joint's axis; only their
(signed) sum is determined. The sum is measured at the next joint and then split by the
**minimum-norm rule**: among all splits with every angle inside its limits that give the same
rotation (mod 2π), take the one with the smallest sum of squared angles (the rotation is shared
evenly where the limits allow).

Every other angle is shifted by a multiple of 2π into the joint limits where possible; when
several shifts fit (limits wider than 2π, as on the UR10) the one nearest 0 is taken, and when
none fits the one nearest the limit interval (the angle is not clamped, so FK still matches the
points; clamp with ``robot.lower``/``robot.upper`` if feasibility matters more).
"""

from __future__ import annotations

import math

import torch

from ..robots import Robot
from .build import _check_robot, check_pose
from .structure import GraphStructure, structure

__all__ = ["joints_from_points"]

_TWO_PI = 2 * math.pi


def joints_from_points(
    robot: Robot, pos: torch.Tensor, T_goal: torch.Tensor, *, validate: bool = True
) -> torch.Tensor:
    """Recover joint angles from predicted node positions and the goal pose.

    Args:
        robot: the robot whose graph ``pos`` belongs to.
        pos: (..., N, 3) node positions in the canonical frame F0, node order of
            :func:`ggik.graph.points`.
        T_goal: (..., 4, 4) goal poses in the robot's **base** frame; leading dimensions
            broadcast with ``pos``'s (e.g. pos (B, S, N, 3) with T_goal (B, 1, 4, 4)).
        validate: check shapes and goal rigidity (a host sync; skip for validated inputs).
    Returns:
        q: (broadcast leading dims, dof), dtype of ``pos``, inside the joint limits wherever a
        2π shift allows (see the module docstring for the rules).
    """
    _check_robot(robot)
    struct = structure(robot)
    if validate:
        _validate(robot, struct, pos, T_goal)
    dtype, device = pos.dtype, pos.device
    T_goal = T_goal.to(device=device, dtype=dtype)
    lead = torch.broadcast_shapes(pos.shape[:-2], T_goal.shape[:-2])
    R_goal = robot.canonical_from_base(T_goal)[..., :3, :3]

    n = struct.dof
    A_R = struct.cast("A_R", dtype, device)
    A_t = struct.cast("A_t", dtype, device)
    w_dot = struct.cast("procrustes_dot", dtype, device)
    w_cross = struct.cast("procrustes_cross", dtype, device)
    nodes = struct.cast("link_nodes", None, device)

    R = torch.eye(3, dtype=dtype, device=device).expand(pos.shape[:-2] + (3, 3))
    o = torch.zeros(pos.shape[:-2] + (3,), dtype=dtype, device=device)
    thetas = []
    for i in range(n):
        if struct.degenerate[i]:
            # measured as part of the next joint's angle; split after the sweep
            theta = torch.zeros(o.shape[:-1], dtype=dtype, device=device)
        else:
            P = pos[..., nodes[i], :]  # (..., 3, 3)
            U = (P - o.unsqueeze(-2)) @ R[..., :, :2]  # (..., 3, 2): x, y in F(i-1)
            dot = (U * w_dot[i]).sum((-1, -2))
            cross = (U * w_cross[i]).sum((-1, -2))
            if i == n - 1:
                G = R[..., :, :2].transpose(-1, -2) @ R_goal  # (..., 2, 3)
                dot = dot + (G * struct.cast("goal_dot", dtype, device)).sum((-1, -2))
                cross = cross + (G * struct.cast("goal_cross", dtype, device)).sum((-1, -2))
            theta = torch.atan2(cross, dot)
        thetas.append(theta)
        if i < n - 1:
            c, s = torch.cos(theta).unsqueeze(-1), torch.sin(theta).unsqueeze(-1)
            x, y = R[..., :, 0], R[..., :, 1]
            M = torch.stack([c * x + s * y, c * y - s * x, R[..., :, 2]], -1)  # R Rz(theta)
            o = o + M @ A_t[i]
            R = M @ A_R[i]
    q = torch.stack([t.expand(lead) for t in thetas], -1)
    return _wrap(struct, q)


def _validate(robot: Robot, struct: GraphStructure, pos, T_goal) -> None:
    N = struct.num_nodes
    if not isinstance(pos, torch.Tensor) or not pos.is_floating_point():
        raise ValueError(f"pos must be a floating-point tensor of shape (..., {N}, 3)")
    if pos.ndim < 2 or tuple(pos.shape[-2:]) != (N, 3):
        raise ValueError(
            f"pos has shape {tuple(pos.shape)}, but robot {robot.name!r} has {N} nodes: "
            f"expected (..., {N}, 3)"
        )
    check_pose(T_goal)
    try:
        torch.broadcast_shapes(pos.shape[:-2], T_goal.shape[:-2])
    except RuntimeError:
        raise ValueError(
            f"leading dimensions of pos {tuple(pos.shape[:-2])} and T_goal "
            f"{tuple(T_goal.shape[:-2])} do not broadcast"
        ) from None


def _wrap(struct: GraphStructure, q: torch.Tensor) -> torch.Tensor:
    """Shift each angle by 2πk into its limits (nearest 0 among several), split collinear
    groups (minimum-norm rule)."""
    dtype, device = q.dtype, q.device
    lower = struct.cast("lower", dtype, device)
    upper = struct.cast("upper", dtype, device)
    K = struct.wrap_turns
    turns = torch.arange(-K, K + 1, dtype=dtype, device=device) * _TWO_PI
    cand = q.unsqueeze(-1) + turns  # (..., n, 2K+1)
    lo, hi = lower.unsqueeze(-1), upper.unsqueeze(-1)
    violation = (lo - cand).clamp(min=0) + (cand - hi).clamp(min=0)
    inside = violation == 0
    # inside: prefer small |angle|; none inside: the least violation
    score = torch.where(inside, cand.abs(), 1e6 + violation)
    best = score.argmin(-1, keepdim=True)
    out = cand.gather(-1, best).squeeze(-1)
    for members, signs in struct.collinear_groups:
        psi = q[..., members[-1]]  # the others were held at 0 during the sweep
        split = _split(psi, lower[members], upper[members], signs)
        out = out.clone() if out is q else out
        out[..., members] = split
    return out


def _split(psi, lower, upper, signs) -> torch.Tensor:
    """Angles theta (..., m) with sum_k s_k theta_k = psi (mod 2π), inside the limits, of
    minimum sum of squares; the sum is clamped to what the limits allow and the excess put
    on the last member when no 2π shift fits."""
    s = torch.tensor(signs, dtype=psi.dtype, device=psi.device)
    # in phi_k = s_k theta_k the constraint is a plain sum
    lo = torch.where(s > 0, lower, -upper)
    hi = torch.where(s > 0, upper, -lower)
    # phi_k = clamp(lam, lo_k, hi_k) minimises sum phi^2 for sum phi = Psi; g(lam) = sum phi
    # is piecewise linear with breakpoints at the limits.
    breaks = torch.cat([lo, hi]).sort().values
    g = torch.clamp(breaks.unsqueeze(-1), lo, hi).sum(-1)
    span = float(torch.maximum(lo.abs(), hi.abs()).sum())
    C = int(math.ceil((span + math.pi) / _TWO_PI))
    turns = torch.arange(-C, C + 1, dtype=psi.dtype, device=psi.device) * _TWO_PI
    Psi = psi.unsqueeze(-1) + turns  # (..., C')
    Psi_in = Psi.clamp(g[0], g[-1])
    idx = torch.searchsorted(g, Psi_in.contiguous()).clamp(1, len(g) - 1)
    b_lo, b_hi, g_lo, g_hi = breaks[idx - 1], breaks[idx], g[idx - 1], g[idx]
    rise = g_hi - g_lo
    lam = torch.where(
        rise > 0, b_lo + (Psi_in - g_lo) * (b_hi - b_lo) / rise.clamp(min=1e-300), b_lo
    )
    phi = torch.clamp(lam.unsqueeze(-1), lo, hi)  # (..., C', m)
    excess = Psi - Psi_in
    cost = torch.where(excess == 0, phi.square().sum(-1), 1e6 + excess.abs())
    best = cost.argmin(-1)
    phi = phi.gather(-2, best[..., None, None].expand(best.shape + (1, len(signs)))).squeeze(-2)
    phi[..., -1] = phi[..., -1] + excess.gather(-1, best.unsqueeze(-1)).squeeze(-1)
    return phi * s
