r"""Batched Levenberg–Marquardt polish of IK configurations inside the joint limits.

Each configuration is refined on its own (no coupling between samples), so a set of diverse
approximate solutions becomes a set of exact, still diverse, solutions. The residual of a
configuration q for a goal (R_g, t_g), in the canonical frame F0, is

.. math:: e(q) = \begin{bmatrix} t_g - t(q) \\ w \, \log(R_g R(q)^\top)^\vee \end{bmatrix}
          \in \mathbb{R}^6,

with the geometric Jacobian :math:`J_i = [z_i \times (p_{ee} - p_i);\ z_i]` of revolute joint i
(origin :math:`p_i`, unit axis :math:`z_i`), so :math:`e(q + \delta) \approx e(q) - J\delta`.
One step solves :math:`(J_f^\top J_f + \lambda I)\,\delta = J_f^\top e` where :math:`J_f` has the
columns of joints that sit on a limit and are pushed outwards by the gradient zeroed (an active
set), and projects :math:`q + \delta` onto the joint-limit box. A step is kept only when it
lowers :math:`\lVert e \rVert^2`; then :math:`\lambda` shrinks, otherwise it grows. A sample
stops when it meets the tolerances, when :math:`\lambda` exceeds ``max_damping`` (no descent
left: a local minimum or a limit corner), after 10 steps in a row that lower its cost by less
than a millionth (a local minimum approached by ever smaller steps), or after ``max_iters``
steps. All arithmetic is in
float64, whatever the input dtype.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .._checks import check_bool, check_float, check_int
from .._lie import so3_log_generic
from ..metrics import greedy_distinct, pose_errors
from ..robots.poses import check_pose
from ._goals import GoalError, as_goal_tensor, check_goals
from .solution import REFINED_TOL, IKSolution, sort_solutions

__all__ = [
    "RefineResult",
    "refine",
    "random_restart_ik",
    "geometric_jacobian",
    "DEFAULT_POS_TOL",
    "DEFAULT_ROT_TOL",
]

# Well below the refined success criterion (1 mm, 0.1° = 1.75e-3 rad), so that a converged
# sample is a success with a wide margin and float32 round-off of the result cannot undo it.
DEFAULT_POS_TOL = 1e-5  # metres
DEFAULT_ROT_TOL = 1e-4  # radians
# A sample also stops after this many steps in a row that lower its cost by less than this
# fraction (a local minimum: accepted steps that gain nothing keep λ from ever growing).
_STALL_STEPS = 10
_STALL_GAIN = 1e-6
#: joint-space distance (rad) below which two converged samples count as one solution
SAME_SOLUTION_RAD = 1e-3


@dataclass
class RefineResult:
    """Output of :func:`refine`; shapes follow the input ``q`` (..., dof).

    Attributes:
        q: (..., dof) refined joint angles inside the limits, input dtype.
        position_error: (...) metres.  rotation_error: (...) radians.
        converged: (...) bool, within ``pos_tol`` and ``rot_tol``.
        iterations: (...) long, steps taken by each sample (accepted or not).
    """

    q: torch.Tensor
    position_error: torch.Tensor
    rotation_error: torch.Tensor
    converged: torch.Tensor
    iterations: torch.Tensor


def geometric_jacobian(origins: torch.Tensor, zs: torch.Tensor) -> torch.Tensor:
    """Geometric Jacobian of a revolute chain from its frames.

    Args:
        origins, zs: (..., dof+1, 3) origins and unit z axes of the joint frames F0..F(n-1) and
            the end-effector frame Fn, as returned by :meth:`ggik.Robot.frames`.
    Returns:
        (..., 6, dof): rows 0-2 linear velocity of the end-effector origin, rows 3-5 angular
        velocity, both in the frame the inputs are expressed in, per unit joint rate.
    """
    return _jacobian_t(torch.stack((zs, origins), -2)).transpose(-1, -2)


def _jacobian_t(frames: torch.Tensor) -> torch.Tensor:
    """(..., dof+1, 2, 3) frames (z axis, origin; :meth:`ggik.Robot.pose_and_frames`) ->
    (..., dof, 6): the transposed geometric Jacobian, the layout the normal equations use."""
    z = frames[..., :-1, 0, :]
    p = frames[..., 1, :]
    linear = torch.linalg.cross(z, p[..., -1:, :] - p[..., :-1, :], dim=-1)
    return torch.cat([linear, z], -1)


def _residual(T, goal, rot_weight):
    """(M, 6) residual of poses T (M, 4, 4) in F0 for goals (M, 3, 4) = [R_goal | t_goal]
    (the rotation part is exact except within ~1e-8 rad of π, :func:`ggik._lie.so3_log_generic`:
    a start that far off is moved by the position part or stops as stalled)."""
    e_rot = so3_log_generic(torch.bmm(goal[:, :, :3], T[:, :3, :3].transpose(1, 2)))
    if rot_weight != 1.0:
        e_rot = rot_weight * e_rot
    return torch.cat([goal[:, :, 3] - T[:, :3, 3], e_rot], -1)


def _lm(robot, q, goal, lower, upper, wraps, *, max_iters, pos_tol, rot_tol, damping,
        max_damping, rot_weight, stop=None):  # fmt: skip
    """Core loop on flat float64 tensors: q (M, n), goal (M, 3, 4) = [R_goal | t_goal];
    ``wraps``: :func:`_wrapping` of the limits. ``stop``: a :class:`_StopAtK` that ends a
    goal's samples once it has enough solutions.

    A step costs a fixed number of small kernels whatever M (about 130 torch calls for a
    7-joint arm, three a joint in the chain), because one goal's samples (M = 32) are where
    per-kernel overhead, not arithmetic, is the time: the state of the rows still iterating
    is compacted (a row that stops is written back once and leaves the working set, so a
    step runs no scatters), the frames travel as one tensor, and the active set masks the
    Jacobian in place of products with a mask."""
    M, n = q.shape
    T, frames = robot.pose_and_frames(q)
    e = _residual(T, goal, rot_weight)
    cost = (e * e).sum(-1)
    lam = torch.full((M,), float(damping), dtype=q.dtype, device=q.device)
    iterations = torch.zeros(M, dtype=torch.long, device=q.device)
    consts = _step_constants(lower, upper, n, wraps)
    # squared tolerances of the position and rotation halves of the residual
    tol2 = torch.tensor([pos_tol**2, (rot_tol * rot_weight) ** 2], dtype=q.dtype,
                        device=q.device)  # fmt: skip
    converged = torch.zeros(M, dtype=torch.bool, device=q.device)

    rows = torch.arange(M, device=q.device)
    qa, ea, costa, lama, fa, ga = q, e, cost, lam, frames, goal
    stalla = torch.zeros(M, dtype=torch.long, device=q.device)
    for step in range(max_iters + 1):
        m = qa.shape[0]
        conv = (ea.view(m, 2, 3).square().sum(-1) <= tol2).all(-1)
        done = conv | (lama > max_damping) | (stalla >= _STALL_STEPS)
        if step == max_iters:
            break
        if bool(done.any()):
            if stop is not None and bool(conv.any()):
                q[rows[conv]] = qa[conv]
                converged[rows[conv]] = True
                done |= stop(converged, q)[rows]
            q[rows[done]] = qa[done]
            iterations[rows[done]] = step
            left = ~done
            rows, qa, ea, costa, lama = rows[left], qa[left], ea[left], costa[left], lama[left]
            stalla, fa, ga = stalla[left], fa[left], ga[left]
            if rows.numel() == 0:
                break
        qa, ea, costa, lama, fa, stalla = _lm_step(robot, qa, ea, costa, lama, fa, ga, stalla,
                                                   consts, rot_weight)  # fmt: skip
    if rows.numel():  # the rows that took all max_iters steps
        q[rows] = qa.clone()  # qa may still be q itself (no step taken, e.g. max_iters=0)
        iterations[rows] = max_iters
    return q, iterations


def _step_constants(lower, upper, n: int, wraps=None) -> tuple:
    """What every step of one refinement reads: the limits, which joints wrap
    (:func:`_wrapping`), the edges at which a joint counts as on a limit, the (n, n) identity
    and the damping's factors after an accepted and a rejected step."""
    edge = 1e-10  # a joint this close to a limit counts as on it
    low_edge, high_edge = lower + edge, upper - edge
    if wraps is not None:  # a wrapping joint has no blocking limit: its edges are at infinity
        low_edge = torch.where(wraps, -math.inf, low_edge)
        high_edge = torch.where(wraps, math.inf, high_edge)
    eye = torch.eye(n, dtype=lower.dtype, device=lower.device)
    shrink, grow = (torch.tensor(f, dtype=lower.dtype, device=lower.device) for f in (1 / 3, 4.0))
    return lower, upper, wraps, low_edge, high_edge, eye, shrink, grow


