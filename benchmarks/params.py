"""Parameter counts of the CVAE for the five layer types at the default size (``CVAE()``,
3 x 32), at 3 x 128 and at the paper size (5 x 128), side by side.

    python benchmarks/params.py

The layer defaults (feed-forward ratios of SAGE/GCN/GAT) are chosen so every architecture is
within 25 % of EGNN's count at the same width; this prints the check.
"""

from __future__ import annotations

import platform

import torch
import torch_geometric

from ggik.models import CVAE, PAPER_CONFIG
from ggik.nn import LAYERS, build_layer

ARCHS = ["egnn", "mpnn", "sage", "gat", "gcn"]


def count(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def main() -> None:
    print(
        f"# ggik CVAE parameter counts | torch {torch.__version__} | "
        f"torch_geometric {torch_geometric.__version__} | python {platform.python_version()}"
    )
    d = CVAE()
    sizes = {
        f"default ({d.num_layers} x {d.hidden_channels})": {},
        f"w128 ({d.num_layers} x 128)": {"hidden_channels": 128},
        "paper ({num_layers} x {hidden_channels})".format(**PAPER_CONFIG): dict(PAPER_CONFIG),
    }
    header = f"{'arch':<6} {'layer@64':>9} {'layer@128':>10}"
    for name in sizes:
        header += f" {name:>18} {'/ egnn':>7}"
    print(header)
    ok = True
    totals = {name: {a: count(CVAE(arch=a, **cfg)) for a in ARCHS} for name, cfg in sizes.items()}
    for arch in ARCHS:
        n64, n128 = count(build_layer(arch, 64, 2)), count(build_layer(arch, 128, 2))
        line = f"{arch:<6} {n64:>9,} {n128:>10,}"
        for name in sizes:
            n, ref = totals[name][arch], totals[name]["egnn"]
            ok &= abs(n / ref - 1) <= 0.25
            line += f" {n:>18,} {n / ref:>7.2f}"
        flags = LAYERS[arch]
        line += f"   equivariant={flags.equivariant} edge_attr={flags.supports_edge_attr}"
        print(line)
    print(f"all within 25 % of egnn: {ok}")


if __name__ == "__main__":
    main()
