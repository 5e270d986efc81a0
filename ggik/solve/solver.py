"""The learned IK solver: Algorithm 1 of the paper, batched over goals and samples."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import torch

from .._checks import check_bool, check_float, check_int
from ..models.checkpoint import CheckpointError
from ..robots import Robot, load_robot
from ._goals import check_goals
from .seeding import DEFAULT_SEEDING, Seeding, finite_starts, refined_samples, resolve_seeding
from .solution import RAW_TOL, REFINED_TOL, IKSolution, sort_solutions

__all__ = [
    "IKSolver",
    "CheckpointError",
    "PRETRAINED",
    "DEFAULT_PRETRAINED",
    "PRETRAINED_NAME",
    "pretrained_path",
]

#: the models shipped with the package: name -> checkpoint file in ``ggik/pretrained/``
PRETRAINED = {
    "five_robots": "ggik_five_robots.ckpt",  # the five built-in robots (the default)
    "any_arm": "ggik_any_arm.ckpt",  # procedural arms and the five: for arms it never saw
}
DEFAULT_PRETRAINED = "five_robots"
PRETRAINED_NAME = PRETRAINED[DEFAULT_PRETRAINED]


def pretrained_path(name: str | None = None) -> Path:
    """Where a shipped model's checkpoint lives (it may be absent); ``name``: one of
    :data:`PRETRAINED` (None: the default, ``five_robots``).

    Raises:
        CheckpointError: an unknown name (the message lists the shipped ones).
    """
    name = DEFAULT_PRETRAINED if name is None else name
    if name not in PRETRAINED:
        raise CheckpointError(
            f"unknown pretrained model {name!r}; shipped: {', '.join(sorted(PRETRAINED))}"
        )
    return Path(str(resources.files("ggik") / "pretrained" / PRETRAINED[name]))


class IKSolver:
    """Sample many IK solutions per goal with a trained GGIK model.

    Args:
        model: a :class:`ggik.models.CVAE`, or a :class:`ggik.GGIK` LightningModule (its
            ``.cvae`` is used). The solver runs on the model's device and dtype; move the
            model (``model.to("cuda")``) to solve on a GPU.

    Example::

        solver = ggik.IKSolver.from_checkpoint("last.ckpt")
        sol = solver.solve(ggik.load_robot("panda"), T_goal, num_samples=32, refine=True)
        best_q = sol.q[:, 0]  # T_goal (B, 4, 4); for one (4, 4) goal: sol.q[0]
    """

    def __init__(self, model: torch.nn.Module):
        cvae = getattr(model, "cvae", model)
        if not isinstance(cvae, torch.nn.Module) or not callable(getattr(cvae, "sample", None)):
            raise TypeError(
                f"IKSolver needs a ggik.GGIK LightningModule or a ggik.models.CVAE, got "
                f"{type(model).__name__}"
            )
        self.model = model
        self.cvae = cvae
        self._by_name: dict[str, Robot] = {}  # robots given by name or path, loaded once

    def __repr__(self) -> str:
        return f"IKSolver(model={type(self.cvae).__name__}, device={self.device})"

    @classmethod
    def from_checkpoint(cls, path: str | Path, map_location=None) -> IKSolver:
        """Load a solver from a GGIK Lightning checkpoint (``last.ckpt``, ``best.ckpt``); its
        model is the checkpoint's :class:`~ggik.models.CVAE`, read without Lightning
        (:func:`ggik.models.load_cvae`).

        Args:
            map_location: the device of the model (a ``torch.device`` or its name; default:
                the CPU).
        Raises:
            CheckpointError: the file is missing, corrupt, or not a compatible ggik checkpoint.
        """
        from ..models.checkpoint import load_cvae  # PyG: imported on first use

        return cls(load_cvae(path, map_location if map_location is not None else "cpu"))

    @classmethod
    def pretrained(cls, name: str | None = None, map_location=None) -> IKSolver:
        """A model shipped with the package, by name (:data:`PRETRAINED`): ``None`` or
        ``"five_robots"``, the default, trained on the five built-in robots; ``"any_arm"``,
        trained on procedural arms beside the five, for arms neither model saw.

        Raises:
            CheckpointError: an unknown name, or this installation lacks that checkpoint.
        """
        path = pretrained_path(name)
        if not path.is_file():
            raise CheckpointError(
                f"no pretrained checkpoint in this installation (expected {str(path)!r}); "
                "train one with `python -m ggik.train` and use IKSolver.from_checkpoint(path)"
            )
        return cls.from_checkpoint(path, map_location)

    def to(self, device) -> IKSolver:
        """Move the model (and with it the solving) to ``device``; returns ``self``."""
        self.model.to(device)
        return self

    @property
    def device(self) -> torch.device:
        p = next(self.cvae.parameters(), None)
        return p.device if p is not None else torch.device("cpu")

    @property
    def dtype(self) -> torch.dtype:
        p = next(self.cvae.parameters(), None)
        return p.dtype if p is not None else torch.float32

    def _robot(self, robot) -> Robot:
        """A Robot as given, or the one a built-in name or URDF path names (loaded once). It
        is not moved: FK, graphs and joint recovery follow the device of their inputs."""
        if isinstance(robot, str | Path):
            key = str(robot)
            if key not in self._by_name:
                self._by_name[key] = load_robot(key)
            robot = self._by_name[key]
        if not isinstance(robot, Robot):
            raise TypeError(f"robot must be a ggik.Robot, a built-in name or a URDF path, got "
                            f"{type(robot).__name__}")  # fmt: skip
        return robot

    @torch.no_grad()
    def sample_configurations(
        self,
        robot: Robot,
        T_goal: torch.Tensor,
        num_samples: int,
        generator: torch.Generator | None = None,
        max_graphs_per_pass: int = 4096,
        batch_invariant: bool = False,
    ) -> torch.Tensor:
        """Raw samples, unsorted: partial graphs → CVAE samples → joint angles
        (:func:`ggik.models.inference.sample_joints`).

        Args:
            robot: a robot.
            T_goal: (B, 4, 4) validated base-frame goals on the model's device.
            max_graphs_per_pass: goals are cut into chunks of at most this many
                goals × samples graphs per model pass, to bound memory. With a ``generator``
                each chunk starts from the same generator state, so a goal's samples do not
                depend on which other goals it was solved with (up to rounding; bit for bit
                with ``batch_invariant``, see :meth:`ggik.models.CVAE.sample`).
            batch_invariant: see :meth:`solve`.
        Returns:
            q (B, num_samples, dof) in the model's dtype.
        """
        from ..graph import partial_graph
        from ..models.inference import sample_joints

        B = T_goal.shape[0]
        if B == 0:
            return torch.empty(0, num_samples, robot.dof, dtype=self.dtype, device=self.device)
        goals_per_pass = max(1, max_graphs_per_pass // num_samples)
        state = generator.get_state() if generator is not None else None
        qs = []
        for start in range(0, B, goals_per_pass):
            T_chunk = T_goal[start : start + goals_per_pass]
            if generator is not None:
                generator.set_state(state)
            partial = partial_graph(robot, T_chunk, validate=False)
            S = num_samples
            qs.append(sample_joints(self.cvae, robot, partial, T_chunk, S, generator, self.dtype,
                                    batch_invariant))  # fmt: skip
        return torch.cat(qs, 0)

    @torch.no_grad()
    def solve(
        self,
        robot: Robot | str,
        T_goal,
        num_samples: int = 32,
        k: int | None = None,
        refine: bool = False,
        generator: torch.Generator | None = None,
        max_refine_iters: int = 100,
        max_graphs_per_pass: int = 4096,
        distinct: float | None = None,
        seeding: str | Seeding = DEFAULT_SEEDING,
        stop_at_k: bool = True,
        batch_invariant: bool = False,
    ) -> IKSolution:
        """Algorithm 1: sample ``num_samples`` configurations per goal, keep the best ``k``.

        Args:
            robot: a :class:`ggik.Robot`, a built-in name or a URDF path (any serial revolute
                arm, also one the model was not trained on).
            T_goal: (4, 4) or (B, 4, 4) goal poses of the end effector in the robot's base
                frame (tensor, array or nested lists; B may be 0).
            num_samples: samples drawn per goal in one batched model pass.
            k: solutions kept per goal, the best first (all ``num_samples`` when None).
            refine: polish every sample with :func:`ggik.solve.refine` (Levenberg–Marquardt
                inside the joint limits) before sorting; the samples then start where
                ``seeding`` says.
            generator: a ``torch.Generator`` on the model's device for reproducible samples.
            max_refine_iters: iteration cap of the refinement.
            max_graphs_per_pass: memory bound, see :meth:`sample_configurations`.
            distinct: prefer different solutions (``None``: plain best-first order). A
                joint-space distance in radians (norm of the joint differences, each wrapped
                into [-pi, pi]): going best first, a successful solution at least this far
                from every one kept before it is kept; the kept ones come first, then the
                rest, so the best ``k`` holds as many different solutions as the samples
                have (refined samples often converge onto the same few).
            seeding: with ``refine``, where the ``num_samples`` samples start: a name in
                :data:`ggik.solve.seeding.SEEDINGS` or a :class:`~ggik.solve.seeding.Seeding`.
                ``"mixed"`` (default): a sixteenth from the model, the rest uniform within the
                limits, and up to two more rounds of uniform seeds for goals left unsolved
                (with ``k``: short of ``k`` different solutions); ``"learned"``: all from the
                model, no fallback; ``"uniform"``: the model unused.
            stop_at_k: with ``refine`` and ``k``, a goal stops refining once ``k`` of its
                samples have converged onto different solutions (at least ``distinct``
                apart, or just not the same one); its other samples come back unrefined
                after them. False: every sample runs to the end.
            batch_invariant: the model's samples of a goal are bit for bit what the goal gets
                alone, whatever it is solved with (the decoder then runs goal by goal, slower
                with few samples per goal). False (default): equal up to floating-point
                rounding (see :meth:`ggik.models.CVAE.sample`).
        Returns:
            :class:`IKSolution` with ``q`` (B, S, dof), errors and ``success`` (B, S), sorted
            best first, S = ``k`` or ``num_samples``, on the model's device; for one (4, 4)
            goal without the leading B (``q`` (S, dof), errors (S,)), for B = 0 empty.
            Success means within 1 cm and 1° for raw samples and within 1 mm and 0.1° with
            ``refine=True``.
            Tensors are float64 when ``T_goal`` is float64, float32 otherwise. Unreachable
            goals give best-effort solutions with ``success=False``.
        Raises:
            GoalError: a goal of the wrong shape, with NaN/inf, or not a rigid transform.
            ValueError: num_samples < 1, k outside 1..num_samples, max_refine_iters < 0,
                distinct <= 0, an unknown seeding, or stop_at_k or batch_invariant not a
                bool.
        """
        check_int("num_samples", num_samples)
        check_int("k", k, 1, num_samples, optional=True)
        check_int("max_refine_iters", max_refine_iters, 0)
        distinct = check_float(
            "distinct", distinct, 0, low_open=True, optional=True, unit="radians"
        )
        if generator is not None and torch.device(generator.device) != self.device:
            raise ValueError(
                f"generator is on {generator.device}, but the model runs on {self.device}: "
                f"use torch.Generator(device={str(self.device)!r})"
            )
        seeding = resolve_seeding(seeding)
        check_bool("stop_at_k", stop_at_k)
        check_bool("batch_invariant", batch_invariant)
        from ..models.inference import score_joints  # PyG: imported on first use

        T_goal, single = check_goals(T_goal)
        out_dtype = torch.float64 if T_goal.dtype == torch.float64 else torch.float32
        robot = self._robot(robot)
        T_model = T_goal.to(device=self.device, dtype=self.dtype)
        # Errors and refinement in float64: raw float32 FK would blur errors below ~1e-6 m.
        T64 = T_goal.to(device=self.device, dtype=torch.float64)
        if refine:
            q64 = refined_samples(
                self, robot, T_model, T64, num_samples, seeding, k=k, generator=generator,
                max_iters=max_refine_iters, max_graphs_per_pass=max_graphs_per_pass,
                distinct=distinct, stop_at_k=stop_at_k, batch_invariant=batch_invariant,
            )  # fmt: skip
        else:
            q = self.sample_configurations(robot, T_model, num_samples, generator,
                                           max_graphs_per_pass, batch_invariant)  # fmt: skip
            q64 = finite_starts(robot, q.to(torch.float64))
        T_ee, position_error, rotation_error = score_joints(robot, q64, T64)
        sol = sort_solutions(
            q64,
            T_ee,
            position_error,
            rotation_error,
            robot.within_limits(q64, tol=1e-6),
            REFINED_TOL if refine else RAW_TOL,
            refined=refine,
            k=k,
            out_dtype=out_dtype,
            distinct=distinct,
        )
        return sol._map(lambda x: x[0]) if single else sol