def _lm_step(robot, q, e, cost, lam, frames, goal, stall, consts, rot_weight):
    """One damped Gauss-Newton step of the m rows still iterating (q (m, n), residuals e
    (m, 6), costs, damping λ, frames (m, n+1, 2, 3), goals (m, 3, 4), stall counts; ``consts``:
    :func:`_step_constants`): a step that lowers a row's cost is taken and λ shrinks, else
    the row stays and λ grows. Returns the new (q, e, cost, λ, frames, stall)."""
    lower, upper, wraps, low_edge, high_edge, eye, shrink, grow = consts
    m = q.shape[0]
    Jt = _jacobian_t(frames)  # (m, n, 6)
    if rot_weight != 1.0:
        Jt[:, :, 3:] *= rot_weight
    g = torch.bmm(Jt, e.unsqueeze(-1)).squeeze(-1)  # descent direction in q
    # a joint on a limit that the gradient pushes outwards is held (an active set)
    blocked = torch.where(g < 0, q <= low_edge, q >= high_edge)
    Jt = Jt.masked_fill(blocked.unsqueeze(-1), 0.0)
    H = torch.baddbmm(lam.view(m, 1, 1) * eye, Jt, Jt.transpose(1, 2))
    # H is positive definite (lambda > 0); solve_ex skips the error check's device sync
    dq = torch.linalg.solve_ex(H, g.masked_fill(blocked, 0.0))[0]
    q_new = _project(q + dq, lower, upper, wraps)
    T_n, f_n = robot.pose_and_frames(q_new)
    e_n = _residual(T_n, goal, rot_weight)
    cost_n = (e_n * e_n).sum(-1)
    accept = cost_n < cost
    # steps that gain almost nothing: a local minimum (often on a limit), not a solution
    stall = (stall + 1).masked_fill_(cost_n < cost * (1 - _STALL_GAIN), 0)
    keep = accept.unsqueeze(-1)
    return (
        torch.where(keep, q_new, q),
        torch.where(keep, e_n, e),
        torch.where(accept, cost_n, cost),
        torch.where(accept, shrink, grow).mul_(lam).clamp_min_(1e-12),
        torch.where(keep.view(m, 1, 1, 1), f_n, frames),
        stall,
    )


