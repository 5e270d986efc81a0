"""What sampling is bound by, and what each change to it buys: ``CVAE.sample`` step by step.

    python benchmarks/sampling.py [--ckpt PATH] [--robot panda] [--goals 100] [--samples 32]
                                  [--threads 1] [--rounds 5] [--seed 0]

The model's ``sample`` (prior once per goal, then two weight-shared decoder passes of a 3 x 32
EGNN over every sample's complete graph) on ``--goals`` goals x ``--samples`` samples, in
these forms, timed in alternation (median of ``--rounds``), each checked against the first
(largest difference of the sampled positions, float32):

* ``edge list``: the PyG ``MessagePassing`` path (``cvae.dense_sampling = False``), what
  sampling ran before the dense path existed;
* ``dense decoder``: the decoder on :mod:`ggik.nn.complete`, goal by goal (a goal's samples
  do not depend on its batch mates), with every target's update computed (pinned ones
  discarded afterwards), activations out of place, chunks of 2^21 elements; the prior on the
  edge list;
* ``+ in-place activations``;
* ``+ pinned targets skipped`` (no coordinate network for pinned nodes, no messages into them
  in a last layer);
* ``+ chunks of 2^19 elements``: a chunk's edge tensors stay in cache; still goal by goal,
  ``sample(..., batch_invariant=True)``;
* ``+ goals mixed in chunks``: the default path, ``cvae.dense_sampling = True`` and
  ``batch_invariant=False``: a chunk holds the replicas of several goals (fewer, fuller
  chunks where a goal has few samples; a goal's samples then equal what it gets alone up to
  rounding, not bit for bit);
* ``+ dense prior``: the prior dense as well, all goals in one chunk (not kept).

``--clock cpu`` times the process's CPU time instead of the wall clock: on a core shared with
other work the wall clock counts the time the process waited.

Before the table, a profile of the edge-list path and of the default path by kind of operator
(matrix products, activations, gathers and scatters, copies, other elementwise work) and their
matrix-product FLOPs per sample (``torch.utils.flop_counter``).
"""

from __future__ import annotations

import argparse
import contextlib
import platform
import statistics
import time

import torch
import torch_geometric

import ggik
import ggik.models.cvae as cvae_module
import ggik.nn.complete as complete
from ggik.evaluate.report import markdown_table
from ggik.graph import partial_graph
from ggik.solve import IKSolver

KINDS = {
    "matmul": ("addmm", "mm", "bmm", "mv", "matmul", "linear", "addmv"),
    "activation": ("silu", "silu_", "relu", "tanh", "gelu", "softplus"),
    "gather/scatter": (
        "index_select",
        "scatter_add_",
        "index_add_",
        "gather",
        "scatter",
        "index",
        "index_put_",
        "searchsorted",
    ),  # fmt: skip
    "copy": ("copy_", "cat", "stack", "repeat", "contiguous", "clone"),
    "elementwise": (
        "add",
        "add_",
        "mul",
        "mul_",
        "sub",
        "div",
        "div_",
        "sum",
        "addcmul_",
        "native_layer_norm",
        "square",
        "rsqrt",
        "where",
        "fill_",
        "zero_",
    ),  # fmt: skip
}


def _kind(name: str) -> str:
    op = name.split("::")[-1]
    for kind, ops in KINDS.items():
        if op in ops:
            return kind
    return "other"


def profile_shares(fn) -> dict:
    """Share of self CPU time per operator kind over one call of ``fn``."""
    fn()
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        start = time.perf_counter()
        fn()
        wall = time.perf_counter() - start
    totals: dict = {}
    for event in prof.key_averages():
        if event.key.startswith("aten::"):
            totals[_kind(event.key)] = totals.get(_kind(event.key), 0.0) + event.self_cpu_time_total
    ops = sum(totals.values())
    shares = {k: v / ops for k, v in totals.items()}
    shares["op time / wall"] = ops / 1e6 / wall  # the rest is Python and dispatch
    return shares


def matmul_flops(fn) -> int:
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops()


def _out_of_place(act, x):
    return act(x)


