"""A long solve stays flat: many generated goals of every kind through one IKSolver.

    python benchmarks/solve_soak.py [--goals 10000] [--ckpt PATH] [--samples 16]
        [--robots panda ur10 kuka] [--seed 0] [--threads 1]

Goals come in batches of 1 to 64 (sometimes one unbatched (4, 4) goal, sometimes an empty
batch), each batch of one kind, and go through ``IKSolver.solve`` alternately with and without
``refine``, all in this one process. Kinds: reachable goals FK(q) (float64, float32, numpy,
nested lists, non-contiguous views), unreachable ones (10 m and 1e6 m away), and invalid ones
(NaN, inf, a scaled rotation, a wrong bottom row, 3 x 4 matrices, a batch with one NaN goal).

Checks: no exception but GoalError, GoalError for every invalid batch and for no other; the
shapes asked for; finite errors that are those of FK(q); success only within the tolerance;
no success for an unreachable goal; and the peak RSS at the end within 10 % of the peak after
the first 1,000 goals. Prints a table and exits with status 1 if a check fails.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import time
from collections import Counter

os.environ.setdefault("MALLOC_MMAP_THRESHOLD_", "1073741824")
os.environ.setdefault("MALLOC_TRIM_THRESHOLD_", "1073741824")

import numpy as np  # noqa: E402
import torch  # noqa: E402

VALID = ("reachable", "float32", "numpy", "lists", "non_contiguous", "far_10m", "far_1e6m")
INVALID = ("nan", "inf", "scaled_rotation", "bottom_row", "shape_3x4", "one_nan_in_batch")


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def rss_mib() -> float:
    """The resident set size now (Linux; NaN elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError):
        return float("nan")


def make_goals(robot, kind: str, n: int, single: bool, g: torch.Generator):
    """(goals in the form the kind asks for, T (n, 4, 4) float64 for checking or None)."""
    T = robot.fk(robot.sample(n, g).double())
    if kind.startswith("far"):
        dist = 10.0 if kind == "far_10m" else 1e6
        direction = torch.randn(n, 3, generator=g, dtype=torch.float64)
        T[:, :3, 3] = dist * direction / direction.norm(dim=-1, keepdim=True)
    elif kind == "nan":
        T[:, 0, 3] = float("nan")
    elif kind == "inf":
        T[:, 1, 1] = float("inf")
    elif kind == "scaled_rotation":
        T[:, :3, :3] *= 1.5
    elif kind == "bottom_row":
        T[:, 3, 0] = 0.5
    elif kind == "one_nan_in_batch":
        T[-1, 2, 3] = float("nan")
    check = T if kind in VALID else None
    goals = T[0] if single else T
    if kind == "float32":
        goals = goals.float()
    elif kind == "numpy":
        goals = goals.numpy()
    elif kind == "lists":
        goals = goals.tolist()
    elif kind == "non_contiguous":
        goals = goals.transpose(-1, -2).contiguous().transpose(-1, -2)
        assert not goals.is_contiguous()
    elif kind == "shape_3x4":
        goals = goals[..., :3, :]
    return goals, check


