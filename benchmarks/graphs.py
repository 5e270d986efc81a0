"""Graph layer throughput and robustness.

1. Training batches: problems/s for sample q -> FK -> complete + partial graph, both through
   ``problem_graphs`` (one pass) and through separate ``full_graph`` + ``partial_graph`` calls.
2. ``joints_from_points`` for 32 samples x G goals.
3. Robustness: Gaussian noise on the non-anchor points -> EE error of the recovered joints.

Run: ``python benchmarks/graphs.py [--threads 2] [--quick]``. Timings are medians over repeats;
compare the rows of one run, not runs on a shared machine.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import time

import torch
import torch_geometric
from torch_geometric.data import Batch

import ggik
from ggik.graph import full_graph, joints_from_points, partial_graph, points, problem_graphs
from ggik.graph import structure as graph_structure
from ggik.metrics import M_TO_MM, RAD_TO_DEG, pose_errors

SEED = 0


def median_time(fn, min_repeats=5, min_seconds=0.5):
    fn()  # warm-up (caches, allocator)
    times = []
    start = time.perf_counter()
    while len(times) < min_repeats or time.perf_counter() - start < min_seconds:
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
        if len(times) >= 200:
            break
    return statistics.median(times)


def bench_batches(robot_names, sizes, seconds):
    print("\n## Training batches (sample q + FK + complete + partial graph), float32")
    print(
        f"{'robot':6} {'batch':>6} {'pair ms':>9} {'pair problems/s':>16} "
        f"{'separate ms':>12} {'separate problems/s':>20} {'pair/separate':>14}"
    )
    for name in robot_names:
        robot = ggik.load_robot(name)
        graph_structure(robot)  # built once per robot, not per batch
        gen = torch.Generator().manual_seed(SEED)
        for B in sizes:

            def pair(robot=robot, B=B, gen=gen):
                return problem_graphs(robot, robot.sample(B, gen))

            def separate(robot=robot, B=B, gen=gen):
                full = full_graph(robot, robot.sample(B, gen))
                return full, partial_graph(robot, full.T_goal)

            t_pair = median_time(pair, min_seconds=seconds)
            t_sep = median_time(separate, min_seconds=seconds)
            print(
                f"{name:6} {B:>6} {t_pair * 1e3:>9.2f} {B / t_pair:>16,.0f} "
                f"{t_sep * 1e3:>12.2f} {B / t_sep:>20,.0f} {t_sep / t_pair:>14.2f}"
            )


def bench_collate_baseline(name="panda", B=1024):
    """The vectorised path next to per-graph Data objects collated by PyG."""
    print(f"\n## Vectorised vs per-graph Data + Batch.from_data_list ({name}, batch {B})")
    robot = ggik.load_robot(name)
    gen = torch.Generator().manual_seed(SEED)

    def per_graph():
        q = robot.sample(B, gen)
        T = robot.fk(q)
        fulls = [full_graph(robot, q[i]) for i in range(B)]
        partials = [partial_graph(robot, T[i]) for i in range(B)]
        return Batch.from_data_list(fulls), Batch.from_data_list(partials)

    t_vec = median_time(lambda: problem_graphs(robot, robot.sample(B, gen)))
    t_loop = median_time(per_graph, min_repeats=3, min_seconds=0.0)
    print(
        f"vectorised {t_vec * 1e3:.2f} ms ({B / t_vec:,.0f} problems/s), per-graph "
        f"{t_loop * 1e3:.1f} ms ({B / t_loop:,.0f} problems/s): {t_loop / t_vec:.0f}x"
    )


def bench_recovery(robot_names, goal_counts, seconds, samples=32):
    print(f"\n## joints_from_points, {samples} samples x G goals, float32")
    print(f"{'robot':6} {'goals':>6} {'ms':>9} {'configs/s':>12} {'ms no-validate':>15}")
    for name in robot_names:
        robot = ggik.load_robot(name)
        gen = torch.Generator().manual_seed(SEED)
        for G in goal_counts:
            q = robot.sample(G * samples, gen).view(G, samples, -1)
            pos = points(robot, q)  # (G, S, N, 3)
            T = robot.fk(q[:, :1])  # (G, 1, 4, 4)
            call = functools.partial(joints_from_points, robot, pos, T)
            t = median_time(call, min_seconds=seconds)
            t_nv = median_time(functools.partial(call, validate=False), min_seconds=seconds)
            print(f"{name:6} {G:>6} {t * 1e3:>9.2f} {G * samples / t:>12,.0f} {t_nv * 1e3:>15.2f}")


def bench_noise(robot_names, sigmas_mm, problems):
    print(f"\n## Robustness: noise on non-anchor points, {problems} problems per robot, float64")
    print(
        f"{'robot':6} {'sigma mm':>9} {'pos median mm':>14} {'pos mean mm':>12} "
        f"{'rot median deg':>15} {'rot mean deg':>13}"
    )
    for name in robot_names:
        robot = ggik.load_robot(name).double()
        gen = torch.Generator().manual_seed(SEED)
        q = robot.sample(problems, gen)
        T = robot.fk(q)
        pos = points(robot, q)
        free = ~graph_structure(robot).known_node  # anchors stay exact (they are given)
        noise = torch.randn(pos.shape, generator=gen, dtype=pos.dtype) * free[:, None]
        for sigma in sigmas_mm:
            q_rec = joints_from_points(robot, pos + sigma / M_TO_MM * noise, T)
            pos_err, rot_err = pose_errors(robot.fk(q_rec), T)
            pos_mm, rot_deg = pos_err * M_TO_MM, rot_err * RAD_TO_DEG
            print(
                f"{name:6} {sigma:>9g} {pos_mm.median():>14.3f} {pos_mm.mean():>12.3f} "
                f"{rot_deg.median():>15.4f} {rot_deg.mean():>13.4f}"
            )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    args = parser.parse_args()
    torch.manual_seed(SEED)
    torch.set_num_threads(args.threads)
    malloc = os.environ.get("MALLOC_MMAP_THRESHOLD_", "unset")
    print("# ggik graph benchmark")
    print(f"device: CPU ({platform.processor() or platform.machine()}, {os.cpu_count()} cores)")
    print(
        f"torch {torch.__version__}, torch_geometric {torch_geometric.__version__}, "
        f"threads {torch.get_num_threads()}, seed {SEED}, MALLOC_MMAP_THRESHOLD_={malloc}"
    )
    seconds = 0.2 if args.quick else 1.0
    sizes = [128, 4096] if args.quick else [128, 1024, 4096, 16384]
    goals = [1, 100] if args.quick else [1, 10, 100, 1000]
    bench_batches(["panda", "ur10"], sizes, seconds)
    bench_collate_baseline()
    bench_recovery(["panda", "ur10"], goals, seconds)
    bench_noise(ggik.list_robots(), [0, 1, 5, 10, 20], 500 if args.quick else 2000)


if __name__ == "__main__":
    main()