@contextlib.contextmanager
def variant(cvae, dense: bool, inplace=True, skip=True, chunk=None, dense_prior=False,
            invariant=False):  # fmt: skip
    """Set the model and :mod:`ggik.nn.complete` up as one row of the table; gives the row's
    ``batch_invariant``."""
    saved = (complete._act_, complete.MAX_ELEMENTS, cvae_module.DENSE_PRIOR)
    cvae.dense_sampling = dense
    if not inplace:
        complete._act_ = _out_of_place
    if chunk is not None:
        complete.MAX_ELEMENTS = chunk
    cvae_module.DENSE_PRIOR = dense_prior
    complete.SKIP_PINNED = skip
    try:
        yield invariant
    finally:
        complete._act_, complete.MAX_ELEMENTS, cvae_module.DENSE_PRIOR = saved
        complete.SKIP_PINNED = True
        cvae.dense_sampling = True


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ckpt", default=None, help="a GGIK checkpoint (default: the shipped one)")
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--goals", type=int, default=100)
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--clock", choices=["wall", "cpu"], default="wall")
    args = parser.parse_args(argv)
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    torch.set_num_threads(args.threads)

    solver = IKSolver.from_checkpoint(args.ckpt) if args.ckpt else IKSolver.pretrained()
    cvae = solver.cvae
    robot = ggik.load_robot(args.robot)
    T = robot.fk(robot.sample(args.goals, torch.Generator().manual_seed(args.seed + 1)))
    partial = partial_graph(robot, T, validate=False)
    n = partial.num_nodes // args.goals
    print("benchmarks/sampling.py: CVAE.sample step by step")
    print(f"  CPU {platform.processor() or platform.machine()}, threads {args.threads}, "
          f"clock {args.clock}, "
          f"torch {torch.__version__}, torch_geometric {torch_geometric.__version__}")  # fmt: skip
    print(f"  model {cvae.config['num_layers']} x {cvae.config['hidden_channels']} "
          f"{cvae.config['arch']}, {cvae.decoder_passes} decoder passes; {args.robot}: "
          f"{args.goals} goals x {args.samples} samples, {n} nodes, {n * (n - 1)} edges per "
          "graph")  # fmt: skip

    def draw(invariant):
        generator = torch.Generator().manual_seed(args.seed)
        return cvae.sample(partial, args.samples, generator, batch_invariant=invariant)

    goal_by_goal = dict(dense=True, invariant=True)
    rows = [
        ("edge list", dict(dense=False)),
        ("dense decoder", dict(goal_by_goal, inplace=False, skip=False, chunk=1 << 21)),
        ("+ in-place activations", dict(goal_by_goal, skip=False, chunk=1 << 21)),
        ("+ pinned targets skipped", dict(goal_by_goal, chunk=1 << 21)),
        ("+ chunks of 2^19 elements", goal_by_goal),
        ("+ goals mixed in chunks (default)", dict(dense=True)),
        ("+ dense prior (not kept)", dict(dense=True, dense_prior=True)),
    ]
    samples = args.goals * args.samples
    for name, settings in (rows[0], rows[-2]):
        with variant(cvae, **settings) as invariant:
            shares = profile_shares(lambda: draw(invariant))
            flops = matmul_flops(lambda: draw(invariant))
        print(f"\nprofile, {name}: " + ", ".join(
            f"{k} {100 * v:.0f} %" for k, v in sorted(shares.items(), key=lambda kv: -kv[1])
            if k != "op time / wall") + f"; operators {100 * shares['op time / wall']:.0f} % of "
            f"the wall time; matmul {flops / samples / 1e6:.2f} MFLOP per sample")  # fmt: skip

    with variant(cvae, **rows[0][1]):
        reference = draw(False)
    times: dict = {name: [] for name, _ in rows}
    diffs = {}
    for _ in range(args.rounds):
        for name, settings in rows:
            with variant(cvae, **settings) as invariant:
                start = clock()
                out = draw(invariant)
                times[name].append(clock() - start)
            diffs[name] = float((out - reference).abs().max())
    base = statistics.median(times[rows[0][0]])
    table = []
    prev = base
    for name, _ in rows:
        t = statistics.median(times[name])
        table.append([name, f"{1000 * t:.0f}", f"{1000 * t / samples:.3f}", f"{prev / t:.2f}",
                      f"{base / t:.2f}", f"{diffs[name]:.1e}"])  # fmt: skip
        prev = t
    print()
    print(markdown_table(["form", "ms", "ms/sample", "x previous row", "x edge list",
                          "max |diff| (m)"], table))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
