"""The GGIK conditional VAE: three GNNs (encoder, prior, decoder) over distance-geometric graphs."""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.data import Batch, Data
from torch_geometric.utils import scatter

from .._checks import check_bool, check_int
from ..nn import GNN
from ..nn.complete import complete_forward, source_slots, supports_complete_forward
from . import options as _options
from .options import MIXTURES

__all__ = ["CVAE", "PAPER_CONFIG", "MIXTURES"]

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)

#: the paper's model and objective (Limoyo, Maric et al.): ``CVAE(**PAPER_CONFIG)``. Its size
#: (5 GNN layers of width 128, L = 16, K = 16), a decoder that moves every node, and the
#: original implementation's objective: per graph Σ_known ‖p̂ − p‖² + 10 Σ_unknown ‖p̂ − p‖²
#: plus the KL (β = 1, no free bits, no pose term), i.e. ``anchor_weight`` 0.1 and
#: ``recon_sigma`` = 1/√20 ≈ 0.224 m (½ / σ² = 10). The newer options are at the values of
#: the paper's model. ``conf/model/paper.yaml`` states the same (tested).
PAPER_CONFIG: dict = {
    "hidden_channels": 128,
    "num_layers": 5,
    "latent_channels": 16,
    "num_components": 16,
    "free_bits": 0.0,
    "anchor_weight": 0.1,
    "fix_anchors": False,
    "pose_weight": 0.0,
    "mixture": "node",
    "recon_sigma": 1.0 / math.sqrt(20.0),
    "decoder_passes": 1,
}

# Sampling decodes the replicas in as few passes as fit this many elements per (edges, hidden)
# buffer, in chunks of whole replicas (identical results: replicas never exchange messages).
# On CPU 2M floats (8 MB) keeps every buffer below glibc's largest mmap threshold (32 MB), so
# no pass page-faults fresh memory: 100 goals x 32 samples run 2-2.5x faster than in one pass
# unless the malloc settings of ggik._numerics.tune_malloc are active (then it is a wash).
_DECODE_BUFFER_ELEMENTS = {"cpu": 1 << 21}
_DECODE_BUFFER_ELEMENTS_OTHER = 1 << 26  # accelerators: fewer, larger launches
# The prior runs once per goal, on all goals at once: dense, goals share its tensors and a
# goal's numbers would round by its place in the batch (goal by goal it is slower than the
# edge list), so sampling runs it on the edge list. True: dense (benchmarks/sampling.py).
DENSE_PRIOR = False


class _Graph:
    """The tensors a CVAE reads from one ``Data``/``Batch``, checked once at the boundary."""

    __slots__ = ("h", "pos", "edge_index", "edge_feat", "batch", "ptr", "num_graphs", "known")

    def __init__(self, graph, role: str, node_channels: int, edge_channels: int, dtype):
        if not isinstance(graph, (Data, Batch)):
            raise ValueError(f"{role} must be a torch_geometric Data or Batch, got {type(graph)}")
        for name in ("pos", "h", "edge_index", "edge_attr", "known_edge"):
            if getattr(graph, name, None) is None:
                raise ValueError(f"{role} graph has no {name!r} field")
        pos, h, edge_attr = graph.pos, graph.h, graph.edge_attr
        N = pos.size(0)
        if pos.dim() != 2 or pos.size(1) != 3:
            raise ValueError(f"{role}.pos must be (N, 3), got {tuple(pos.shape)}")
        if pos.dtype != dtype:
            raise ValueError(f"{role}.pos is {pos.dtype} but the model is {dtype}")
        if h.shape != (N, node_channels):
            raise ValueError(f"{role}.h must be ({N}, {node_channels}), got {tuple(h.shape)}")
        if edge_attr.dim() == 1:
            edge_attr = edge_attr.unsqueeze(-1)
        E = graph.edge_index.size(1)
        if edge_attr.size(0) != E or edge_attr.size(1) + 1 != edge_channels:
            raise ValueError(
                f"{role}.edge_attr must be ({E}, {edge_channels - 1}) (the model adds the "
                f"known-edge flag as channel {edge_channels}), got {tuple(edge_attr.shape)}"
            )
        self.h = h.to(dtype)
        self.pos = pos
        self.edge_index = graph.edge_index
        # Models see [edge_attr, known_edge]: a known length of 0 must differ from an unknown.
        known_edge = graph.known_edge.to(dtype)[:, None]
        self.edge_feat = torch.cat([edge_attr.to(dtype), known_edge], -1)
        if isinstance(graph, Batch):
            self.batch, self.ptr, self.num_graphs = graph.batch, graph.ptr, graph.num_graphs
        else:
            self.batch = torch.zeros(N, dtype=torch.long, device=pos.device)
            self.ptr = torch.tensor([0, N], device=pos.device)
            self.num_graphs = 1
        self.known = getattr(graph, "known_node", None)

    @property
    def num_nodes(self) -> int:
        return self.pos.size(0)


