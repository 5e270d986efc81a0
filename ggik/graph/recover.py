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
    M = math.prod(lead)
    N, n = struct.num_nodes, struct.dof
    # Coordinates first, (N, 3, M) and (3, 3, M): every step below is a handful of
    # elementwise ops over M-long rows instead of tiny matrix products per configuration.
    P = pos.expand(lead + (N, 3)).reshape(M, N, 3).permute(1, 2, 0).contiguous()
    goal_axes = R_goal.expand(lead + (3, 3)).reshape(M, 3, 3).permute(2, 1, 0).contiguous()

    # frame F(i-1): axes x, y, z (3, M) each and origin o (3, M); F0 is the identity
    zeros = torch.zeros(3, M, dtype=dtype, device=device)
    x, y, z = zeros.clone(), zeros.clone(), zeros.clone()
    x[0], y[1], z[2] = 1, 1, 1
    o = zeros
    thetas = []
    for i in range(n):
        if struct.degenerate[i]:
            # measured as part of the next joint's angle; split after the sweep
            theta = torch.zeros(M, dtype=dtype, device=device)
        else:
            # dot = sum_k a_kx u_kx + a_ky u_ky, cross = sum_k a_kx u_ky - a_ky u_kx with
            # u_k = (P_k - o) in F(i-1): with D = sum a_kx (P_k - o), E = sum a_ky (P_k - o),
            # dot = D.x + E.y and cross = D.y - E.x.
            terms = [(P[k] - o, ax, ay) for k, ax, ay in struct.link_points[i]]
            if i == n - 1:
                terms += [(goal_axes[k], ax, ay) for k, ax, ay in struct.goal_axes]
            D = _combine([(v, ax) for v, ax, _ in terms], zeros)
            E = _combine([(v, ay) for v, _, ay in terms], zeros)
            dot = (D * x).sum(0) + (E * y).sum(0)
            cross = (D * y).sum(0) - (E * x).sum(0)
            theta = _atan2(cross, dot)
        thetas.append(theta)
        if i < n - 1:
            c, s = torch.cos(theta), torch.sin(theta)
            x, y = c * x + s * y, c * y - s * x  # R Rz(theta)
            R, t = struct.A_R_list[i], struct.A_t_list[i]
            o = o + _combine([(x, t[0]), (y, t[1]), (z, t[2])], zeros)
            x, y, z = (
                _combine([(x, R[0][j]), (y, R[1][j]), (z, R[2][j])], zeros) for j in range(3)
            )
    q = torch.stack(thetas, -1).reshape(lead + (n,))
    return _wrap(struct, q)


def _atan2(y: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """torch.atan2 (the same values, signed zeros included: atan2(+-0, -0) = +-pi) whose
    gradient is 0 where y = x = 0 (a link whose points all lie on its axis, e.g. decoded onto
    it), whatever torch version computes it: its formula x / (x² + y²) is 0/0 there."""
    degenerate = (y == 0) & (x == 0)
    y = torch.where(degenerate, y.detach(), y)
    x = torch.where(degenerate, torch.copysign(torch.ones_like(x), x), x)
    return torch.atan2(y, x)


def _combine(terms, zeros):
    """sum_k c_k v_k over (v, c) pairs, skipping (near-)zero coefficients: the constant
    transforms of most arms are axis-aligned, so most coefficients are 0 or +-1."""
    out = None
    for v, c in terms:
        if abs(c) < 1e-15:
            continue
        if out is None:
            out = v if c == 1 else (-v if c == -1 else v * c)
        elif c == 1:
            out = out + v
        elif c == -1:
            out = out - v
        else:
            out = out + v * c
    return zeros if out is None else out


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
    # theta is the candidate nearest 0 (atan2: |theta| <= π). Otherwise the inside candidates
    # all lie on one side of 0, so the nearest is the smallest one >= lower (theta < lower) or
    # the largest one <= upper (theta > upper).
    c_low = q + _TWO_PI * torch.ceil((lower - q) / _TWO_PI)  # smallest candidate >= lower
    c_high = q + _TWO_PI * torch.floor((upper - q) / _TWO_PI)  # largest candidate <= upper
    out = torch.where(q < lower, c_low, torch.where(q > upper, c_high, q))
    # no candidate inside (c_high < lower <= upper < c_low): the one nearer the interval
    nearest = torch.where(lower - c_high <= c_low - upper, c_high, c_low)
    out = torch.where(c_low <= c_high, out, nearest)
    for group, (members, _) in enumerate(struct.collinear_groups):
        psi = q[..., members[-1]]  # the others were held at 0 during the sweep
        out[..., members] = _split(psi, struct.split_table(group, dtype, device))
    return out


def _split(psi: torch.Tensor, table: dict) -> torch.Tensor:
    """Angles theta (..., m) with sum_k s_k theta_k = psi (mod 2π), inside the limits, of
    minimum sum of squares; where no 2π shift fits, the sum is clamped to what the limits
    allow and the excess put on the last member (so FK still matches)."""
    lo, hi, breaks, g = table["lo"], table["hi"], table["breaks"], table["g"]
    Psi = psi.unsqueeze(-1) + table["shifts"]  # (..., C) candidate sums
    Psi_in = torch.minimum(torch.maximum(Psi, g[0]), g[-1])
    idx = torch.searchsorted(g, Psi_in.contiguous()).clamp(1, len(g) - 1)
    b_lo, b_hi, g_lo, g_hi = breaks[idx - 1], breaks[idx], g[idx - 1], g[idx]
    rise = g_hi - g_lo
    step = (Psi_in - g_lo) * (b_hi - b_lo) / rise.clamp(min=torch.finfo(psi.dtype).tiny)
    lam = torch.where(rise > 0, b_lo + step, b_lo)
    phi = torch.clamp(lam.unsqueeze(-1), lo, hi)  # (..., C, m)
    excess = Psi - Psi_in
    cost = torch.where(excess == 0, phi.square().sum(-1), 1e6 + excess.abs())
    best = cost.argmin(-1, keepdim=True)  # (..., 1)
    m = lo.shape[0]
    phi = phi.gather(-2, best.unsqueeze(-1).expand(best.shape + (m,))).squeeze(-2)
    phi[..., -1] = phi[..., -1] + excess.gather(-1, best).squeeze(-1)
    return phi * table["signs"]