class _StopAtK:
    """Ends a goal's refinement once ``k`` of its samples have converged at least ``distance``
    (rad, :func:`ggik.metrics.wrapped_distances`) apart: the solutions asked for are found,
    and its other samples would only cost iterations. Samples are rows of (M, n), ``S`` per
    goal, goal after goal."""

    def __init__(self, M: int, S: int, k: int, distance: float, device):
        self.S, self.k, self.distance = S, k, distance
        self.satisfied = torch.zeros(M // S, dtype=torch.bool, device=device)
        self.checked = torch.zeros(M // S, dtype=torch.long, device=device)

    def __call__(self, converged: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        conv = converged.view(-1, self.S)
        count = conv.sum(-1)
        # a goal is checked again only when it has converged more samples since its last check
        todo = torch.nonzero((count >= self.k) & (count > self.checked) & ~self.satisfied)
        if todo.numel():
            goals = todo.flatten()
            self.checked[goals] = count[goals]
            kept = greedy_distinct(q.view(-1, self.S, q.shape[-1])[goals], conv[goals],
                                   self.distance)  # fmt: skip
            self.satisfied[goals] = kept.sum(-1) >= self.k
        return self.satisfied.repeat_interleave(self.S)


def _wrapping(lower: torch.Tensor, upper: torch.Tensor) -> torch.Tensor | None:
    """(dof,) bool: the joints whose range spans a full turn, or None where none does. Such
    a joint has no blocking limit: q and q ± 2π are the same pose, so it wraps around instead
    of sticking (the UR10's elbow at ±π)."""
    wraps = (upper - lower) >= 2 * math.pi - 1e-9
    return wraps if bool(wraps.any()) else None


def _project(q, lower, upper, wraps):
    """Bring q into the box: joints with a full turn of range wrap by 2π, others clamp
    (``wraps``: :func:`_wrapping`; None: no joint wraps)."""
    if wraps is None:
        return q.clamp(lower, upper)
    two_pi = 2 * math.pi
    below = (lower - q).clamp_min(0)
    above = (q - upper).clamp_min(0)
    wrapped = q + two_pi * torch.ceil(below / two_pi) - two_pi * torch.ceil(above / two_pi)
    return torch.where(wraps, wrapped, q).clamp(lower, upper)


def _broadcast_goals(q: torch.Tensor, T_goal: torch.Tensor) -> torch.Tensor:
    # (..., 4, 4) per configuration, one goal per row of samples (q (B, S, n), T (B, 4, 4)),
    # or one (4, 4) goal for all.
    if T_goal.ndim == 2:
        T_goal = T_goal.reshape((1,) * (q.ndim - 1) + (4, 4))
    elif T_goal.ndim == q.ndim:
        T_goal = T_goal.unsqueeze(-3)
    elif T_goal.ndim != q.ndim + 1:
        raise GoalError(
            f"T_goal of shape {tuple(T_goal.shape)} does not match q of shape {tuple(q.shape)}: "
            "use (..., 4, 4) per configuration or (B, 4, 4) for q (B, S, dof)"
        )
    try:
        return T_goal.expand(q.shape[:-1] + (4, 4))
    except RuntimeError:
        raise GoalError(
            f"T_goal of shape {tuple(T_goal.shape)} does not broadcast with q {tuple(q.shape)}"
        ) from None


def refine(
    robot,
    q: torch.Tensor,
    T_goal: torch.Tensor,
    *,
    max_iters: int = 100,
    pos_tol: float = DEFAULT_POS_TOL,
    rot_tol: float = DEFAULT_ROT_TOL,
    damping: float = 1e-2,
    max_damping: float = 1e8,
    rot_weight: float = 1.0,
    stop_after: int | None = None,
    stop_distance: float = SAME_SOLUTION_RAD,
    validate: bool = True,
) -> RefineResult:
    """Polish configurations towards their goals, staying inside the joint limits.

    Args:
        robot: a :class:`ggik.Robot`.
        q: (..., dof) starting configurations (clamped into the limits first), radians; e.g.
            (dof,) for one, (S, dof) for several, (B, S, dof), or with a 0 in the leading
            dimensions for none.
        T_goal: goals in the robot's base frame (tensor, array or nested lists): one (4, 4)
            goal for all of ``q``, (..., 4, 4) matching ``q``'s leading dimensions, or, for
            ``q`` (B, S, dof), (B, 4, 4): one goal per row of samples.
        max_iters: most steps per sample.
        pos_tol, rot_tol: a sample stops once within both (metres, radians).
        damping: initial λ (units of JᵀJ, m²); max_damping: a sample whose λ grows past this
            has no descent step left and stops.
        rot_weight: metres per radian in the residual (1: one radian counts like one metre).
        stop_after: for ``q`` (..., S, dof), the S samples of a goal: once ``stop_after`` of a
            goal's samples have converged, pairwise at least ``stop_distance`` apart (rad, joint
            differences wrapped into [-pi, pi]), its other samples stop where they are (None:
            every sample runs until it converges or stops by itself). The solver's ``k``.
        stop_distance: see ``stop_after``; the default only tells apart samples that
            converged onto the same solution.
        validate: check ``q``, ``T_goal`` and the options (False: the caller has, where they
            entered, e.g. :meth:`ggik.solve.IKSolver.solve`; then ``q`` must be a finite
            tensor and ``T_goal`` a tensor of rigid transforms on ``q``'s device).
    Returns:
        :class:`RefineResult` with shapes (..., dof) and (...) of ``q``'s leading dimensions,
        on ``q``'s device and dtype.
    Raises:
        ValueError: a ``q`` of the wrong shape or with NaN/inf, or bad options.
        GoalError: goals of the wrong shape, with NaN/inf, or not rigid transforms (goals
            that do not broadcast with ``q`` also without ``validate``).
    """
    if validate:
        q = robot.check_q(q)
        _check_options(max_iters, pos_tol, rot_tol, damping, max_damping, rot_weight)
        check_int("stop_after", stop_after, optional=True)
        check_float("stop_distance", stop_distance, 0.0, low_open=True, unit="radians")
        T_goal = as_goal_tensor(T_goal).to(device=q.device)
        if T_goal.ndim < 2 or T_goal.shape[-2:] != (4, 4):
            raise GoalError(
                f"T_goal must have shape (4, 4) or (..., 4, 4), got {tuple(T_goal.shape)}"
            )
        check_pose(T_goal)
    T_goal = _broadcast_goals(q, T_goal)
    shape = q.shape[:-1]
    q64 = q.detach().reshape(-1, robot.dof).to(torch.float64)
    T64 = robot.canonical_from_base(T_goal.detach().reshape(-1, 4, 4).to(torch.float64))
    lower = robot.lower.to(q64)
    upper = robot.upper.to(q64)
    wraps = _wrapping(lower, upper)
    q64 = _project(q64, lower, upper, wraps).contiguous()
    stop = None
    if stop_after is not None and q64.shape[0]:
        S = q.shape[-2] if q.ndim >= 2 else 1
        stop = _StopAtK(q64.shape[0], S, stop_after, float(stop_distance), q.device)
    if q64.shape[0] == 0:
        iterations = torch.zeros(0, dtype=torch.long, device=q.device)
    else:
        q64, iterations = _lm(
            robot,
            q64,
            T64[:, :3].contiguous(),
            lower,
            upper,
            wraps,
            max_iters=max_iters,
            pos_tol=pos_tol,
            rot_tol=rot_tol,
            damping=damping,
            max_damping=max_damping,
            rot_weight=rot_weight,
            stop=stop,
        )
    pos_err, rot_err = pose_errors(robot.fk_canonical(q64), T64)
    return RefineResult(
        q=q64.to(q.dtype).reshape(shape + (robot.dof,)),
        position_error=pos_err.to(q.dtype).reshape(shape),
        rotation_error=rot_err.to(q.dtype).reshape(shape),
        converged=((pos_err <= pos_tol) & (rot_err <= rot_tol)).reshape(shape),
        iterations=iterations.reshape(shape),
    )


def _check_options(max_iters, *positive) -> None:
    """The refinement options, each checked (a ValueError naming it): ``max_iters`` >= 0, then
    as many of ``pos_tol``, ``rot_tol``, ``damping``, ``max_damping``, ``rot_weight`` as given,
    in that order, > 0."""
    check_int("max_iters", max_iters, 0)
    names = ("pos_tol", "rot_tol", "damping", "max_damping", "rot_weight")
    for name, value in zip(names, positive, strict=False):
        check_float(name, value, 0.0, low_open=True)


def random_restart_ik(
    robot,
    T_goal,
    num_samples: int = 32,
    *,
    k: int | None = None,
    generator: torch.Generator | None = None,
    max_iters: int = 100,
    pos_tol: float = DEFAULT_POS_TOL,
    rot_tol: float = DEFAULT_ROT_TOL,
    stop_at_k: bool = True,
) -> IKSolution:
    """The numerical baseline: :func:`refine` from ``num_samples`` uniformly random starts.

    Args:
        robot: a :class:`ggik.Robot`.
        T_goal: (4, 4) or (B, 4, 4) goals in the base frame (B may be 0).
        num_samples: random starts per goal (drawn on the CPU from ``generator``).
        k: keep the best ``k`` per goal (all when None).
        stop_at_k: with ``k``, a goal's starts stop once ``k`` of them have converged onto
            different solutions (:func:`refine`'s ``stop_after``); the rest are returned
            unrefined, after them. False: every start runs to the end.
    Returns:
        :class:`IKSolution` (B, S) sorted best first, success at 1 mm / 0.1°, float64 tensors
        on the robot's device; for one (4, 4) goal without the leading B (``q`` (S, dof),
        errors (S,)), for B = 0 empty.
    """
    check_int("num_samples", num_samples)
    check_int("k", k, 1, num_samples, optional=True)
    check_bool("stop_at_k", stop_at_k)
    _check_options(max_iters, pos_tol, rot_tol)
    T_goal, single = check_goals(T_goal, dtype=torch.float64)
    device = robot.lower.device
    T_goal = T_goal.to(device)
    B = T_goal.shape[0]
    # drawn on the CPU (torch's default generator without one), whatever the robot's device
    cpu = generator if generator is not None else torch.default_generator
    q0 = robot.sample(B * num_samples, cpu, dtype=torch.float64).view(B, num_samples, robot.dof)
    stop_after = k if stop_at_k and k is not None else None
    res = refine(robot, q0, T_goal, max_iters=max_iters, pos_tol=pos_tol, rot_tol=rot_tol,
                 stop_after=stop_after, validate=False)  # fmt: skip
    T_ee = robot.fk(res.q)
    sol = sort_solutions(
        res.q,
        T_ee,
        res.position_error,
        res.rotation_error,
        robot.within_limits(res.q),
        REFINED_TOL,
        refined=True,
        k=k,
    )
    return sol._map(lambda x: x[0]) if single else sol
