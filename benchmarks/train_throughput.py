"""Training throughput (graphs/s) of the `default` and `paper` presets for each architecture.

    python benchmarks/train_throughput.py [--steps 8] [--warmup 3] [--presets default paper]
        [--archs egnn sage gat gcn mpnn] [--threads N]

One training step = build the batch from the seeded stream + forward + loss + backward +
gradient clipping + AdamW step, exactly as in `python -m ggik.train` (same configs, composed
with Hydra). Reports the median step time over `--steps` timed steps after `--warmup` steps,
split into data generation and model time. Compare rows of one run (the machine is shared).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

# keep large buffers mapped between steps (see ggik._numerics.tune_malloc); before torch loads
os.environ.setdefault("MALLOC_MMAP_THRESHOLD_", "1073741824")
os.environ.setdefault("MALLOC_TRIM_THRESHOLD_", "1073741824")

import torch  # noqa: E402


def compose(preset: str, arch: str):
    from hydra import compose, initialize_config_dir

    from ggik.train import config_dir

    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        return compose(
            "train",
            overrides=[f"experiment={preset}", f"arch={arch}", "paths.output_dir=/tmp/unused"],
        )


def bench(preset: str, arch: str, steps: int, warmup: int, device: str, seed: int) -> dict:
    from omegaconf import OmegaConf

    from ggik.data import ProblemStream, load_robots
    from ggik.training import GGIK

    cfg = OmegaConf.to_container(compose(preset, arch), resolve=False)
    data, model_cfg, optim = cfg["data"], cfg["model"], cfg["optim"]
    optim["scheduler"] = {"name": "none"}  # the schedule does not change the cost of a step
    torch.manual_seed(seed)
    module = GGIK(model=model_cfg, optim=optim, seed=seed).to(device)
    optimizer = module.configure_optimizers()
    optimizer = optimizer["optimizer"] if isinstance(optimizer, dict) else optimizer
    robots = load_robots(data["robots"])
    stream = ProblemStream(robots, data["batch_size"], 10**9, seed=seed, mixture=data["mixture"])
    robots = [r.to(device) for r in robots]  # for the pose term of the loss, if it is on
    clip = cfg["trainer"].get("gradient_clip_val") or 0.0
    data_t, model_t = [], []
    for i in range(warmup + steps):
        t0 = time.perf_counter()
        full, partial = stream.batch(i)
        full, partial = full.to(device), partial.to(device)
        t1 = time.perf_counter()
        out = module.cvae.loss(full, partial, robots=robots)
        optimizer.zero_grad(set_to_none=True)
        out["loss"].backward()
        if clip:
            torch.nn.utils.clip_grad_norm_(module.parameters(), clip)
        optimizer.step()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        t2 = time.perf_counter()
        if i >= warmup:
            data_t.append(t1 - t0)
            model_t.append(t2 - t1)
    step = statistics.median([a + b for a, b in zip(data_t, model_t, strict=True)])
    return {
        "preset": preset,
        "arch": arch,
        "batch": data["batch_size"],
        "params": sum(p.numel() for p in module.parameters()),
        "data_ms": 1e3 * statistics.median(data_t),
        "model_ms": 1e3 * statistics.median(model_t),
        "step_ms": 1e3 * step,
        "graphs_s": data["batch_size"] / step,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--presets", nargs="+", default=["default", "paper"])
    parser.add_argument("--archs", nargs="+", default=["egnn", "sage", "gat", "gcn", "mpnn"])
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    import torch_geometric

    import ggik

    print(
        f"device={args.device} ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores) torch={torch.__version__} pyg={torch_geometric.__version__} "
        f"ggik={ggik.__version__} threads={torch.get_num_threads()} seed={args.seed} "
        f"steps={args.steps} (median after {args.warmup} warm-up)"
    )
    rows = [
        bench(p, a, args.steps, args.warmup, args.device, args.seed)
        for p in args.presets
        for a in args.archs
    ]
    ref = {r["preset"]: r["graphs_s"] for r in rows if r["arch"] == args.archs[0]}
    header = (
        f"{'preset':8s} {'arch':5s} {'batch':>5s} {'params':>9s} {'data ms':>8s} "
        f"{'model ms':>9s} {'step ms':>8s} {'graphs/s':>9s} {'vs ' + args.archs[0]:>8s}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['preset']:8s} {r['arch']:5s} {r['batch']:5d} {r['params']:9,d} "
            f"{r['data_ms']:8.1f} {r['model_ms']:9.1f} {r['step_ms']:8.1f} {r['graphs_s']:9.1f} "
            f"{r['graphs_s'] / ref[r['preset']]:8.2f}"
        )


if __name__ == "__main__":
    main()
