"""Would fusing the EGNN's per-edge work pay at the training model's size?

    python benchmarks/fusion.py [--threads 1] [--rounds 3] [--steps 20] [--seed 0] [--no-compile]

At width 32 the training step is bound by elementwise passes over the (E, F) edge tensors
(gathers, adds, SiLU and its backward, scatters), not by matmuls (benchmarks/README.md,
"model.py"). This script measures what removing or fusing those passes buys, on the decoder of
``CVAE()`` (3 EGNN layers of width 32, pinned anchors) at the default training batch (32 UR10
problems: 512 nodes, 7,680 edges), forward + backward of a sum of the output positions:

* ``module``: ``ggik.nn.GNN`` as the model runs it (PyG ``MessagePassing``);
* ``sparse``: the same computation written as one tensor function (``index_select`` gathers,
  ``index_add_`` sums), reading the module's weights; checked against ``module``;
* ``dense``: the complete graph as (B, n, n, F) tensors, broadcasting instead of gathering and
  summing over a dimension instead of scattering (self-pairs masked); checked as well;
* ``... compiled``: ``torch.compile`` of the two functions (inductor's C++ kernels fuse the
  elementwise chains), compile time reported separately.

Each cell is the median over ``--rounds`` rounds of the median of ``--steps`` timed calls,
the variants timed in alternation; ``x module`` is the speed relative to ``module``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import torch
import torch.nn.functional as F
import torch_geometric

import ggik
from ggik._numerics import tune_malloc
from ggik.graph import problem_graphs
from ggik.models import CVAE


def _layer_params(conv) -> dict:
    mlp = conv.edge_mlp
    p = {
        "ln": (conv.layer_norm.weight, conv.layer_norm.bias),
        "src": mlp.weight_src,
        "dst": mlp.weight_dst,
        "edge": mlp.weight_edge,
        "b1": mlp.bias,
        "lin2": (mlp.lin2.weight, mlp.lin2.bias),
        "coord": None,
        "node": None,
    }
    if conv.update_pos:
        p["coord"] = (conv.coord_lin.weight, conv.coord_lin.bias, conv.coord_out.weight)
    if conv.update_h:
        p["node"] = (conv.node_lin1.weight, conv.node_lin1.bias)
        p["node"] += (conv.node_lin2.weight, conv.node_lin2.bias)
    return p


def sparse_forward(gnn, layers, h, pos, edge_index, edge_feat, fixed):
    """The decoder GNN's forward as plain tensor ops on the edge list (EGNN, sum/mean aggr)."""
    src, dst = edge_index
    pos_in, keep = pos, fixed.view(-1, 1)
    N, width = h.size(0), gnn.hidden_channels
    count = torch.zeros(N, dtype=h.dtype).index_add_(0, dst, torch.ones_like(dst, dtype=h.dtype))
    count = count.clamp_min(1.0).unsqueeze(-1)
    x = F.linear(h, gnn.embed.weight, gnn.embed.bias)
    for p in layers:
        y = F.layer_norm(x, (width,), *p["ln"])
        part_src, part_dst = y @ p["src"].t(), torch.addmm(p["b1"], y, p["dst"].t())
        diff = pos.index_select(0, dst) - pos.index_select(0, src)
        d2 = (diff * diff).sum(-1, keepdim=True)
        pre = part_dst.index_select(0, dst) + part_src.index_select(0, src)
        pre = pre + torch.cat([d2, edge_feat], -1) @ p["edge"]
        m = F.silu(F.linear(F.silu(pre), *p["lin2"]))
        if p["coord"] is not None:
            w_lin, b_lin, w_out = p["coord"]
            trans = diff * F.linear(F.silu(F.linear(m, w_lin, b_lin)), w_out)
            pos = pos + torch.zeros_like(pos).index_add_(0, dst, trans) / count
            pos = torch.where(keep, pos_in, pos)
        if p["node"] is not None:
            w1, b1, w2, b2 = p["node"]
            m_i = torch.zeros_like(x).index_add_(0, dst, m)
            x = x + F.linear(F.silu(F.linear(torch.cat([y, m_i], -1), w1, b1)), w2, b2)
    return pos


