"""Training throughput (graphs/s) of the `default` and `paper` presets for each architecture.

    python benchmarks/train_throughput.py [--steps 8] [--warmup 3] [--presets default paper]
        [--archs egnn sage gat gcn mpnn] [--threads N] [--fault-checks-ab BLOCKS]

One training step = build the batch from the seeded stream + forward + loss + backward +
the check for a non-finite loss or gradient (the module's Lightning hooks) + gradient clipping
+ AdamW step, exactly as in `python -m ggik.train` (same configs, composed with Hydra). Reports
the median step time over `--steps` timed steps after `--warmup` steps, split into data
generation and model time. Compare rows of one run (the machine is shared).

``--fault-checks-ab BLOCKS`` instead times what the guards against bad steps cost, inside one
process: BLOCKS blocks of ``--steps`` steps each, alternately with the checks (the module's
hooks for non-finite losses and gradients, and the 0/0-safe atan2 of the joint recovery) and
without them (no hooks, plain ``torch.atan2``), in the order on-off, off-on, ...; it prints the
median step time of each and their ratio.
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


def _setup(preset: str, arch: str, device: str, seed: int):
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
    return cfg, module, optimizer, stream, robots, clip


def _step(i, module, optimizer, stream, robots, clip, device, checks=True):
    """One training step; (data seconds, model seconds)."""
    t0 = time.perf_counter()
    full, partial = stream.batch(i)
    full, partial = full.to(device), partial.to(device)
    t1 = time.perf_counter()
    out = module.cvae.loss(full, partial, robots=robots)
    optimizer.zero_grad(set_to_none=True)
    if checks:
        module.on_before_backward(out["loss"])  # the bad-step check, hooked in as Lightning does
    out["loss"].backward()
    if checks:
        module.on_before_optimizer_step(optimizer)
    if clip:
        torch.nn.utils.clip_grad_norm_(module.parameters(), clip)
    optimizer.step()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return t1 - t0, time.perf_counter() - t1


def bench(preset: str, arch: str, steps: int, warmup: int, device: str, seed: int) -> dict:
    cfg, module, optimizer, stream, robots, clip = _setup(preset, arch, device, seed)
    data_t, model_t = [], []
    for i in range(warmup + steps):
        d, m = _step(i, module, optimizer, stream, robots, clip, device)
        if i >= warmup:
            data_t.append(d)
            model_t.append(m)
    step = statistics.median([a + b for a, b in zip(data_t, model_t, strict=True)])
    data = cfg["data"]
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


def fault_checks_ab(preset, arch, blocks, steps, warmup, device, seed) -> dict:
    """Median step time with and without the bad-step checks, alternating blocks."""
    from ggik.graph import recover

    cfg, module, optimizer, stream, robots, clip = _setup(preset, arch, device, seed)
    safe_atan2 = recover._atan2
    times = {True: [], False: []}
    i = 0
    for _ in range(warmup):
        _step(i, module, optimizer, stream, robots, clip, device)
        i += 1
    try:
        for b in range(blocks):
            on = (b % 2 == 0) == (b // 2 % 2 == 0)  # on, off, off, on, on, off, ...
            recover._atan2 = safe_atan2 if on else torch.atan2
            for _ in range(steps):
                times[on].append(sum(_step(i, module, optimizer, stream, robots, clip, device, on)))
                i += 1
    finally:
        recover._atan2 = safe_atan2
    on_ms = 1e3 * statistics.median(times[True])
    off_ms = 1e3 * statistics.median(times[False])
    return {"preset": preset, "arch": arch, "on_ms": on_ms, "off_ms": off_ms, "n": len(times[True])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--presets", nargs="+", default=["default", "paper"])
    parser.add_argument("--archs", nargs="+", default=["egnn", "sage", "gat", "gcn", "mpnn"])
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fault-checks-ab", type=int, default=0, metavar="BLOCKS")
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
    if args.fault_checks_ab:
        print(f"{'preset':8s} {'arch':5s} {'steps':>6s} {'with ms':>8s} {'without ms':>11s} ratio")
        for p in args.presets:
            for a in args.archs:
                r = fault_checks_ab(
                    p, a, args.fault_checks_ab, args.steps, args.warmup, args.device, args.seed
                )
                print(
                    f"{p:8s} {a:5s} {r['n']:6d} {r['on_ms']:8.2f} {r['off_ms']:11.2f} "
                    f"{r['on_ms'] / r['off_ms']:.3f}"
                )
        return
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