def check_solution(robot, sol, T, single: bool, n: int, S: int, far: bool) -> list[str]:
    from ggik.metrics import M_TO_MM, RAD_TO_DEG, pose_errors

    problems = []
    want = (S, robot.dof) if single else (n, S, robot.dof)
    if tuple(sol.q.shape) != want:
        problems.append(f"q shape {tuple(sol.q.shape)} != {want}")
        return problems
    if n == 0:
        return problems
    sol = sol.as_batched()
    T = T[:1] if single else T
    pos, rot = pose_errors(robot.fk(sol.q.double()), T[:, None])
    if not (torch.isfinite(sol.position_error).all() and torch.isfinite(sol.rotation_error).all()):
        problems.append("non-finite errors")
    torch.testing.assert_close(sol.position_error.double(), pos, rtol=1e-4, atol=1e-6)
    tol_mm, tol_deg = sol.tolerance
    ok = (pos * M_TO_MM <= tol_mm * 1.001) & (rot * RAD_TO_DEG <= tol_deg * 1.001)
    if bool((sol.success & ~ok).any()):
        problems.append("a success outside the tolerance")
    if far and bool(sol.success.any()):
        problems.append("a success for an unreachable goal")
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=10_000)
    parser.add_argument("--ckpt", default=None, help="a GGIK checkpoint (default: shipped)")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--robots", nargs="+", default=["panda", "ur10", "kuka"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    import ggik
    from ggik.solve import GoalError, IKSolver

    solver = IKSolver.from_checkpoint(args.ckpt) if args.ckpt else IKSolver.pretrained()
    robots = [ggik.load_robot(name) for name in args.robots]
    rng = np.random.default_rng(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    kinds = VALID + INVALID
    print(
        f"ggik={ggik.__version__} torch={torch.__version__} threads={torch.get_num_threads()} "
        f"({platform.processor() or platform.machine()}, {os.cpu_count()} cores) "
        f"seed={args.seed} model={'shipped' if not args.ckpt else args.ckpt} "
        f"samples={args.samples} goals={args.goals}",
        flush=True,
    )
    done, batches, failures = 0, 0, []
    counts, kind_batches, goal_errors, rss_1000 = Counter(), Counter(), Counter(), None
    t0 = time.perf_counter()
    while done < args.goals:
        robot = robots[batches % len(robots)]
        kind = kinds[int(rng.integers(len(kinds)))]
        draw = rng.random()
        single = 0.05 <= draw < 0.2
        n = 0 if draw < 0.05 else (1 if single else int(rng.integers(1, 65)))
        n = min(n, args.goals - done)
        if n == 0:  # an empty batch, as a tensor or an array
            kind, T = "empty", None
            goals = (
                torch.empty(0, 4, 4, dtype=torch.float64) if batches % 2 else np.zeros((0, 4, 4))
            )
        else:
            if kind == "one_nan_in_batch" and n < 2:
                kind = "nan"
            goals, T = make_goals(robot, kind, n, single, g)
        refine = batches % 2 == 1
        label = f"batch {batches} ({robot.name}, {kind}, n={n}, single={single}, refine={refine})"
        try:
            sol = solver.solve(robot, goals, num_samples=args.samples, refine=refine)
        except GoalError:
            goal_errors[kind] += 1
            if kind in VALID or kind == "empty":
                failures.append(f"{label}: GoalError for a valid goal")
        except Exception as exc:  # noqa: BLE001 (the check is that nothing else is raised)
            failures.append(f"{label}: {type(exc).__name__}: {exc}")
        else:
            if kind in INVALID:
                failures.append(f"{label}: no GoalError")
            else:
                far = kind.startswith("far")
                for problem in check_solution(robot, sol, T, single, n, args.samples, far):
                    failures.append(f"{label}: {problem}")
        counts[kind] += n
        kind_batches[kind] += 1
        done += n
        batches += 1
        if rss_1000 is None and done >= 1000:
            rss_1000, now_1000 = peak_rss_mib(), rss_mib()
    elapsed = time.perf_counter() - t0
    rss_end, now_end = peak_rss_mib(), rss_mib()
    if rss_1000 is None:
        rss_1000, now_1000 = rss_end, now_end
    print(f"{'kind':18s} {'goals':>7s} {'batches':>8s} {'GoalError':>10s}")
    for kind in (*kinds, "empty"):
        print(f"{kind:18s} {counts[kind]:7d} {kind_batches[kind]:8d} {goal_errors[kind]:10d}")
    ratio = rss_end / rss_1000
    print(
        f"{done} goals in {batches} batches, {elapsed:.1f} s ({1e3 * elapsed / done:.2f} ms/goal); "
        f"peak RSS after 1,000 goals {rss_1000:.1f} MiB, at the end {rss_end:.1f} MiB "
        f"({100 * (ratio - 1):+.1f} %); RSS now {now_1000:.1f} and {now_end:.1f} MiB"
    )
    if ratio > 1.10:
        failures.append(f"peak RSS grew by {100 * (ratio - 1):.1f} % (limit 10 %)")
    for failure in failures[:20]:
        print("FAIL", failure)
    print("ok" if not failures else f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
