"""Speed of the EGNN CVAE at the default and the paper size, beside the original implementation.

    python benchmarks/model.py [--sizes default paper] [--steps 5] [--threads N] [--seed 0]

Per size, on Panda (7 joints, N = 18 nodes, E = 306 edges per graph):

* training step: forward + loss + backward + AdamW on a batch of 128 problems (graphs built
  once, outside the timing);
* sampling 32 solutions for 1 goal and for 100 goals: ``CVAE.sample`` alone, and end to end
  (partial graphs from the goals, sampling, joint recovery, FK and pose errors: what the
  original's figures include);
* achieved GFLOP/s: matmul FLOPs counted by ``torch.utils.flop_counter.FlopCounterMode`` (the
  elementwise work is not counted, so this is a lower bound) over the median wall time, next to
  the machine's fp32 matmul rate measured here with a 2048 x 2048 ``torch.mm``.

Times are medians of repeated runs in this process. The original implementation's figures are
DESIGN.md section 12's (same kind of 2-core CPU, 2 threads, the same malloc settings). On a
shared CPU compare the rows of one run.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import time

# keep large buffers mapped between steps (see ggik._numerics.tune_malloc); before torch loads
os.environ.setdefault("MALLOC_MMAP_THRESHOLD_", "1073741824")
os.environ.setdefault("MALLOC_TRIM_THRESHOLD_", "1073741824")

import torch  # noqa: E402
import torch_geometric  # noqa: E402
from torch.utils.flop_counter import FlopCounterMode  # noqa: E402

import ggik  # noqa: E402
from ggik.graph import joints_from_points, partial_graph, problem_graphs  # noqa: E402
from ggik.metrics import pose_errors  # noqa: E402
from ggik.models import CVAE, PAPER_CONFIG  # noqa: E402

SIZES = {"default": {}, "paper": PAPER_CONFIG}
# DESIGN.md section 12: the original GGIK code, paper size, Panda, 2-core CPU, 2 threads
ORIGINAL = {"train_s": 3.25, "one_goal_s": 0.057, "hundred_goals_s": 9.0}


def median_time(fn, repeats: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def count_flops(fn) -> int:
    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops()


def matmul_peak(n: int = 2048, repeats: int = 10) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    return 2 * n**3 / median_time(lambda: torch.mm(a, b), repeats, warmup=3) / 1e9


def bench(size: str, robot, steps: int, seed: int) -> dict:
    torch.manual_seed(seed)
    model = CVAE(arch="egnn", **SIZES[size])
    gen = torch.Generator().manual_seed(seed)
    full, partial = problem_graphs(robot, robot.sample(128, generator=gen))
    optim = torch.optim.AdamW(model.parameters(), lr=3e-4)

    def forward_backward():
        out = model.loss(full, partial, generator=gen)
        optim.zero_grad(set_to_none=True)
        out["loss"].backward()

    def train_step():
        forward_backward()
        optim.step()

    model.train()
    train_s = median_time(train_step, steps, warmup=2)
    train_flops = count_flops(forward_backward)

    model.eval()
    goals = robot.fk(robot.sample(100, generator=gen))
    one, hundred = partial_graph(robot, goals[:1]), partial_graph(robot, goals)

    def end_to_end(T_goal):
        p = partial_graph(robot, T_goal)
        pos = model.sample(p, 32, generator=gen)  # (32, B N, 3)
        B = T_goal.size(0)
        pos = pos.view(32, B, -1, 3).transpose(0, 1)  # (B, 32, N, 3)
        q = joints_from_points(robot, pos, T_goal[:, None], validate=False)
        return pose_errors(robot.fk(q), T_goal[:, None])

    with torch.inference_mode():
        one_s = median_time(lambda: model.sample(one, 32, generator=gen), 4 * steps, warmup=3)
        one_e2e_s = median_time(lambda: end_to_end(goals[:1]), 4 * steps, warmup=2)
        hundred_s = median_time(lambda: model.sample(hundred, 32, generator=gen), steps)
        hundred_e2e_s = median_time(lambda: end_to_end(goals), steps)
        one_flops = count_flops(lambda: model.sample(one, 32, generator=gen))
        hundred_flops = count_flops(lambda: model.sample(hundred, 32, generator=gen))
    return {
        "params": sum(p.numel() for p in model.parameters()),
        "train_s": train_s,
        "train_gflops": train_flops / 1e9,
        "one_s": one_s,
        "one_e2e_s": one_e2e_s,
        "one_gflops": one_flops / 1e9,
        "hundred_s": hundred_s,
        "hundred_e2e_s": hundred_e2e_s,
        "hundred_gflops": hundred_flops / 1e9,
        "maxrss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES))
    parser.add_argument("--steps", type=int, default=5, help="timed training steps per size")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    robot = ggik.load_robot("panda")
    peak = matmul_peak()
    print(
        f"# ggik benchmarks/model.py | {platform.processor() or platform.machine()} | "
        f"device cpu | torch {torch.__version__} | torch_geometric {torch_geometric.__version__} "
        f"| threads {torch.get_num_threads()} | seed {args.seed} | steps {args.steps}"
    )
    print(f"# measured fp32 matmul peak (2048^3 torch.mm): {peak:.1f} GFLOP/s")
    print("# EGNN CVAE, Panda; train: batch 128; sample: 32 samples; e2e adds graphs, joints, FK")
    cols = (
        f"{'size':<8} {'params':>9} {'train ms':>9} {'graphs/s':>9} {'GFLOP/s':>8} {'/peak':>6}"
        f" {'1x32 ms':>8} {'e2e ms':>7} {'100x32 ms':>10} {'e2e ms':>7} {'GFLOP/s':>8}"
        f" {'maxrss GiB':>10}"
    )
    print(cols)
    results = {}
    for size in args.sizes:
        r = results[size] = bench(size, robot, args.steps, args.seed)
        train_rate = r["train_gflops"] / r["train_s"]
        infer_rate = r["hundred_gflops"] / r["hundred_s"]
        print(
            f"{size:<8} {r['params']:>9,} {1e3 * r['train_s']:>9.1f} {128 / r['train_s']:>9.0f}"
            f" {train_rate:>8.1f} {train_rate / peak:>6.2f} {1e3 * r['one_s']:>8.1f}"
            f" {1e3 * r['one_e2e_s']:>7.1f} {1e3 * r['hundred_s']:>10.0f}"
            f" {1e3 * r['hundred_e2e_s']:>7.0f} {infer_rate:>8.1f} {r['maxrss_gib']:>10.2f}"
        )
    print(
        "# FLOPs (matmul only): "
        + ", ".join(
            f"{s}: train step {r['train_gflops']:.1f} GFLOP, 1x32 {r['one_gflops']:.2f} GFLOP, "
            f"100x32 {r['hundred_gflops']:.1f} GFLOP"
            for s, r in results.items()
        )
    )
    if "paper" in results:
        r = results["paper"]
        print("# paper size vs the original implementation (DESIGN.md section 12, Panda):")
        for label, ours, theirs in (
            ("training step, batch 128", r["train_s"], ORIGINAL["train_s"]),
            ("32 samples, 1 goal, end to end", r["one_e2e_s"], ORIGINAL["one_goal_s"]),
            ("32 samples x 100 goals, end to end", r["hundred_e2e_s"], ORIGINAL["hundred_goals_s"]),
        ):
            print(
                f"#   {label:<36} ours {ours * 1e3:9.1f} ms  original {theirs * 1e3:8.0f} ms"
                f"  -> {theirs / ours:5.1f}x faster"
            )
    if "default" in results:
        ok = results["default"]["one_s"] < 0.050
        print(
            f"# target 32 samples for 1 goal < 50 ms at default size: {'met' if ok else 'MISSED'}"
        )


if __name__ == "__main__":
    main()