def dense_forward(gnn, layers, h, pos, edge_feat, fixed):
    """The same on complete graphs of n nodes as dense tensors: h (B, n, C), pos (B, n, 3),
    edge_feat (B, n, n, 2) with zeros on the diagonal, fixed (B, n)."""
    B, n, _ = pos.shape
    width = gnn.hidden_channels
    off = (1.0 - torch.eye(n, dtype=pos.dtype)).view(1, n, n, 1)
    pos_in, keep = pos, fixed.unsqueeze(-1)
    x = F.linear(h, gnn.embed.weight, gnn.embed.bias)
    for p in layers:
        y = F.layer_norm(x, (width,), *p["ln"])
        part_src, part_dst = y @ p["src"].t(), torch.addmm(p["b1"], y.view(B * n, -1), p["dst"].t())
        diff = pos.unsqueeze(2) - pos.unsqueeze(1)  # (B, i, j, 3) = p_i - p_j
        d2 = (diff * diff).sum(-1, keepdim=True)
        pre = part_dst.view(B, n, 1, width) + part_src.unsqueeze(1)
        pre = pre + torch.cat([d2, edge_feat], -1) @ p["edge"]
        m = F.silu(F.linear(F.silu(pre), *p["lin2"])) * off
        if p["coord"] is not None:
            w_lin, b_lin, w_out = p["coord"]
            trans = diff * F.linear(F.silu(F.linear(m, w_lin, b_lin)), w_out)
            pos = torch.where(keep, pos_in, pos + trans.sum(2) / (n - 1))
        if p["node"] is not None:
            w1, b1, w2, b2 = p["node"]
            x = x + F.linear(F.silu(F.linear(torch.cat([y, m.sum(2)], -1), w1, b1)), w2, b2)
    return pos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--no-compile", action="store_true", help="skip the compiled variants")
    args = parser.parse_args()
    tune_malloc()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)

    robot = ggik.load_robot("ur10")
    gen = torch.Generator().manual_seed(args.seed)
    _, partial = problem_graphs(robot, robot.sample(args.batch, generator=gen))
    cvae = CVAE()
    for param in cvae.decoder.parameters():  # coordinate heads start near zero: make them act
        param.data.normal_(0.0, 0.3, generator=gen)
    gnn = cvae.decoder
    g = cvae._unpack(partial, "partial")
    L = cvae.latent_channels
    z = torch.randn(g.num_nodes, L, generator=gen)
    h = torch.cat([z, g.h], -1)
    fixed = g.known
    layers = [_layer_params(conv) for conv in gnn.convs]
    B, n = g.num_graphs, g.num_nodes // g.num_graphs

    if g.edge_index.size(1) != B * n * (n - 1):
        raise SystemExit("the benchmark needs complete graphs of one size")
    # dense edge features: each edge's features at (graph, target, source), zeros on the diagonal
    src, dst = g.edge_index
    dense_feat = torch.zeros(B, n, n, g.edge_feat.size(1))
    dense_feat[dst // n, dst % n, src % n] = g.edge_feat

    def module():
        return gnn(h, g.pos, g.edge_index, g.edge_feat, g.batch, fixed=fixed)[1]

    def sparse(fn=sparse_forward):
        return fn(gnn, layers, h, g.pos, g.edge_index, g.edge_feat, fixed)

    def dense(fn=dense_forward):
        out = fn(gnn, layers, h.view(B, n, -1), g.pos.view(B, n, 3), dense_feat, fixed.view(B, n))
        return out.reshape(-1, 3)

    reference = module()
    for name, fn in (("sparse", sparse), ("dense", dense)):
        err = (fn() - reference).abs().max().item()
        if not err < 1e-4:
            raise SystemExit(f"{name} differs from the module by {err:.2e}")

    variants = {"module": module, "sparse": sparse, "dense": dense}
    compile_s = {}
    if not args.no_compile:
        for name, fn, base in (("sparse", sparse, sparse_forward), ("dense", dense, dense_forward)):
            compiled = torch.compile(base, dynamic=False)
            t0 = time.perf_counter()

            def run(c=compiled, f=fn):
                return f(c)

            (run().sum()).backward()
            compile_s[f"{name} compiled"] = time.perf_counter() - t0
            err = (run() - reference).abs().max().item()
            if not err < 1e-4:
                raise SystemExit(f"compiled {name} differs from the module by {err:.2e}")
            variants[f"{name} compiled"] = run

    def step(fn):
        for param in gnn.parameters():
            param.grad = None
        fn().sum().backward()

    for fn in variants.values():
        for _ in range(3):
            step(fn)
    times = {name: [] for name in variants}
    for _ in range(args.rounds):
        for name, fn in variants.items():
            ts = []
            for _ in range(args.steps):
                t0 = time.perf_counter()
                step(fn)
                ts.append(time.perf_counter() - t0)
            times[name].append(statistics.median(ts))

    print(
        f"# ggik benchmarks/fusion.py | {platform.machine()} | {os.cpu_count()} CPUs | torch "
        f"{torch.__version__} | torch_geometric {torch_geometric.__version__} | threads "
        f"{args.threads} | seed {args.seed} | rounds {args.rounds} x {args.steps} steps"
    )
    print(
        f"# decoder of CVAE(): {len(layers)} EGNN layers of width {gnn.hidden_channels}, "
        f"{B} UR10 graphs, {g.num_nodes} nodes, {g.edge_index.size(1)} edges; forward + backward"
    )
    base = statistics.median(times["module"])
    print(f"{'variant':18s} {'ms':>8s} {'x module':>9s} {'compile s':>10s}")
    for name, ts in times.items():
        med = statistics.median(ts)
        compiled = f"{compile_s[name]:10.1f}" if name in compile_s else ""
        print(f"{name:18s} {med * 1e3:8.2f} {base / med:9.2f} {compiled}")


if __name__ == "__main__":
    main()
