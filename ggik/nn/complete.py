r"""EGNN stacks on batches of identical complete graphs, as dense tensors (inference only).

Sampling decodes many copies of one robot's partial graph: every graph is complete (all
ordered pairs :math:`i \ne j`), has the same node count n and, with pinned anchors, the same
pinned nodes. :func:`complete_forward` runs a :class:`~ggik.nn.GNN` of
:class:`~ggik.nn.EGNNLayer` s on such a batch without an edge list: the per-edge tensors are
laid out as (target, source slot, graph, channel), so

* the source half of the first edge linear map is gathered once per (target, source) pair as
  a block of all graphs' rows (a large contiguous copy instead of a per-edge index gather),
  the target half and the edge features are broadcast onto it;
* aggregation over a node's neighbours is a plain sum over the source-slot dimension (no
  scatter, no index);
* the activations run in place (no autograd);
* with pinned nodes (``GNN(..., fixed=...)``), pinned nodes are ordered last, so the targets
  whose position update is discarded are a contiguous tail that is skipped: the coordinate
  network runs on the free targets only, and in a last layer (which updates no features) the
  messages into pinned nodes are not formed at all;
* the layers' weights are transposed once per call and a chunk's inputs are made contiguous
  once: with one goal's few samples a layer is some fifty small kernels, where each saved
  view, module call or strided gather counts.

It computes what the module computes (the same functions of the same weights), up to
floating-point rounding: sums are taken in another order.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .egnn import EGNNLayer
from .gnn import GNN

__all__ = ["complete_forward", "source_slots", "supports_complete_forward", "MAX_ELEMENTS"]

#: default chunk size of :func:`complete_forward`, in elements of one (edges x channels)
#: tensor: small enough that a chunk's few such tensors stay in a core's cache.
MAX_ELEMENTS = 1 << 19
# False: pinned targets' updates are computed and discarded like the edge-list path does
# (for benchmarks/sampling.py, which measures what skipping them buys)
SKIP_PINNED = True


def supports_complete_forward(gnn: nn.Module) -> bool:
    """Whether :func:`complete_forward` can run ``gnn``: an equivariant :class:`GNN` of
    :class:`EGNNLayer` s without active dropout."""
    if not isinstance(gnn, GNN) or not gnn.equivariant:
        return False
    for conv in gnn.convs:
        if type(conv) is not EGNNLayer or (conv.dropout > 0.0 and conv.training):
            return False
    return True


def source_slots(n: int, device=None) -> Tensor:
    """(n, n - 1) long: the sources j != t of target t in increasing order, the edge order of
    :mod:`ggik.graph` (edge t * (n - 1) + k of a graph runs from node ``slots[t, k]`` to t)."""
    k = torch.arange(n - 1, device=device)
    t = torch.arange(n, device=device).unsqueeze(1)
    return k + (k >= t).long()


def _act_(act: nn.Module, x: Tensor) -> Tensor:
    # in place where the activation allows it: no autograd here, and no fresh buffer
    if isinstance(act, nn.SiLU):
        return F.silu(x, inplace=True)
    if isinstance(act, nn.ReLU):
        return x.relu_()
    if isinstance(act, nn.Tanh):
        return x.tanh_()
    return act(x)


def _edge_terms(gnn: GNN, edge_feat: Tensor) -> list[Tensor | None]:
    """Per layer, the edge-feature part of the first edge map, W_e[1:]ᵀ a_ij, laid out
    (target, slot, goal, F); None for a layer without edge features."""
    terms = []
    feat = edge_feat.permute(1, 2, 0, 3)  # (n, n - 1, B, C)
    for conv in gnn.convs:
        W = conv.edge_mlp.weight_edge  # (1 + C, F): row 0 for d^2, then the edge features
        terms.append(None if W.shape[0] == 1 else (feat @ W[1:]).contiguous())
    return terms


class _Weights:
    """One EGNN layer's weights as the dense path reads them: transposed and sliced once per
    :func:`complete_forward` call, not at every layer evaluation (at a few graphs per chunk a
    layer is some fifty small kernels, and each view or module call costs as much as one)."""

    __slots__ = (
        "conv", "norm", "src_t", "dst_t", "bias", "w_d2", "lin2_t", "lin2_b",
        "node1_t", "node1_b", "node2_t", "node2_b", "coord_t", "coord_b", "coord_w",
    )  # fmt: skip

    def __init__(self, conv: EGNNLayer):
        mlp = conv.edge_mlp
        self.conv = conv
        self.norm = conv.layer_norm
        self.src_t, self.dst_t, self.bias = mlp.weight_src.t(), mlp.weight_dst.t(), mlp.bias
        self.w_d2 = mlp.weight_edge[0]
        self.lin2_t, self.lin2_b = mlp.lin2.weight.t(), mlp.lin2.bias
        if conv.update_h:
            self.node1_t, self.node1_b = conv.node_lin1.weight.t(), conv.node_lin1.bias
            self.node2_t, self.node2_b = conv.node_lin2.weight.t(), conv.node_lin2.bias
        if conv.update_pos:
            self.coord_t, self.coord_b = conv.coord_lin.weight.t(), conv.coord_lin.bias
            self.coord_w = conv.coord_out.weight[0]


def _layer(w: _Weights, h, pos, index, edge_term, goals, free):
    """One EGNN layer on a chunk. h (n, G, F), pos (n, G, 3) node-major, G = r * goals graphs
    (replica-major); ``index``: ``source_slots(n)`` flattened; edge_term (n, n - 1, goals, F)
    or None; nodes >= free are pinned."""
    conv = w.conv
    n, G, Fc = h.shape
    x = h if w.norm is None else F.layer_norm(h, (Fc,), w.norm.weight, w.norm.bias, w.norm.eps)
    x2 = x.view(n * G, Fc)
    src = torch.mm(x2, w.src_t).view(n, G * Fc)
    dst = torch.addmm(w.bias, x2, w.dst_t).view(n, 1, G, Fc)
    # targets whose messages anyone reads, and those whose position update is kept
    moving = free if SKIP_PINNED else n
    rows = n if conv.update_h else moving
    if rows < n:
        index = index[: rows * (n - 1)]
        dst = dst[:rows]
    pre = src.index_select(0, index).view(rows, n - 1, G, Fc)
    pre += dst
    diff = pos[:rows].unsqueeze(1) - pos.index_select(0, index).view(rows, n - 1, G, 3)
    d2 = diff.square().sum(-1, keepdim=True)  # (rows, n - 1, G, 1)
    pre.addcmul_(d2, w.w_d2)
    if edge_term is not None:
        pre.view(rows, n - 1, G // goals, goals, Fc).add_(edge_term[:rows].unsqueeze(2))
    pre = _act_(conv.act, pre)
    m = torch.addmm(w.lin2_b, pre.view(-1, Fc), w.lin2_t)
    m = _act_(conv.act, m).view(rows, n - 1, G, Fc)
    if conv.update_h:
        agg = m.sum(1)  # (n, G, F): every target's n - 1 messages
        if conv.msg_agg == "mean":
            agg /= n - 1
        hidden = torch.addmm(w.node1_b, torch.cat([x, agg], dim=-1).view(n * G, 2 * Fc), w.node1_t)
        out = torch.addmm(w.node2_b, _act_(conv.act, hidden), w.node2_t).view(n, G, Fc)
        h = h + out if conv.residual else out
    if conv.update_pos and moving > 0:
        t = torch.addmm(w.coord_b, m[:moving].view(-1, Fc), w.coord_t)
        wt = torch.mv(_act_(conv.act, t), w.coord_w).view(moving, n - 1, G, 1)
        if conv.tanh:
            wt = wt.tanh_()
        d = diff[:moving]
        if conv.normalize:
            d = d * torch.rsqrt(d2[:moving] + 1.0)
        dpos = (d * wt).sum(1)  # (moving, G, 3)
        if conv.coords_agg == "mean":
            dpos /= n - 1
        moved = pos[:moving] + dpos
        pos = torch.cat([moved[:free], pos[free:]]) if free < n else moved
    return h, pos


@torch.no_grad()
def complete_forward(
    gnn: GNN,
    h: Tensor,
    pos: Tensor,
    edge_feat: Tensor,
    free: int,
    passes: int = 1,
    max_elements: int | None = None,
    per_goal: bool = False,
) -> tuple[Tensor | None, Tensor | None]:
    """:meth:`GNN.forward <ggik.nn.GNN.forward>` on R x B complete graphs of n nodes.

    Args:
        gnn: a GNN for which :func:`supports_complete_forward` holds.
        h: (R, B, n, in_channels) node features: R replicas of B graphs (graph (r, b) uses
            goal b's edge features).
        pos: (R, B, n, 3) or (B, n, 3) (the same for every replica) positions.
        edge_feat: (B, n, n - 1, edge_channels) features of edge t <- ``source_slots(n)[t,
            k]`` at [b, t, k].
        free: nodes 0..free-1 move; nodes free..n-1 are pinned (``fixed`` of the GNN), i.e.
            callers order the pinned nodes last. ``free = n``: none pinned.
        passes: run the GNN this many times, each from the positions the previous one
            returned (the decoder passes of :class:`~ggik.models.CVAE`; features restart from
            ``h`` every pass).
        max_elements: graphs are processed in chunks whose (edges x channels) tensors hold at
            most about this many elements (default :data:`MAX_ELEMENTS`).
        per_goal: every chunk holds replicas of one goal only, so a goal's numbers do not
            depend on the other goals of the batch: bit for bit what the goal alone gives
            (elementwise kernels round by an element's position in a tensor, and with
            several goals per chunk a goal's elements sit elsewhere). False: chunks may mix
            goals (fewer, larger chunks; equal up to rounding).
    Returns:
        (h_out (R, B, n, out_channels) or None, pos (R, B, n, 3) or None), as the GNN's
        forward returns them after the last pass.
    """
    R, B, n = h.shape[:3]
    if n < 2:
        raise ValueError(f"complete_forward needs graphs of at least 2 nodes, got {n}")
    if pos.ndim == 3:
        pos = pos.unsqueeze(0).expand(R, B, n, 3)
    Fh = gnn.hidden_channels
    index = source_slots(n, h.device).view(-1)
    weights = [_Weights(conv) for conv in gnn.convs]
    edge_terms = _edge_terms(gnn, edge_feat.to(h.dtype))
    per_graph = n * (n - 1) * Fh
    graphs = max(1, (max_elements or MAX_ELEMENTS) // per_graph)
    if per_goal:  # goal by goal, blocks of its replicas
        step = min(R, graphs)
        chunks = [(r, min(R, r + step), b, b + 1) for b in range(B) for r in range(0, R, step)]
    elif graphs >= B:  # whole replicas per chunk
        chunks = [(r, min(R, r + graphs // B), 0, B) for r in range(0, R, graphs // B)]
    else:  # one replica, a block of goals
        chunks = [(r, r + 1, b, min(B, b + graphs)) for r in range(R) for b in range(0, B, graphs)]
    outs_h, outs_pos = [], []
    for r0, r1, b0, b1 in chunks:
        goals = b1 - b0
        G = (r1 - r0) * goals
        terms = [None if t is None else t[:, :, b0:b1] for t in edge_terms]
        # contiguous: a layer's kernels then see plain (n, G, C) blocks (replicas of the same
        # positions are a stride-0 view until copied, and gathers from one are slow)
        x0 = gnn.embed(h[r0:r1, b0:b1]).permute(2, 0, 1, 3).reshape(n, G, Fh).contiguous()
        p = pos[r0:r1, b0:b1].permute(2, 0, 1, 3).reshape(n, G, 3).contiguous()
        for _ in range(passes):
            x = x0
            for w, term in zip(weights, terms, strict=True):
                x, p = _layer(w, x, p, index, term, goals, free)
        if gnn.head is not None:
            x = gnn.norm_out(x) if gnn.norm_out is not None else x
            outs_h.append(gnn.head(x).view(n, r1 - r0, goals, -1).permute(1, 2, 0, 3))
        outs_pos.append(p.view(n, r1 - r0, goals, 3).permute(1, 2, 0, 3))

    def join(parts):
        if per_goal:  # goal by goal: the replica blocks of each goal, then the goals
            per = len(parts) // B
            return torch.cat([torch.cat(parts[i * per : (i + 1) * per], 0) for i in range(B)], 1)
        # chunks tile (R, B) replica by replica: blocks of goals first, then whole replicas
        if graphs >= B:
            return torch.cat(parts, 0)
        per = len(parts) // R
        return torch.cat([torch.cat(parts[i * per : (i + 1) * per], 1) for i in range(R)], 0)

    h_out = join(outs_h) if gnn.head is not None else None
    pos_out = join(outs_pos) if gnn.pos_out else None
    return h_out, pos_out
