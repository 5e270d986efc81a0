"""What ``torch.compile`` buys the per-goal hot paths on this CPU: a refinement step and the
dense decoder's layers, eager against compiled.

    python benchmarks/compiled.py [--arms panda ur10] [--steps 8] [--rounds 10]
                                  [--threads 1] [--clock cpu] [--seed 0] [--no-sampling]

* ``refinement step``: one goal's 32 uniform seeds, ``--steps`` Levenberg–Marquardt steps of
  ``ggik.solve.refine._lm_step`` (the step ``refine`` runs, without the bookkeeping of rows
  that stop), eager and under ``torch.compile(dynamic=True)`` (the rows still iterating
  shrink as they stop, so the row count is symbolic); ms per step.
* ``sampling``: ``CVAE.sample`` of the shipped model on the Panda, one goal x 2 samples (the
  default seeding's learned seeds of one goal) and 100 goals x 32, eager and with
  ``ggik.nn.complete._layer`` (one EGNN layer on a chunk) compiled; ms per call.

Each row gives the compile time (the first compiled call, inductor's on-disk cache as the
machine has it: cold on a fresh machine) and the largest difference from the eager result.
Eager and compiled alternate, ``--rounds`` times, medians.
"""

from __future__ import annotations

import argparse
import importlib
import platform
import statistics
import time

import torch
import torch._dynamo

import ggik
import ggik.nn.complete as complete
from ggik.evaluate.report import markdown_table
from ggik.graph import partial_graph
from ggik.models.inference import sample_points
from ggik.solve import IKSolver

# the module, not the function ggik.solve re-exports under the same name
refine_module = importlib.import_module("ggik.solve.refine")


def _steps(step, state, goal, consts, steps):
    q, e, cost, lam, frames, stall = state
    for _ in range(steps):
        q, e, cost, lam, frames, stall = step(q, e, cost, lam, frames, goal, stall, consts)
    return q


def _timed(fn, clock):
    start = clock()
    fn()
    return clock() - start


def refinement_rows(name, args, clock) -> list[list[str]]:
    robot = ggik.load_robot(name).double()
    gen = torch.Generator().manual_seed(args.seed)
    q = robot.sample(32, gen)
    T = robot.canonical_from_base(robot.fk(robot.sample(1, gen)))
    goal = T[:, :3].expand(32, 3, 4).contiguous()
    lower, upper = robot.lower, robot.upper
    consts = refine_module._step_constants(lower, upper, robot.dof,
                                           refine_module._wrapping(lower, upper))  # fmt: skip
    pose, frames = robot.pose_and_frames(q)
    e = refine_module._residual(pose, goal, 1.0)
    state = (q, e, (e * e).sum(-1), torch.full((32,), 1e-2, dtype=q.dtype),
             frames, torch.zeros(32, dtype=torch.long))  # fmt: skip

    def eager(q, e, cost, lam, frames, goal, stall, consts):
        return refine_module._lm_step(robot, q, e, cost, lam, frames, goal, stall, consts, 1.0)

    compiled = torch.compile(eager, dynamic=True)
    reference = _steps(eager, state, goal, consts, args.steps)
    start = time.perf_counter()
    out = _steps(compiled, state, goal, consts, args.steps)
    _steps(compiled, tuple(x[:17] for x in state), goal[:17], consts, args.steps)  # fewer rows
    compile_s = time.perf_counter() - start
    diff = float((out - reference).abs().max())
    times = {"eager": [], "compiled": []}
    for _ in range(args.rounds):
        for tag, fn in (("eager", eager), ("compiled", compiled)):
            times[tag].append(_timed(lambda fn=fn: _steps(fn, state, goal, consts, args.steps),
                                     clock) / args.steps)  # fmt: skip
    e_ms, c_ms = (1000 * statistics.median(times[t]) for t in ("eager", "compiled"))
    return [[name, "refinement step (32 rows)", f"{e_ms:.3f}", f"{c_ms:.3f}",
             f"{e_ms / c_ms:.2f}", f"{compile_s:.1f}", f"{diff:.1e}"]]  # fmt: skip


def sampling_rows(args, clock) -> list[list[str]]:
    cvae = IKSolver.pretrained().cvae
    robot = ggik.load_robot("panda")
    plain = complete._layer
    compiled = torch.compile(plain, dynamic=False)
    rows = []
    for goals, samples in ((1, 2), (100, 32)):
        T = robot.fk(robot.sample(goals, torch.Generator().manual_seed(args.seed + 1)))
        partial = partial_graph(robot, T, validate=False)

        def draw(partial=partial, samples=samples):
            return sample_points(cvae, partial, samples, torch.Generator().manual_seed(args.seed))

        reference = draw()
        complete._layer = compiled
        try:
            start = time.perf_counter()
            out = draw()
            compile_s = time.perf_counter() - start
            rounds = args.rounds if goals == 1 else max(2, args.rounds // 4)
            times = {"eager": [], "compiled": []}
            for _ in range(rounds):
                for tag, layer in (("eager", plain), ("compiled", compiled)):
                    complete._layer = layer
                    times[tag].append(_timed(draw, clock))
        finally:
            complete._layer = plain
        e_ms, c_ms = (1000 * statistics.median(times[t]) for t in ("eager", "compiled"))
        rows.append(["panda", f"sampling, {goals} x {samples}", f"{e_ms:.2f}", f"{c_ms:.2f}",
                     f"{e_ms / c_ms:.2f}", f"{compile_s:.1f}",
                     f"{float((out - reference).abs().max()):.1e}"])  # fmt: skip
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--arms", nargs="+", default=["panda", "ur10"])
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--clock", choices=["wall", "cpu"], default="cpu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-sampling", action="store_true", help="the refinement step only")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    # one compiled function meets several layers and chunk shapes: room for all of them
    torch._dynamo.config.cache_size_limit = 64
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    print("benchmarks/compiled.py: eager against torch.compile")
    print(f"  CPU {platform.processor() or platform.machine()}, threads {args.threads}, clock "
          f"{args.clock}, torch {torch.__version__}, seed {args.seed}, medians of "
          f"{args.rounds} alternations")  # fmt: skip
    table = []
    for name in args.arms:
        table += refinement_rows(name, args, clock)
        print(f"  {name} refinement done", flush=True)
    if not args.no_sampling:
        table += sampling_rows(args, clock)
    print()
    print(markdown_table(["arm", "what", "eager ms", "compiled ms", "× eager", "compile s",
                          "max |diff|"], table))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