class _Complete:
    """A partial-graph batch that :func:`ggik.nn.complete.complete_forward` can run: B copies
    of one complete graph of n nodes in :mod:`ggik.graph`'s edge order, with the same known
    nodes in every graph. Nodes are reordered free first, pinned (known) last."""

    __slots__ = ("B", "n", "free", "perm", "inverse", "edge_feat", "prior", "decoder")

    @classmethod
    def of(cls, cvae: CVAE, g: _Graph) -> _Complete | None:
        """The layout of ``g``, or None where the dense path does not apply (the sparse
        path then runs)."""
        prior = DENSE_PRIOR and supports_complete_forward(cvae.prior_net)
        decoder = supports_complete_forward(cvae.decoder)
        B, N = g.num_graphs, g.num_nodes
        if not (prior or decoder) or B == 0 or N % B or N // B < 2:
            return None
        n = N // B
        if not bool(((g.ptr[1:] - g.ptr[:-1]) == n).all()):
            return None
        device = g.pos.device
        slots = source_slots(n, device)
        targets = torch.arange(n, device=device).unsqueeze(1).expand(n, n - 1)
        one = torch.stack([slots.reshape(-1), targets.reshape(-1)])  # (2, n(n-1))
        offsets = (torch.arange(B, device=device) * n).view(1, B, 1)
        expected = (one.unsqueeze(1) + offsets).reshape(2, -1)
        if g.edge_index.shape != expected.shape or not torch.equal(g.edge_index, expected):
            return None
        self = cls()
        self.B, self.n, self.prior, self.decoder = B, n, prior, decoder
        if cvae.fix_anchors:
            if g.known is None:
                return None  # the edge-list decoder says what is missing
            known = g.known.view(B, n)
            if not bool((known == known[:1]).all()):
                self.decoder = False  # pinned nodes differ between graphs
            self.perm = torch.sort(known[0].to(torch.uint8), stable=True).indices
            self.free = int((~known[0]).sum())
        else:
            self.perm = torch.arange(n, device=device)
            self.free = n
        self.inverse = torch.argsort(self.perm)
        # edge features as a dense (B, n, n, C) table, reordered, back to (B, n, n - 1, C)
        C = g.edge_feat.shape[-1]
        table = g.edge_feat.new_zeros(B, n, n, C)
        table[:, targets, slots] = g.edge_feat.view(B, n, n - 1, C)
        table = table[:, self.perm][:, :, self.perm]
        self.edge_feat = table[:, targets, slots]
        return self

    def _nodes(self, x: Tensor) -> Tensor:
        """(..., B * n, C) node tensor -> (..., B, n, C) in the reordered node order."""
        return x.reshape(x.shape[:-2] + (self.B, self.n, x.shape[-1]))[..., self.perm, :]

    def _back(self, x: Tensor) -> Tensor:
        """(..., B, n, C) in the reordered order -> (..., B * n, C) in the graph's."""
        return x[..., self.inverse, :].reshape(x.shape[:-3] + (self.B * self.n, x.shape[-1]))

    def prior_out(self, prior_net, g: _Graph) -> Tensor:
        """The prior GNN's (N, out) output."""
        h, _ = complete_forward(
            prior_net, self._nodes(g.h).unsqueeze(0), self._nodes(g.pos), self.edge_feat, self.n
        )
        return self._back(h[0])

    def decode(self, cvae: CVAE, z: Tensor, g: _Graph, *, per_goal: bool) -> Tensor:
        """(S, N, 3) decoded positions of latents z (S, N, L), what ``_decode`` returns for
        every replica; ``per_goal``: see :func:`~ggik.nn.complete.complete_forward`."""
        x = torch.cat([z, g.h.expand(z.shape[0], -1, -1)], dim=-1)
        _, out = complete_forward(
            cvae.decoder,
            self._nodes(x),
            self._nodes(g.pos),
            self.edge_feat,
            self.free,
            passes=cvae.decoder_passes,
            per_goal=per_goal,
        )
        return self._back(out)


