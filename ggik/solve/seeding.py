"""Where the refined solver starts its samples: learned samples, uniform seeds and a fallback.

``IKSolver.solve(..., refine=True)`` polishes ``num_samples`` starting configurations per goal
with :func:`ggik.solve.refine`. A :class:`Seeding` says where they come from:

1. ``round(learned * num_samples)`` of them are the model's samples (at least one when
   ``learned`` > 0), the others are drawn uniformly within the joint limits, like the starts
   of :func:`ggik.solve.random_restart_ik`. Learned samples start close to solutions and
   converge in fewer steps where the model is good; uniform seeds spread over every solution
   branch and do not depend on the model, so the mix keeps the baseline's coverage on arms
   the model knows badly (or not at all), at a fraction of the model's sampling cost.
2. After the refinement, every goal left without a solution (with ``k``: with fewer than ``k``
   different solutions) gets another ``num_samples`` uniform seeds, up to ``fallback_rounds``
   times; its best ``num_samples`` candidates, different solutions first, are kept. A goal
   that has a solution and gained no new one from a round leaves the fallback: fresh seeds
   found nothing more within reach (arms with fewer than ``k`` solutions at most goals would
   otherwise pay every round).

The uniform seeds of a round are drawn once and shared by all goals (common random numbers,
like the model's noise), so a goal's result does not depend on which goals it was solved
with. :data:`SEEDINGS` names the presets; ``"mixed"`` is the default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .._checks import check_choice, check_float, check_int
from ..metrics import greedy_distinct, is_success
from .refine import SAME_SOLUTION_RAD
from .refine import refine as _refine
from .solution import REFINED_TOL, sort_solutions

__all__ = [
    "Seeding",
    "SEEDINGS",
    "DEFAULT_SEEDING",
    "resolve_seeding",
    "refined_samples",
    "finite_starts",
]


@dataclass(frozen=True)
class Seeding:
    """Where the refined solver's samples start (see the module docstring).

    Attributes:
        learned: share of ``num_samples`` drawn from the model, in [0, 1]; the rest are
            uniform within the joint limits (0: the model is not used at all).
        fallback_rounds: rounds of ``num_samples`` further uniform seeds for goals left
            without a solution (with ``k``: short of ``k`` different solutions), >= 0.
    """

    learned: float = 0.0625
    fallback_rounds: int = 2

    def __post_init__(self):
        # frozen: the checked values are set through object.__setattr__
        object.__setattr__(self, "learned", check_float("learned", self.learned, 0.0, 1.0))
        check_int("fallback_rounds", self.fallback_rounds, 0)

    def split(self, num_samples: int) -> tuple[int, int]:
        """(learned, uniform) seed counts for ``num_samples`` seeds per goal."""
        learned = 0 if self.learned == 0 else max(1, math.floor(self.learned * num_samples + 0.5))
        learned = min(learned, num_samples)
        return learned, num_samples - learned


#: the named seedings: ``"mixed"`` (the default: a sixteenth learned, two fallback rounds),
#: ``"learned"`` (every seed from the model, no fallback: the solver before seedings
#: existed) and ``"uniform"`` (random restarts with the fallback, the model unused)
SEEDINGS = {
    "mixed": Seeding(),
    "learned": Seeding(learned=1.0, fallback_rounds=0),
    "uniform": Seeding(learned=0.0),
}
DEFAULT_SEEDING = "mixed"


def resolve_seeding(seeding, learned=None, fallback_rounds=None) -> Seeding:
    """A :class:`Seeding` from a name in :data:`SEEDINGS` or a Seeding, with ``learned`` and
    ``fallback_rounds`` overriding its values where given."""
    if not isinstance(seeding, Seeding):
        # a name (a Seeding passes as it is, checked when it was made)
        seeding = SEEDINGS[check_choice("seeding", seeding, list(SEEDINGS))]
    changes = {}
    if learned is not None:
        changes["learned"] = learned
    if fallback_rounds is not None:
        changes["fallback_rounds"] = fallback_rounds
    return Seeding(**{**seeding.__dict__, **changes}) if changes else seeding


def finite_starts(robot, q: torch.Tensor) -> torch.Tensor:
    """q (..., dof) float64 with every non-finite angle replaced by the middle of its joint's
    range: a degenerate decoded point set can give NaN angles, and the refinement needs finite
    starts."""
    mid = ((robot.lower + robot.upper) / 2).to(q)
    return torch.where(torch.isfinite(q), q, mid)


def _uniform(robot, count: int, goals: int, generator, like: torch.Tensor) -> torch.Tensor:
    """(goals, count, dof) uniform seeds, one draw shared by every goal (count may be 0)."""
    q = robot.sample(count, generator, dtype=torch.float64).to(like.device)
    return q.unsqueeze(0).expand(goals, count, robot.dof)


def _solutions(robot, q, T64, k: int | None, distance: float, errors=None) -> torch.Tensor:
    """(B,) long: a goal's different refined solutions (without ``k``: 1 if it has one, else
    0). ``errors``: the (position, rotation) errors of ``q`` where the caller has them (the
    refinement's own), else they are computed."""
    from ..models.inference import score_joints

    pos, rot = errors if errors is not None else score_joints(robot, q, T64)[1:]
    ok = is_success(pos, rot, *REFINED_TOL) & robot.within_limits(q, tol=1e-6)
    if k is None:
        return ok.any(-1).long()
    return greedy_distinct(q, ok, distance).sum(-1)


def refined_samples(
    solver,
    robot,
    T_model: torch.Tensor,
    T64: torch.Tensor,
    num_samples: int,
    seeding: Seeding,
    *,
    k: int | None,
    generator: torch.Generator | None,
    max_iters: int,
    max_graphs_per_pass: int,
    distinct: float | None,
    stop_at_k: bool,
    batch_invariant: bool = False,
) -> torch.Tensor:
    """The refined samples of ``IKSolver.solve(..., refine=True)``, unsorted.

    Args:
        solver: the :class:`~ggik.solve.IKSolver` (its model draws the learned seeds).
        robot: the robot.
        T_model: (B, 4, 4) goals in the model's dtype and device; T64: the same in float64.
        num_samples: seeds per goal.
        seeding: where they start.
        k, distinct: the solve's; with ``stop_at_k`` a goal stops refining once it has ``k``
            solutions at least ``distinct`` apart (different solutions when None).
        batch_invariant: the model's samples, see :meth:`ggik.solve.IKSolver.solve`.
    Returns:
        q (B, num_samples, dof) float64 on the model's device.
    """
    from ..models.inference import score_joints  # PyG: imported on first use

    B, S = T64.shape[0], num_samples
    learned, uniform = seeding.split(S)
    # Every uniform seed, the fallback rounds' too, in one draw before the model samples: the
    # seeds then depend on the generator's state alone, not on how much of it the model used
    # (a sampler's use may grow with the batch).
    seeds = _uniform(robot, uniform + seeding.fallback_rounds * S, B, generator, T64)
    parts = []
    if learned:
        q = solver.sample_configurations(robot, T_model, learned, generator, max_graphs_per_pass,
                                         batch_invariant)  # fmt: skip
        parts.append(finite_starts(robot, q.to(torch.float64)))
    if uniform:
        parts.append(seeds[:, :uniform])
    q0 = torch.cat(parts, 1) if len(parts) > 1 else parts[0]
    distance = SAME_SOLUTION_RAD if distinct is None else float(distinct)
    stop_after = k if stop_at_k else None

    def polish(q, T):
        # the goals and the options are checked where they entered (IKSolver.solve)
        return _refine(robot, q, T, max_iters=max_iters, stop_after=stop_after,
                       stop_distance=distance, validate=False)  # fmt: skip

    first = polish(q0, T64)
    q = first.q
    want = 1 if k is None else k
    active = torch.arange(B, device=T64.device)  # goals still in the fallback
    last = None  # their solution counts before the last round
    for r in range(seeding.fallback_rounds):
        # the first check reads the refinement's own errors (FK in F0 instead of the base
        # frame: the same errors up to rounding); later rounds have merged pools to score
        errors = (first.position_error, first.rotation_error) if r == 0 else None
        count = _solutions(robot, q[active], T64[active], k, distance, errors)
        need = count < want
        if last is not None:
            # a round of fresh seeds that found no new solution for a goal that has one ends
            # its fallback: the arm has no more within reach there (the Z1: ~1.2 per goal)
            need &= (count > last) | (count == 0)
        active, last = active[need], count[need]
        if active.numel() == 0:
            break
        T_short = T64[active]
        fresh = polish(seeds[active, uniform + r * S : uniform + (r + 1) * S], T_short).q
        pool = torch.cat([q[active], fresh], 1)  # (b, 2S, dof): keep the best S
        T_ee, pos, rot = score_joints(robot, pool, T_short)
        best = sort_solutions(pool, T_ee, pos, rot, robot.within_limits(pool, tol=1e-6),
                              REFINED_TOL, refined=True, k=S, distinct=distance)  # fmt: skip
        q = q.clone()
        q[active] = best.q
    return q
