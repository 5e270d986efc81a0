"""Forward-kinematics throughput: ggik's batched FK beside pytorch-kinematics, same robot, same run.

    python benchmarks/fk.py                       # panda and ur10, CPU, float32
    python benchmarks/fk.py --robots panda --threads 1 --backward

Both libraries read ggik's built-in URDF of the robot and compute the (B, 4, 4) pose of the
end effector in the base frame (pytorch-kinematics: ``forward_kinematics(q).get_matrix()``).
For every batch size the two are timed in alternating blocks of calls (so drifting load on a
shared machine hits both alike); the table shows the median over blocks of configurations per
second, the per-call latency and the ratio ggik / pytorch-kinematics.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import os
import platform
import statistics
import sys
import time

import torch

import ggik
from ggik._numerics import tune_malloc
from ggik.robots import builtin_urdf_path

DEFAULT_BATCHES = (1, 4, 16, 64, 256, 1024, 4096, 16384, 65536)


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _per_call(fn, q, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn(q)
    return (time.perf_counter() - t0) / calls


def _time_pair(fns, q, repeats: int, block_s: float) -> list[float]:
    """Median seconds per call of each function, timed in interleaved blocks."""
    calls = []
    for fn in fns:
        fn(q)  # warm up (caches, allocator)
        est = _per_call(fn, q, 3)
        calls.append(max(1, math.ceil(block_s / max(est, 1e-7))))
    samples = [[] for _ in fns]
    for r in range(repeats):
        order = range(len(fns)) if r % 2 == 0 else reversed(range(len(fns)))
        for i in order:
            samples[i].append(_per_call(fns[i], q, calls[i]))
    return [statistics.median(s) for s in samples]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--robots", nargs="+", default=["panda", "ur10"], choices=ggik.list_robots()
    )
    parser.add_argument("--batch-sizes", nargs="+", type=int, default=list(DEFAULT_BATCHES))
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads (default: torch's)"
    )
    parser.add_argument("--dtype", choices=["float32", "float64"], default="float32")
    parser.add_argument("--repeats", type=int, default=7, help="timed blocks per library and size")
    parser.add_argument("--block-ms", type=float, default=30.0, help="length of one timed block")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--backward", action="store_true", help="also time forward + backward")
    args = parser.parse_args(argv)
    if any(b < 1 for b in args.batch_sizes) or args.repeats < 1:
        parser.error("batch sizes and --repeats must be positive")

    try:
        import pytorch_kinematics as pk
    except ImportError:
        print("pytorch-kinematics is needed for the comparison: pip install pytorch-kinematics")
        return 2

    malloc = "env" if os.environ.get("MALLOC_MMAP_THRESHOLD_") else "mallopt"
    if malloc == "mallopt" and not tune_malloc():
        malloc = "default"
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    dtype = getattr(torch, args.dtype)
    device = torch.device("cpu")

    print("# FK throughput: ggik vs pytorch-kinematics (pk)")
    print(
        f"device: {device} ({_cpu_name()}, {os.cpu_count()} logical CPUs) | "
        f"threads: {torch.get_num_threads()} | dtype: {args.dtype} | seed: {args.seed} | "
        f"malloc: {malloc}"
    )
    print(
        f"python {platform.python_version()} | torch {torch.__version__} | "
        f"torch_geometric {_version('torch-geometric')} | ggik {ggik.__version__} | "
        f"pytorch-kinematics {_version('pytorch-kinematics')}"
    )
    print(f"timing: median of {args.repeats} interleaved blocks of ~{args.block_ms:g} ms per cell")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    if load > (os.cpu_count() or 1) - 0.5:
        # Seen here: every OpenMP/MKL parallel region (even a 6x4x192 GEMM) can wait a whole
        # scheduler slice (~30 ms) when the cores are taken, so multi-threaded cells go erratic.
        print(
            f"warning: CPU busy before the run (load {load:.1f} on {os.cpu_count()} CPUs); "
            "multi-threaded timings will be erratic, --threads 1 is steadier"
        )
    print()
    header = "| robot | batch | ggik cfg/s | pk cfg/s | ggik/pk | ggik µs/call | pk µs/call |"
    if args.backward:
        header += " ggik fwd+bwd cfg/s | pk fwd+bwd cfg/s | ggik/pk (fwd+bwd) |"
    print(header)
    print("|" + "---|" * (header.count("|") - 1))

    for name in args.robots:
        robot = ggik.load_robot(name).to(dtype)
        chain = pk.build_serial_chain_from_urdf(
            builtin_urdf_path(name).read_bytes(), robot.ee_link, robot.base_link
        ).to(dtype=dtype, device=device)
        if chain.get_joint_parameter_names() != robot.joint_names:
            raise RuntimeError(f"joint order differs: {chain.get_joint_parameter_names()}")

        ggik_fk = robot.fk

        def pk_fk(q, chain=chain):
            return chain.forward_kinematics(q).get_matrix()

        def backward(fn):
            def run(q):
                q = q.detach().requires_grad_(True)
                fn(q)[..., :3, :].sum().backward()

            return run

        gen = torch.Generator().manual_seed(args.seed)
        q_check = robot.sample(64, gen).to(device)
        diff = (ggik_fk(q_check) - pk_fk(q_check)).abs().max().item()
        if diff > (1e-4 if dtype == torch.float32 else 1e-10):
            raise RuntimeError(f"{name}: ggik and pk disagree by {diff:.3g}")

        for batch in args.batch_sizes:
            q = robot.sample(batch, gen).to(device)
            with torch.no_grad():
                t_g, t_p = _time_pair((ggik_fk, pk_fk), q, args.repeats, args.block_ms / 1e3)
            row = (
                f"| {name} | {batch} | {batch / t_g:,.0f} | {batch / t_p:,.0f} | "
                f"{t_p / t_g:.2f} | {t_g * 1e6:,.1f} | {t_p * 1e6:,.1f} |"
            )
            if args.backward:
                b_g, b_p = _time_pair(
                    (backward(ggik_fk), backward(pk_fk)), q, args.repeats, args.block_ms / 1e3
                )
                row += f" {batch / b_g:,.0f} | {batch / b_p:,.0f} | {b_p / b_g:.2f} |"
            print(row, flush=True)
        print(f"(max |ggik - pk| on 64 configurations of {name}: {diff:.2g})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