class CVAE(nn.Module):
    r"""Conditional VAE over distance-geometric graphs (GGIK, Limoyo, Maric et al.).

    With a complete graph :math:`G` (all positions known) and the partial graph
    :math:`\tilde G` of the same goal (anchors known, the rest at :math:`p_0`), and a latent
    :math:`z_i \in \mathbb{R}^{L}` per node:

    * encoder :math:`q(z_i \mid G) = \mathcal N(\mu_i, \operatorname{diag}\sigma_i^2)`, a
      :class:`~ggik.nn.GNN` on :math:`G`;
    * prior :math:`p(z_i \mid \tilde G) = \sum_k \pi_{ik}\,\mathcal N(\mu_{ik},
      \operatorname{diag}\sigma_{ik}^2)`, a GNN on :math:`\tilde G` (:math:`\pi` by softmax);
    * decoder :math:`p(p_i \mid \tilde G, z) = \mathcal N(\hat p_i, I)`, a GNN on
      :math:`\tilde G` with node features :math:`[z_i, h_i]`; :math:`\hat p` are its output
      positions.

    Scales are :math:`\mathrm{softplus}(\cdot) + ` ``min_scale``. Every GNN sees edge features
    ``[edge_attr, known_edge]``. With ``arch="egnn"`` positions enter only through EGNN's
    coordinate channel: latents, mixture parameters and the ELBO are E(3)-invariant and
    decoded positions E(3)-equivariant, exactly.

    **Loss** (:meth:`loss`, per batch of B graphs, all terms in nats):

    * ``recon`` = mean over graphs of :math:`\tfrac{1}{2\sigma^2} \sum_i w_i \lVert \hat p_i
      - p_i\rVert^2` (a per-graph sum over nodes and coordinates; :math:`w_i` =
      ``anchor_weight`` for the partial graph's known nodes, 1 for the rest; :math:`\sigma` =
      ``recon_sigma``), decoded from one :math:`z \sim q`;
    * ``kl`` = mean over graphs of the Monte Carlo estimate :math:`\frac1S \sum_s \log
      q(z^s \mid G) - \log p(z^s \mid \tilde G)` with ``kl_samples`` = S reparameterised
      draws (the first one is the decoded z): with ``mixture="node"`` the prior density is
      the product over nodes of their own mixtures, with ``"graph"`` the single mixture
      :math:`\sum_k \pi_k \prod_i \mathcal N(z_i; \mu_{ik}, \sigma_{ik}^2)` over the whole
      graph;
    * ``pose`` (only with ``pose_weight`` > 0) = mean over graphs of :math:`\tfrac12 \lVert
      t(\hat q) - t_{goal} \rVert^2`, the squared end-effector position error (metres) of the
      joint angles :math:`\hat q` recovered from the decoded positions
      (:func:`ggik.graph.joints_from_points`, differentiable) with the robot's FK: the error
      the samples are judged by, which weighs every point by how much it moves the end
      effector (see :func:`pose_term`);
    * ``loss`` = ``recon`` + ``beta`` * KL term (+ ``pose_weight`` * ``pose``), where the KL
      term is ``kl``, or with ``free_bits`` = :math:`\lambda > 0`, :math:`\max(\bar{KL},
      \lambda)` times the mean node count, :math:`\bar{KL}` being the KL per node averaged
      over the batch;
    * ``elbo`` = :math:`-\frac1B\sum_g \big[\tfrac{1}{2\sigma^2} \sum_{i \in g} \lVert \hat
      p_i - p_i \rVert^2 + 3 N_g (\tfrac12\log 2\pi + \log\sigma) + \widehat{KL}_g\big]`:
      the single-sample estimate of the evidence lower bound per graph under the Gaussian
      likelihood of standard deviation :math:`\sigma` (1 m in the paper), constants included,
      unweighted (independent of ``beta``, ``free_bits``, ``anchor_weight``).

    Args:
        arch (str): layer name in :data:`ggik.nn.LAYERS`. (default: ``"egnn"``)
        hidden_channels (int): width of every GNN layer. (default: 32)
        num_layers (int): layers per GNN. (default: 3)
        latent_channels (int): L, the latent width per node. (default: 16)
        num_components (int): K, mixture components of the prior. (default: 16)
        node_channels (int): width of the graphs' ``h``. (default: 4)
        edge_channels (int): model edge features, ``edge_attr`` plus the known flag.
            (default: 2)
        layer_options (dict, optional): options of every layer (see
            :func:`ggik.nn.layer_options`). (default: ``None``)
        kl_samples (int): S, Monte Carlo samples of the KL estimate. (default: 1)
        beta (float): weight of the KL term in ``loss``. (default: 1.0)
        free_bits (float): :math:`\lambda`, nats per node below which the KL is not
            penalised (0: off). (default: 0.25)
        anchor_weight (float): weight of the known nodes in ``recon``. (default: 1.0)
        min_scale (float): lower bound of every standard deviation. (default: 1e-4)
        fix_anchors (bool): the decoder keeps the partial graph's known nodes at their known
            positions after every layer (see :class:`~ggik.nn.GNN`'s ``fixed``), so only the
            unknown nodes move. (default: ``True``)
        decoder_layers (int, optional): layers of the decoder (``None``: ``num_layers``).
            (default: ``None``)
        pose_weight (float): weight of the ``pose`` term in ``loss`` (0: off; needs the
            robots, see :meth:`loss`). (default: 10.0)
        mixture (str): how a prior draw picks its mixture component: ``"node"``, each node
            its own (the paper's prior), or ``"graph"``, one component for all nodes of a
            graph, with weights pooled (mean of the nodes' logits) over the graph, so that a
            sample's nodes come from one mode, e.g. one branch of the IK solutions.
            (default: ``"graph"``)
        recon_sigma (float): :math:`\sigma`, the standard deviation in metres of the
            Gaussian likelihood of the decoded positions. (default: 1.0)
        decoder_passes (int): the decoder runs this many times with the same weights, each
            pass starting from the positions the previous one decoded. (default: 2)

    The defaults are the CPU training model, sized to learn in 16-19 minutes on 2 cores: 3
    EGNN layers of width 32, L = 16, K = 16, free bits 0.25, pinned anchors, the pose term
    with weight 10, one mixture component per graph and two weight-shared decoder passes
    (``conf/model/default.yaml`` states the same values; a test checks that they agree).
    :data:`PAPER_CONFIG` gives the paper's model and objective. ``cvae.config`` is a plain
    dict of these arguments: ``CVAE(**cvae.config)`` rebuilds the model.
    """

    def __init__(self, **options):
        super().__init__()
        # signature, defaults and checks: ggik.models.options.OPTIONS (the signature shown is
        # set below the class)
        settings = _options.resolve_options(options)
        for name, value in settings.items():
            setattr(self, name, value)
        L, K = self.latent_channels, self.num_components
        common = dict(
            arch=self.arch,
            hidden_channels=self.hidden_channels,
            num_layers=self.num_layers,
            edge_channels=self.edge_channels,  # edge_attr and the known flag
            layer_options=self.layer_options,
        )
        # the encoder and the prior output features only
        self.encoder = GNN(in_channels=self.node_channels, out_channels=2 * L, **common)
        self.prior_net = GNN(in_channels=self.node_channels, out_channels=K * (1 + 2 * L), **common)
        dec = dict(common, num_layers=self.decoder_layers or self.num_layers)
        self.decoder = GNN(in_channels=L + self.node_channels, pos_out=True, **dec)
        #: :meth:`sample` runs the prior and the decoder as dense tensors on batches of
        #: identical complete graphs (:mod:`ggik.nn.complete`; the same function up to
        #: rounding, several times faster); False: always the edge-list path.
        self.dense_sampling = True

    @property
    def config(self) -> dict:
        """The constructor arguments as a plain dict: ``CVAE(**cvae.config)`` rebuilds."""
        config = {o.name: getattr(self, o.name) for o in _options.OPTIONS}
        config["layer_options"] = dict(self.layer_options)
        return config

    def reset_parameters(self) -> None:
        for gnn in (self.encoder, self.prior_net, self.decoder):
            gnn.reset_parameters()

    # -- the three networks ------------------------------------------------------------------

    def _unpack(self, graph, role: str) -> _Graph:
        dtype = self.encoder.embed.weight.dtype
        return _Graph(graph, role, self.node_channels, self.edge_channels, dtype)

    def _scale(self, raw: Tensor, copy: bool = False) -> Tensor:
        # raw is a strided slice of the head's output. softplus of a contiguous copy is ~10x
        # faster, but vectorised kernels round by an element's position in the tensor, and
        # with ``batch_invariant`` a batch of goals samples exactly what each goal alone
        # does: so training and sampling without it (``copy``) take the copy.
        if copy or (self.training and torch.is_grad_enabled()):
            raw = raw.contiguous()
        return F.softplus(raw) + self.min_scale

    @staticmethod
    def _at_least_float32(x: Tensor) -> Tensor:
        # Under autocast the heads return bf16/fp16; densities and scales need float32.
        return x.to(torch.promote_types(x.dtype, torch.float32))

    def _posterior(self, g: _Graph) -> tuple[Tensor, Tensor]:
        out, _ = self.encoder(g.h, g.pos, g.edge_index, g.edge_feat, g.batch)
        mu, raw = self._at_least_float32(out).chunk(2, dim=-1)
        return mu, self._scale(raw)

    def _prior(
        self, g: _Graph, dense: _Complete | None = None, copy: bool = False
    ) -> tuple[Tensor, Tensor, Tensor]:
        if dense is not None and dense.prior:
            out = dense.prior_out(self.prior_net, g)
        else:
            out, _ = self.prior_net(g.h, g.pos, g.edge_index, g.edge_feat, g.batch)
        out = self._at_least_float32(out)
        K, L = self.num_components, self.latent_channels
        logits, rest = out.split([K, 2 * K * L], dim=-1)
        mu, raw = rest.view(-1, K, 2 * L).chunk(2, dim=-1)
        if self.mixture == "graph":
            # one set of weights per graph (mean of its nodes' logits), repeated on its nodes
            pooled = scatter(logits, g.batch, dim=0, dim_size=g.num_graphs, reduce="mean")
            logits = pooled[g.batch]
        return logits.log_softmax(dim=-1), mu, self._scale(raw, copy)

    def _decode(self, z: Tensor, g: _Graph, replicas: int = 1) -> Tensor:
        h, pos, edge_feat = g.h, g.pos, g.edge_feat
        edge_index, batch = g.edge_index, g.batch
        fixed = None
        if self.fix_anchors:
            if g.known is None:
                raise ValueError("partial graph has no 'known_node' field (fix_anchors=True)")
            fixed = g.known.repeat(replicas)
        if replicas > 1:
            # Disjoint copies of the whole batch: copy r's nodes are offset by r * (nodes in
            # the batch), not by a per-graph count.
            N = g.num_nodes
            offsets = torch.arange(replicas, device=pos.device)
            edge_index = (edge_index.unsqueeze(1) + (offsets * N).view(1, -1, 1)).view(2, -1)
            batch = (batch.unsqueeze(0) + (offsets * g.num_graphs).view(-1, 1)).view(-1)
            h, pos = h.repeat(replicas, 1), pos.repeat(replicas, 1)
            edge_feat = edge_feat.repeat(replicas, 1)
        x = torch.cat([z, h], dim=-1)
        for _ in range(self.decoder_passes):
            # later passes refine the previous pass's positions with the same weights
            _, pos = self.decoder(x, pos, edge_index, edge_feat, batch, fixed=fixed)
        return pos

    def posterior(self, full: Data | Batch) -> tuple[Tensor, Tensor]:
        """q(z | G): ``(mu, sigma)``, each (N, latent_channels), for a complete graph (batch)."""
        return self._posterior(self._unpack(full, "full"))

    def prior(self, partial: Data | Batch) -> tuple[Tensor, Tensor, Tensor]:
        """p(z | G~): ``(log_pi (N, K), mu (N, K, L), sigma (N, K, L))`` for a partial graph."""
        return self._prior(self._unpack(partial, "partial"))

    def decode(self, z: Tensor, partial: Data | Batch) -> Tensor:
        """Decoded positions (N, 3) in the partial graph's frame for latents z (N, L)."""
        g = self._unpack(partial, "partial")
        if z.shape != (g.num_nodes, self.latent_channels):
            raise ValueError(
                f"z must be ({g.num_nodes}, {self.latent_channels}), got {tuple(z.shape)}"
            )
        return self._decode(z, g)

    # -- training ----------------------------------------------------------------------------

    def _kl(self, g: _Graph, mu_q, sigma_q, log_pi, mu_p, sigma_p, eps) -> tuple[Tensor, Tensor]:
        """Monte Carlo KL per graph. eps (S, N, L) -> z (S, N, L), KL (B,)."""
        z = mu_q + sigma_q * eps
        log_q = (-0.5 * eps.square() - sigma_q.log() - _HALF_LOG_2PI).sum(-1)  # (S, N)
        u = (z.unsqueeze(-2) - mu_p) / sigma_p  # (S, N, K, L)
        log_comp = (-0.5 * u.square() - sigma_p.log() - _HALF_LOG_2PI).sum(-1)  # (S, N, K)
        B = g.num_graphs
        if self.mixture == "graph":
            # p(z) = sum_k pi_k prod_i N(z_i; mu_ik, sigma_ik): components over whole graphs
            log_comp = scatter(log_comp, g.batch, dim=1, dim_size=B, reduce="sum")  # (S, B, K)
            log_pi = log_pi[g.ptr[:-1]]  # (B, K), the same on every node of a graph
            log_p = torch.logsumexp(log_pi + log_comp, dim=-1)  # (S, B)
            log_q = scatter(log_q, g.batch, dim=1, dim_size=B, reduce="sum")
            return z, (log_q - log_p).mean(0)
        log_p = torch.logsumexp(log_pi + log_comp, dim=-1)  # (S, N)
        kl_node = (log_q - log_p).mean(0)
        return z, scatter(kl_node, g.batch, dim=0, dim_size=B, reduce="sum")

    def loss(
        self,
        full: Batch | Data,
        partial: Batch | Data,
        generator: torch.Generator | None = None,
        robots=None,
    ) -> dict[str, Tensor]:
        """Training objective for complete graphs ``full`` and the partial graphs ``partial``
        of the same problems in the same order.

        Returns scalars ``loss`` (to minimise), ``recon``, ``kl``, ``elbo`` and, with
        ``pose_weight`` > 0, ``pose``, as defined in the class docstring. ``generator`` draws
        the reparameterisation noise. ``robots`` (a Robot, a list of Robots or a dict by name)
        must hold the robot of every graph (matched by ``robot_name``) when ``pose_weight``
        > 0.
        """
        gf = self._unpack(full, "full")
        gp = self._unpack(partial, "partial")
        if gf.num_nodes != gp.num_nodes or gf.num_graphs != gp.num_graphs:
            raise ValueError(
                f"full ({gf.num_graphs} graphs, {gf.num_nodes} nodes) and partial "
                f"({gp.num_graphs} graphs, {gp.num_nodes} nodes) must hold the same problems"
            )
        if gp.known is None:
            raise ValueError("partial graph has no 'known_node' field")
        N, B = gf.num_nodes, gf.num_graphs
        mu_q, sigma_q = self._posterior(gf)
        log_pi, mu_p, sigma_p = self._prior(gp)
        eps = torch.randn(
            (self.kl_samples, N, self.latent_channels),
            generator=generator,
            device=mu_q.device,
            dtype=mu_q.dtype,
        )
        z, kl_graph = self._kl(gp, mu_q, sigma_q, log_pi, mu_p, sigma_p, eps)
        pos_hat = self._decode(z[0], gp)

        sq_err = (pos_hat - gf.pos).square().sum(-1)  # (N,)
        sse = scatter(sq_err, gf.batch, dim=0, dim_size=B, reduce="sum")
        weighted = sse
        if self.anchor_weight != 1.0:  # anchor_weight on the known nodes, 1 elsewhere
            weight = torch.where(gp.known, self.anchor_weight, 1.0).to(pos_hat.dtype)
            weighted = scatter(weight * sq_err, gf.batch, dim=0, dim_size=B, reduce="sum")
        log_sigma = sse.new_tensor(math.log(self.recon_sigma))
        inv_var = torch.exp(-2.0 * log_sigma)
        nodes_per_graph = N / B
        recon = 0.5 * inv_var * weighted.mean()
        kl = kl_graph.mean()
        if self.free_bits > 0.0:
            kl_term = (kl_graph.sum() / N).clamp_min(self.free_bits) * nodes_per_graph
        else:
            kl_term = kl
        elbo = -(
            0.5 * inv_var * sse.mean() + 3 * nodes_per_graph * (_HALF_LOG_2PI + log_sigma) + kl
        )
        loss = recon + self.beta * kl_term
        out = {"recon": recon, "kl": kl, "elbo": elbo}
        if self.pose_weight > 0.0:
            out["pose"] = pose_term(pos_hat, full, robots)
            loss = loss + self.pose_weight * out["pose"]
        return {"loss": loss, **out}

    def forward(self, full: Batch | Data, partial: Batch | Data, generator=None, robots=None):
        """Same as :meth:`loss`."""
        return self.loss(full, partial, generator, robots)

    # -- inference ---------------------------------------------------------------------------

    @torch.no_grad()
    def sample(
        self,
        partial: Batch | Data,
        num_samples: int,
        generator: torch.Generator | None = None,
        batch_invariant: bool = False,
    ) -> Tensor:
        """Draw ``num_samples`` completions of every partial graph of the batch.

        The prior runs once per goal; the decoder then runs on ``num_samples`` disjoint copies
        of the whole batch at once. The noise of a node depends only on the generator's state,
        the sample index and the node's index within its own graph, so for a batch of B goals
        the result equals B separate calls with the generator reset to the same state (common
        random numbers across goals), up to floating-point rounding. Runs without autograd;
        call ``eval()`` first if dropout is on.

        A batch of one robot's partial graphs (identical complete graphs) runs the decoder as
        dense tensors (:func:`ggik.nn.complete.complete_forward`, selected by
        ``dense_sampling``): the same function of the same weights, up to floating-point
        rounding (sums in another order), without edge lists. Other batches, and EGNN-free
        models, take the edge-list path; the prior always does (see ``DENSE_PRIOR``).

        Args:
            partial: the partial graphs.
            num_samples: S, completions per graph.
            generator: draws the noise.
            batch_invariant: on the dense path, decode goal by goal, and take the prior's
                scales from the strided kernel, so that a goal's samples are bit for bit what
                it gets alone (elementwise kernels round an element by its place in a tensor);
                slower with few samples per goal (1.75x at 8, 2.7x at 2,
                ``benchmarks/sampling.py``). False (the default): chunks may hold several
                goals and the scales come from a contiguous copy (~10x faster softplus), and
                a goal's samples equal what it gets alone up to rounding (a few 1e-6 m in
                float32).

        Returns:
            (num_samples, N, 3) decoded positions in the partial graph's frame (F0), for all N
            nodes of the batch.
        """
        check_int("num_samples", num_samples)
        check_bool("batch_invariant", batch_invariant)
        g = self._unpack(partial, "partial")
        S, N, L = num_samples, g.num_nodes, self.latent_channels
        dense = _Complete.of(self, g) if self.dense_sampling else None
        # the prior's scales: bit for bit batch-invariant from the strided kernel only
        log_pi, mu, sigma = self._prior(g, dense, copy=not batch_invariant)

        # One draw per node index of the largest graph, in index order: graph b's nodes read
        # the first N_b draws whatever the other graphs are. The last channel picks the
        # mixture component (through the normal CDF, so it is uniform on (0, 1)).
        local = torch.arange(N, device=g.pos.device) - g.ptr[g.batch]
        n_max = int((g.ptr[1:] - g.ptr[:-1]).max())
        noise = torch.stack(
            [
                torch.randn(S, L + 1, generator=generator, device=mu.device, dtype=mu.dtype)
                for _ in range(n_max)
            ]
        )[local]  # (N, S, L + 1)
        eps, u = noise[..., :L], torch.special.ndtr(noise[..., L])
        if self.mixture == "graph":
            u = u[g.ptr[:-1]][g.batch]  # one component per graph and sample: its first node's
        cdf = log_pi.exp().cumsum(-1)
        comp = torch.searchsorted(cdf, u.contiguous()).clamp_max(self.num_components - 1)
        idx = comp.unsqueeze(-1).expand(N, S, L)
        z = mu.gather(1, idx) + sigma.gather(1, idx) * eps  # (N, S, L)
        z = z.transpose(0, 1)  # (S, N, L)
        if dense is not None and dense.decoder:
            return dense.decode(self, z, g, per_goal=batch_invariant)

        budget = _DECODE_BUFFER_ELEMENTS.get(g.pos.device.type, _DECODE_BUFFER_ELEMENTS_OTHER)
        per_pass = max(1, budget // max(1, g.edge_index.size(1) * self.hidden_channels))
        out = []
        for chunk in z.split(per_pass):
            out.append(self._decode(chunk.reshape(-1, L), g, replicas=chunk.size(0)))
        return torch.cat(out).view(S, N, 3)

    def extra_repr(self) -> str:
        return (
            f"arch={self.arch!r}, hidden_channels={self.hidden_channels}, "
            f"num_layers={self.num_layers}, latent_channels={self.latent_channels}, "
            f"num_components={self.num_components}, kl_samples={self.kl_samples}"
        )


def _robot_table(robots) -> dict:
    from ..robots import Robot

    if isinstance(robots, Robot):
        return {robots.name: robots}
    if isinstance(robots, Mapping):
        return robots  # as it is: a lookup may find robots it does not list
    if isinstance(robots, (list, tuple)):
        return {r.name: r for r in robots}
    raise ValueError(
        "pose_weight > 0: loss() needs robots= (a Robot, a list of Robots or a dict by name) "
        f"for the pose term, got {type(robots).__name__}"
    )


def pose_term(decoded: Tensor, full: Data | Batch, robots) -> Tensor:
    r"""Mean over graphs of :math:`\tfrac12 \lVert t(\hat q) - t_{goal} \rVert^2`, with
    :math:`\hat q` = ``joints_from_points`` of the decoded positions (N, 3) of ``full``'s
    graphs and :math:`t` the end-effector position of the robot's FK; differentiable in
    ``decoded``. ``full`` supplies the graph layout, ``T_goal`` and ``robot_name``; ``robots``
    the robots."""
    from ..graph import joints_from_points

    table = _robot_table(robots)
    names = full.robot_name
    names = [names] if isinstance(names, str) else list(names)
    ptr = full.ptr if isinstance(full, Batch) else torch.tensor([0, full.num_nodes])
    T_goal = full.T_goal.view(-1, 4, 4)
    dtype = torch.promote_types(decoded.dtype, torch.float32)
    total = decoded.new_zeros((), dtype=dtype)
    for name in dict.fromkeys(names):
        robot = table.get(name)
        if robot is None:
            raise ValueError(f"pose term: no robot named {name!r} among {sorted(table)}")
        graphs = torch.tensor([i for i, n in enumerate(names) if n == name], device=ptr.device)
        count = int(ptr[graphs[0] + 1] - ptr[graphs[0]])
        nodes = (ptr[graphs].unsqueeze(1) + torch.arange(count, device=ptr.device)).view(-1)
        pos = decoded[nodes.to(decoded.device)].to(dtype).view(len(graphs), count, 3)
        goal = T_goal[graphs.to(T_goal.device)].to(device=pos.device, dtype=dtype)
        if robot.A_R.device != pos.device:
            robot = robot.to(pos.device)  # fk and recovery run in pos's dtype by themselves
        q = joints_from_points(robot, pos, goal, validate=False)
        T = robot.fk(q)
        total = total + (T[:, :3, 3] - goal[:, :3, 3]).square().sum()
    return 0.5 * total / len(names)


CVAE.__init__.__signature__ = _options.signature()
