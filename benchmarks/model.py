"""Speed of the EGNN CVAE at the default and the paper size, beside the original implementation.

    python benchmarks/model.py [--sizes train default paper w128 w64] [--steps 5] [--threads N]
        [--seed 0]

Sizes: "train" is the step of the default training run: ``CVAE()`` on the robot and batch
size of ``GGIKDataModule()`` (conf/data/default.yaml), with its pose term. "default" is
``CVAE()``, the CPU training model (3 layers of width 32, free bits,
pinned anchors and the pose term; its training step here includes the pose term), "paper"
``CVAE(**PAPER_CONFIG)`` (5 x 128, the paper's objective); "w128" and "w64" are 3 layers of
width 128 and 64 with the paper's objective, w128 being the size the speed targets below are
about (benchmarks/train_throughput.py times the exact training step of the configs). Per size,
on Panda (7 joints, N = 18 nodes, E = 306 edges per graph; "train" on its own robot):

* training step: forward + loss + backward + AdamW (fused, as the training configs use it) on a
  batch of 128 problems ("train": the training batch; graphs built once, outside the timing);
* sampling 32 solutions for 1 goal and for 100 goals: ``CVAE.sample`` alone, and end to end
  (partial graphs from the goals, sampling, joint recovery, FK and pose errors: what the
  original's figures include);
* achieved GFLOP/s: matmul FLOPs counted by ``torch.utils.flop_counter.FlopCounterMode`` (the
  elementwise work is not counted, so this is a lower bound) over the median wall time, next to
  the machine's fp32 matmul rate ("peak") of a 2048 x 2048 ``torch.mm``, measured in
  alternation with the training steps; "train rate / peak" is the median of the per-round
  ratios (so a drift of the shared CPU's load between rounds cancels);
* "cpu ms": the process CPU time of a training step; on an idle machine it is about
  threads x wall time, and much less when other processes share the cores.

Times are medians of repeated runs in this process. The original implementation's figures are
those of docs/design.md, "Reference figures" (same kind of 2-core CPU, 2 threads, the same
malloc settings), for the paper size ("orig. paper" column). On a shared CPU compare the rows
of one run.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import time

import torch
import torch_geometric
from torch.utils.flop_counter import FlopCounterMode

import ggik
from ggik._numerics import tune_malloc
from ggik.graph import partial_graph, problem_graphs
from ggik.models import CVAE, PAPER_CONFIG
from ggik.models.inference import sample_joints, score_joints

# the paper's objective at other widths: no free bits, a decoder that moves every node, no pose
PLAIN = {"free_bits": 0.0, "fix_anchors": False, "pose_weight": 0.0}
SIZES = {
    "default": {},
    "train": {},
    "paper": PAPER_CONFIG,
    "w128": {"hidden_channels": 128, **PLAIN},
    "w64": {"hidden_channels": 64, **PLAIN},
}
# docs/design.md, reference figures: the original GGIK code, paper size, Panda, 2-core CPU
ORIGINAL = {"train_s": 3.25, "one_goal_s": 0.057, "hundred_goals_s": 9.0}


def median_time(fn, repeats: int, warmup: int = 1, cpu: bool = False):
    """Median wall time of fn (and, with ``cpu``, the median process CPU time: on an idle
    machine about threads x wall; far below that when other processes hold the cores)."""
    for _ in range(warmup):
        fn()
    walls, cpus = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    if cpu:
        return statistics.median(walls), statistics.median(cpus)
    return statistics.median(walls)


def count_flops(fn) -> int:
    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops()


def matmul_peak(n: int = 2048, repeats: int = 10) -> float:
    a, b = torch.randn(n, n), torch.randn(n, n)
    return 2 * n**3 / median_time(lambda: torch.mm(a, b), repeats, warmup=3) / 1e9


def train_data() -> tuple[str, int]:
    """(robot, batch size) of the default training run: ``GGIKDataModule()``'s defaults, which
    conf/data/default.yaml states (the first robot when there are several)."""
    from ggik._options import signature_defaults
    from ggik.data import GGIKDataModule

    data = signature_defaults(GGIKDataModule)
    robot = data["robots"][0] if isinstance(data["robots"], list | tuple) else data["robots"]
    return robot, int(data["batch_size"])


def bench(size: str, robot, steps: int, seed: int, batch: int = 128) -> dict:
    torch.manual_seed(seed)
    model = CVAE(arch="egnn", **SIZES[size])
    gen = torch.Generator().manual_seed(seed)
    full, partial = problem_graphs(robot, robot.sample(batch, generator=gen))
    optim = torch.optim.AdamW(model.parameters(), lr=3e-4, fused=True)  # as conf/optim trains

    def forward_backward():
        out = model.loss(full, partial, generator=gen, robots=robot)  # robots: the pose term
        optim.zero_grad(set_to_none=True)
        out["loss"].backward()

    def train_step():
        forward_backward()
        optim.step()

    model.train()
    train_flops = count_flops(forward_backward)
    # The load of a shared CPU drifts within seconds, so the matmul peak is measured in
    # alternation with the training steps, and the rate is the median of per-round ratios.
    for _ in range(2):
        train_step()
    peaks, walls, cpus = [], [], []
    for _ in range(steps):
        peaks.append(matmul_peak(repeats=3))
        c0, t0 = time.process_time(), time.perf_counter()
        train_step()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    peak = statistics.median(peaks)
    train_s, train_cpu_s = statistics.median(walls), statistics.median(cpus)
    train_ratio = statistics.median(
        train_flops / 1e9 / w / p for w, p in zip(walls, peaks, strict=True)
    )

    model.eval()
    goals = robot.fk(robot.sample(100, generator=gen))
    one, hundred = partial_graph(robot, goals[:1]), partial_graph(robot, goals)

    def end_to_end(T_goal):  # what IKSolver.solve runs before sorting
        q = sample_joints(model, robot, partial_graph(robot, T_goal), T_goal, 32, gen)
        return score_joints(robot, q, T_goal)

    with torch.inference_mode():
        one_s, one_cpu_s = median_time(
            lambda: model.sample(one, 32, generator=gen), 4 * steps, warmup=3, cpu=True
        )
        one_e2e_s = median_time(lambda: end_to_end(goals[:1]), 4 * steps, warmup=2)
        reps = max(1, steps // 2)
        hundred_s, hundred_cpu_s = median_time(
            lambda: model.sample(hundred, 32, generator=gen), reps, cpu=True
        )
        hundred_e2e_s = median_time(lambda: end_to_end(goals), reps)
        one_flops = count_flops(lambda: model.sample(one, 32, generator=gen))
        hundred_flops = count_flops(lambda: model.sample(hundred, 32, generator=gen))
    return {
        "params": sum(p.numel() for p in model.parameters()),
        "batch": batch,
        "peak": peak,
        "train_ratio": train_ratio,
        "train_s": train_s,
        "train_cpu_s": train_cpu_s,
        "train_gflops": train_flops / 1e9,
        "one_s": one_s,
        "one_cpu_s": one_cpu_s,
        "one_e2e_s": one_e2e_s,
        "one_gflops": one_flops / 1e9,
        "hundred_s": hundred_s,
        "hundred_cpu_s": hundred_cpu_s,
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
    # glibc reads MALLOC_*_ at start-up only, so the settings come from the environment or
    # from mallopt here; the original implementation's figures were taken with them.
    env = bool(os.environ.get("MALLOC_MMAP_THRESHOLD_") or os.environ.get("MALLOC_TRIM_THRESHOLD_"))
    malloc = "environment" if env else ("mallopt" if tune_malloc() else "glibc defaults")

    robot = ggik.load_robot("panda")
    print(
        f"# ggik benchmarks/model.py | {platform.processor() or platform.machine()} | "
        f"device cpu | torch {torch.__version__} | torch_geometric {torch_geometric.__version__} "
        f"| threads {torch.get_num_threads()} | seed {args.seed} | steps {args.steps}"
    )
    print(
        f"# load average before the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs | "
        f"malloc thresholds: {malloc}"
    )
    print("# EGNN CVAE on Panda. train: batch 128; sample: 32 samples; e2e adds graph building,")
    print("# joint recovery, FK and pose errors; cpu = process CPU time (~threads x wall if idle)")
    results = {}
    for size in args.sizes:
        if size == "train":  # the exact model, robot and batch of the default training run
            name, batch = train_data()
            results[size] = bench(size, ggik.load_robot(name), args.steps, args.seed, batch)
            results[size]["data"] = f"{name}, batch {batch}"
        else:
            results[size] = bench(size, robot, args.steps, args.seed)

    def rate(r, flops, secs):
        return r[flops] / r[secs]

    rows = [
        ("parameters", lambda r: f"{r['params']:,}", None),
        ("train step, wall ms", lambda r: f"{1e3 * r['train_s']:.0f}", ORIGINAL["train_s"] * 1e3),
        ("train step, cpu ms", lambda r: f"{1e3 * r['train_cpu_s']:.0f}", None),
        ("graphs/s", lambda r: f"{r['batch'] / r['train_s']:.0f}", 128 / ORIGINAL["train_s"]),
        ("train GFLOP (matmul)", lambda r: f"{r['train_gflops']:.1f}", None),
        ("train GFLOP/s", lambda r: f"{rate(r, 'train_gflops', 'train_s'):.1f}", None),
        ("fp32 matmul peak GFLOP/s", lambda r: f"{r['peak']:.1f}", None),
        (
            "train rate / peak",
            lambda r: f"{r['train_ratio']:.2f}",
            None,
        ),
        ("1 x 32 sample, wall ms", lambda r: f"{1e3 * r['one_s']:.1f}", None),
        ("1 x 32 sample, cpu ms", lambda r: f"{1e3 * r['one_cpu_s']:.1f}", None),
        (
            "1 x 32 e2e, wall ms",
            lambda r: f"{1e3 * r['one_e2e_s']:.1f}",
            ORIGINAL["one_goal_s"] * 1e3,
        ),
        ("100 x 32 sample, wall ms", lambda r: f"{1e3 * r['hundred_s']:.0f}", None),
        ("100 x 32 sample, cpu ms", lambda r: f"{1e3 * r['hundred_cpu_s']:.0f}", None),
        (
            "100 x 32 e2e, wall ms",
            lambda r: f"{1e3 * r['hundred_e2e_s']:.0f}",
            ORIGINAL["hundred_goals_s"] * 1e3,
        ),
        ("sample GFLOP/s", lambda r: f"{rate(r, 'hundred_gflops', 'hundred_s'):.1f}", None),
        ("max RSS so far, GiB", lambda r: f"{r['maxrss_gib']:.2f}", None),
    ]
    header = f"{'':<26}" + "".join(f"{s:>12}" for s in results) + f"{'orig. paper':>12}"
    print(header)
    for label, fmt, original in rows:
        line = f"{label:<26}" + "".join(f"{fmt(r):>12}" for r in results.values())
        line += f"{original:>12.0f}" if original is not None else f"{'':>12}"
        print(line)
    if "paper" in results:
        r = results["paper"]
        print("# paper size vs the original (docs/design.md, same size, Panda; wall times):")
        for label, ours, theirs in (
            ("training step, batch 128", r["train_s"], ORIGINAL["train_s"]),
            ("32 samples x 1 goal, e2e", r["one_e2e_s"], ORIGINAL["one_goal_s"]),
            ("32 samples x 100 goals, e2e", r["hundred_e2e_s"], ORIGINAL["hundred_goals_s"]),
        ):
            print(f"#   {label:<28} {theirs / ours:5.2f}x the original's speed")
    for size in ("default", "w128"):
        if size in results:
            met = results[size]["one_s"] < 0.050
            print(
                f"# target: 32 samples for 1 goal < 50 ms at {size}: {'met' if met else 'MISSED'}"
            )
    for size, r in results.items():
        met = r["train_ratio"] >= 1 / 3
        scope = "target" if size in ("w128", "paper") else "no target, for comparison"
        print(f"# {scope}: train rate >= peak / 3 at {size} size: {'met' if met else 'MISSED'}")
    if "train" in results:
        r = results["train"]
        met = r["train_ratio"] >= 0.4
        print(
            f"# goal: the default training step ({r['data']}) at >= 0.4 of the matmul peak: "
            f"{r['train_ratio']:.2f} ({'met' if met else 'MISSED'})"
        )


if __name__ == "__main__":
    main()
