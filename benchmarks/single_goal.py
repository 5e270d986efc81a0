"""Where one goal's time goes: the refined solver and its baseline, one goal per call.

    python benchmarks/single_goal.py [--arms panda ur10] [--goals 100] [--k 1 5]
                                     [--threads 1] [--clock cpu] [--seed 0] [--ckpt PATH]

For every arm and ``k``, ``IKSolver.solve(robot, T, 32, k=k, refine=True)`` (the default
seeding) and ``random_restart_ik(robot, T, 32, k=k)`` solve ``--goals`` goals (FK of uniform
configurations), one per call, alternating, after a warm-up. Each call is split into stages by
timing the functions it goes through: the learned seeds (``IKSolver.sample_configurations``:
partial graph, model, joint recovery), the first refinement (``refine`` on all 32 seeds), the
fallback rounds (``refine`` again, on fresh uniform seeds for a goal short of ``k`` different
solutions) and the rest (checks, scoring, sorting). A cell is the median over the goals (the
stage medians need not add up to the total's). Then, on 10 of the goals, untimed, the torch
calls a call makes (``torch.overrides.TorchFunctionMode``: every function and method of the
torch API entered from Python) and the refinement's steps, to tell per-call overhead from
arithmetic.
"""

from __future__ import annotations

import argparse
import importlib
import platform
import statistics
import time

import torch
from torch.overrides import TorchFunctionMode

import ggik
import ggik.solve.seeding as seeding_module
from ggik.evaluate.report import markdown_table
from ggik.solve import IKSolver, random_restart_ik

S = 32
STAGES = ("learned seeds", "refinement", "fallback")
# the module, not the function ggik.solve re-exports under the same name
refine_module = importlib.import_module("ggik.solve.refine")


class _Calls(TorchFunctionMode):
    """Counts torch calls entered from Python."""

    def __init__(self):
        super().__init__()
        self.count = 0

    def __torch_function__(self, func, types, args=(), kwargs=None):
        self.count += 1
        return func(*args, **(kwargs or {}))


class Stages:
    """A context in which the solver's sampling and the refinement are timed, so that a call's
    time is split (the wrapped functions are restored on exit)."""

    def __init__(self, solver, clock):
        self.solver, self.clock = solver, clock
        self.times, self.steps, self.refines = dict.fromkeys(STAGES, 0.0), [], 0

    def __enter__(self):
        sample = self.solver.sample_configurations
        inner = refine_module.refine
        self._saved = (seeding_module._refine, refine_module.refine)

        def timed_sample(*args, **kwargs):
            start = self.clock()
            try:
                return sample(*args, **kwargs)
            finally:
                self.times["learned seeds"] += self.clock() - start

        def timed_refine(*args, **kwargs):
            stage = "refinement" if self.refines == 0 else "fallback"
            self.refines += 1
            start = self.clock()
            try:
                out = inner(*args, **kwargs)
            finally:
                self.times[stage] += self.clock() - start
            if stage == "refinement":
                self.steps.append(int(out.iterations.max()))
            return out

        self.solver.sample_configurations = timed_sample
        seeding_module._refine = timed_refine
        refine_module.refine = timed_refine  # random_restart_ik looks it up here
        return self

    def __exit__(self, *exc):
        del self.solver.sample_configurations  # the class's method again
        seeding_module._refine, refine_module.refine = self._saved
        return False

    def reset(self):
        self.times, self.steps, self.refines = dict.fromkeys(STAGES, 0.0), [], 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ckpt", default=None, help="a GGIK checkpoint (default: the shipped one)")
    parser.add_argument("--arms", nargs="+", default=["panda", "ur10"])
    parser.add_argument("--goals", type=int, default=100)
    parser.add_argument("--k", type=int, nargs="+", default=[1, 5])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--clock", choices=["wall", "cpu"], default="cpu")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    torch.set_num_threads(args.threads)
    solver = IKSolver.from_checkpoint(args.ckpt) if args.ckpt else IKSolver.pretrained()
    with Stages(solver, clock) as stages:
        table = _measure(args, solver, stages, clock)
    print()
    print(markdown_table(["arm", "method", "k", "ms", "learned seeds ms", "refinement ms",
                          "fallback ms (goals with one)", "rest ms", "LM steps",
                          "torch calls", "solved"], table))  # fmt: skip
    return 0


def _measure(args, solver, stages, clock) -> list[list[str]]:
    print("benchmarks/single_goal.py: one goal per call, S = 32, refined")
    print(f"  CPU {platform.processor() or platform.machine()}, threads {args.threads}, clock "
          f"{args.clock}, torch {torch.__version__}, seed {args.seed}; {args.goals} goals per "
          "arm, medians")  # fmt: skip
    table = []
    for name in args.arms:
        robot = ggik.load_robot(name)
        T = robot.fk(robot.sample(args.goals, torch.Generator().manual_seed(args.seed + 1)))
        T64 = T.double()
        for k in args.k:
            methods = {
                "ggik refined": lambda t, k=k, robot=robot: solver.solve(
                    robot, t, S, k=k, refine=True,
                    generator=torch.Generator().manual_seed(args.seed)),
                "random_restart_ik": lambda t, k=k, robot=robot: random_restart_ik(
                    robot, t, S, k=k, generator=torch.Generator().manual_seed(args.seed)),
            }  # fmt: skip
            goals = {"ggik refined": T, "random_restart_ik": T64}
            for m, fn in methods.items():  # warm-up
                fn(goals[m][0])
            rows = {m: {"total": [], "rest": [], "solved": 0, "fallback goals": 0, "steps": []} | {
                s: [] for s in STAGES} for m in methods}  # fmt: skip
            for g in range(args.goals):
                for m, fn in methods.items():
                    stages.reset()
                    start = clock()
                    sol = fn(goals[m][g])
                    total = clock() - start
                    row = rows[m]
                    row["total"].append(total)
                    row["solved"] += bool(sol.any_success)
                    row["fallback goals"] += stages.refines > 1
                    row["steps"] += stages.steps
                    for s in STAGES:
                        row[s].append(stages.times[s])
                    row["rest"].append(total - sum(stages.times.values()))
            for m, fn in methods.items():
                calls = []
                for g in range(min(10, args.goals)):
                    with _Calls() as counter:
                        fn(goals[m][g])
                    calls.append(counter.count)
                r = rows[m]

                def ms(key, r=r):
                    return f"{1000 * statistics.median(r[key]):.1f}"

                table.append([name, m, str(k), ms("total"), ms("learned seeds"), ms("refinement"),
                              f"{ms('fallback')} ({100 * r['fallback goals'] / args.goals:.0f} %)",
                              ms("rest"), f"{statistics.median(r['steps']):.0f}",
                              f"{statistics.median(calls):,.0f}",
                              f"{100 * r['solved'] / args.goals:.0f} %"])  # fmt: skip
            print(f"  {name} k={k} done", flush=True)
    return table


if __name__ == "__main__":
    raise SystemExit(main())
