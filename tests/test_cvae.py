"""The CVAE: loss terms against an independent oracle, exact E(3) equivariance of the whole EGNN
model, batched sampling = one goal at a time, config round trips, bad input."""

from __future__ import annotations

import json
import math

import pytest
import torch
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal
from torch.testing import assert_close
from torch_geometric.data import Batch
from torch_geometric.utils import scatter

import ggik
import ggik.models.cvae as cvae_module
from ggik.graph import concat_batches, problem_graphs
from ggik.models import CVAE, PAPER_CONFIG
from ggik.testing import assert_equivariant, random_batch

ARCHS = ["egnn", "sage", "gat", "gcn", "mpnn"]
SIZES = (9, 7, 8)  # mixed graph sizes in one batch


pytestmark = pytest.mark.usefixtures("one_thread")  # tiny graphs (see conftest.py)


# The plain ELBO of a one-pass decoder with the paper's per-node prior, whose terms these
# tests compute by hand; the tests of the other options (free bits, pinned anchors, the pose
# term, graph mixture, decoder passes) switch them on one by one.
PLAIN = dict(free_bits=0.0, fix_anchors=False, pose_weight=0.0, mixture="node", decoder_passes=1)


def small_cvae(arch: str = "egnn", seed: int = 0, **options) -> CVAE:
    torch.manual_seed(seed)
    kwargs = dict(hidden_channels=8, num_layers=2, latent_channels=3, num_components=4, **PLAIN)
    kwargs.update(options)
    return CVAE(arch=arch, **kwargs).double()


def toy(sizes=SIZES, seed=0, dtype=torch.float64):
    return random_batch(sizes, generator=torch.Generator().manual_seed(seed), dtype=dtype)


def gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def with_pos(graph, pos):
    moved = graph.clone()
    moved.pos = pos
    return moved


def robot_batch(dtype=torch.float64):
    """A mixed Panda (7 joints, N = 18) + UR10 (6 joints, N = 16) batch from ggik.graph."""
    fulls, partials = [], []
    for name, count in (("panda", 2), ("ur10", 3)):
        robot = ggik.load_robot(name).to(dtype)
        q = robot.sample(count, generator=gen(1)).to(dtype)
        full, partial = problem_graphs(robot, q)
        fulls.append(full)
        partials.append(partial)
    return concat_batches(fulls), concat_batches(partials)


def kl_draws(model, full, partial, S: int, seed: int):
    """What the loss draws its S-sample KL estimate from: the reparameterisation noise
    eps (S, N, L) of ``gen(seed)``, the posterior (mu, sigma) and the prior (log_pi, mu,
    sigma) of the batch."""
    N, L = full.num_nodes, model.latent_channels
    eps = torch.randn((S, N, L), generator=gen(seed), dtype=torch.float64)
    return eps, *model.posterior(full), *model.prior(partial)


# -- the loss ---------------------------------------------------------------------------------


@pytest.mark.parametrize("arch", ARCHS)
def test_loss_terms_and_every_parameter_trains(arch):
    model = small_cvae(arch)
    full, partial, _, _ = toy()
    out = model.loss(full, partial, generator=gen())
    assert set(out) == {"loss", "recon", "kl", "elbo"}
    for key, value in out.items():
        assert value.dim() == 0 and torch.isfinite(value), key
    assert out["recon"] > 0
    out["loss"].backward()
    missing = [n for n, p in model.named_parameters() if p.grad is None or not p.grad.any()]
    assert not missing, f"parameters without gradient (DDP would fail): {missing}"


@pytest.mark.parametrize("arch", ["egnn", "gat"])
def test_loss_matches_an_independent_oracle(arch):
    S, beta, anchor_weight = 3, 0.7, 2.5
    model = small_cvae(arch, kl_samples=S, beta=beta, anchor_weight=anchor_weight)
    full, partial, _, _ = toy()
    out = model.loss(full, partial, generator=gen(4))

    # recompute every term from the three networks with torch.distributions
    B = full.num_graphs
    eps, mu_q, sigma_q, log_pi, mu_p, sigma_p = kl_draws(model, full, partial, S, 4)
    z = mu_q + sigma_q * eps
    log_q = Independent(Normal(mu_q, sigma_q), 1).log_prob(z)
    mixture = MixtureSameFamily(Categorical(logits=log_pi), Independent(Normal(mu_p, sigma_p), 1))
    kl = scatter((log_q - mixture.log_prob(z)).mean(0), full.batch, dim_size=B, reduce="sum")
    pos_hat = model.decode(z[0], partial)
    log_lik = Normal(pos_hat, torch.ones_like(pos_hat)).log_prob(full.pos).sum(-1)
    log_lik = scatter(log_lik, full.batch, dim_size=B, reduce="sum")
    weight = torch.where(partial.known_node, anchor_weight, 1.0)
    sse = (pos_hat - full.pos).square().sum(-1)
    recon = 0.5 * scatter(weight * sse, full.batch, dim_size=B, reduce="sum")

    assert_close(out["kl"], kl.mean())
    assert_close(out["recon"], recon.mean())
    assert_close(out["elbo"], (log_lik - kl).mean())
    assert_close(out["loss"], recon.mean() + beta * kl.mean())


def test_paper_objective_is_known_plus_ten_times_unknown_squared_errors():
    """CVAE(**PAPER_CONFIG)'s loss per graph: sum_known |p^ - p|^2 + 10 sum_unknown |p^ - p|^2
    + KL, as the original implementation trains (no 1/2, beta 1, no free bits)."""
    config = {k: v for k, v in PAPER_CONFIG.items() if k not in ("hidden_channels", "num_layers")}
    model = small_cvae(**config)
    full, partial, _, _ = toy()
    out = model.loss(full, partial, generator=gen(2))
    eps = torch.randn((1, full.num_nodes, model.latent_channels), generator=gen(2),
                      dtype=torch.float64)  # fmt: skip
    mu_q, sigma_q = model.posterior(full)
    pos_hat = model.decode(mu_q + sigma_q * eps[0], partial)
    sse = (pos_hat - full.pos).square().sum(-1)
    weight = torch.where(partial.known_node, 1.0, 10.0)
    B = full.num_graphs
    recon = scatter(weight * sse, full.batch, dim_size=B, reduce="sum").mean()
    assert_close(out["recon"], recon)
    assert_close(out["loss"], recon + out["kl"])


def test_loss_options():
    full, partial, _, _ = toy()
    base = small_cvae().loss(full, partial, generator=gen())
    assert_close(base["loss"], base["recon"] + base["kl"])

    out = small_cvae(beta=0.0).loss(full, partial, generator=gen())
    assert_close(out["loss"], out["recon"])
    assert_close(out["kl"], base["kl"])

    out = small_cvae(free_bits=1e3).loss(full, partial, generator=gen())
    assert_close(out["loss"], out["recon"] + 1e3 * full.num_nodes / full.num_graphs)
    assert_close(out["kl"], base["kl"])

    out = small_cvae(anchor_weight=0.0).loss(full, partial, generator=gen())
    assert out["recon"] < base["recon"]
    assert_close(out["elbo"], base["elbo"])  # the ELBO is unweighted

    out = small_cvae(kl_samples=8).loss(full, partial, generator=gen())
    assert not torch.allclose(out["kl"], base["kl"])

    out = small_cvae(min_scale=0.5).loss(full, partial, generator=gen())
    assert not torch.allclose(out["kl"], base["kl"])


def test_bad_options_raise():
    with pytest.raises(ValueError, match=r"^CVAE: unknown option\(s\) \['bogus'\]; known: \["):
        CVAE(bogus=1)
    with pytest.raises(TypeError):
        CVAE("egnn")  # keyword-only, as the signature shows
    with pytest.raises(ValueError, match="unknown layer 'transformer'"):
        CVAE(arch="transformer")
    with pytest.raises(ValueError, match="unknown option"):
        CVAE(arch="egnn", layer_options={"heads": 2})
    for option, value in (
        ("kl_samples", 0),
        ("beta", -1.0),
        ("free_bits", "1"),
        ("hidden_channels", 0),
        ("anchor_weight", float("nan")),
    ):
        with pytest.raises(ValueError, match=option):
            CVAE(**{option: value})


def test_bad_inputs_raise():
    model = small_cvae()
    full, partial, fulls, partials = toy()
    with pytest.raises(ValueError, match="same problems"):
        model.loss(full, Batch.from_data_list(partials[:2]))
    with pytest.raises(ValueError, match="float32"):
        model.loss(*toy(dtype=torch.float32)[:2])
    with pytest.raises(ValueError, match="num_samples"):
        model.sample(partial, 0)
    with pytest.raises(ValueError, match="z must be"):
        model.decode(torch.zeros(3, 3, dtype=torch.float64), partial)
    bad = partial.clone()
    bad.h = bad.h[:, :3]
    with pytest.raises(ValueError, match=r"partial\.h"):
        model.sample(bad, 2)
    bad = partial.clone()
    del bad.known_edge
    with pytest.raises(ValueError, match="known_edge"):
        model.sample(bad, 2)
    with pytest.raises(ValueError, match="Data or Batch"):
        model.sample(partial.pos, 2)


# -- E(3) equivariance of the whole model -----------------------------------------------------

EGNN_OPTIONS = [
    {"coord_init_gain": 1.0},  # large coordinate steps, so the check has teeth
    {"coord_init_gain": 1.0, "tanh": True, "normalize": True, "coords_agg": "sum"},
]


def cvae_outputs(model, full, partial, z):
    """Everything the CVAE computes, as functions of the full and partial positions."""

    def fn(pos_full, pos_partial):
        f, p = with_pos(full, pos_full), with_pos(partial, pos_partial)
        mu_q, sigma_q = model.posterior(f)
        log_pi, mu_p, sigma_p = model.prior(p)
        out = model.loss(f, p, generator=gen(2))
        return {
            "mu_q": mu_q,
            "sigma_q": sigma_q,
            "log_pi": log_pi,
            "mu_p": mu_p,
            "sigma_p": sigma_p,
            **out,
            "decoded": model.decode(z, p),
            "samples": model.sample(p, 3, generator=gen(3)),
        }

    kinds = dict.fromkeys(["mu_q", "sigma_q", "log_pi", "mu_p", "sigma_p"], "invariant")
    kinds.update(dict.fromkeys(["loss", "recon", "kl", "elbo"], "invariant"))
    kinds.update(decoded="point", samples="point")
    return fn, kinds


@pytest.mark.parametrize("options", EGNN_OPTIONS)
def test_egnn_cvae_is_exactly_e3_equivariant(options):
    model = small_cvae("egnn", layer_options=options)
    full, partial, _, _ = toy()
    z = torch.randn(full.num_nodes, model.latent_channels, generator=gen(9), dtype=torch.float64)
    fn, kinds = cvae_outputs(model, full, partial, z)
    errors = assert_equivariant(fn, (full.pos, partial.pos), kinds, atol=1e-9, rtol=1e-9)
    assert set(errors) == set(kinds)


def test_egnn_cvae_on_robot_graphs_is_exactly_e3_equivariant():
    model = small_cvae("egnn", layer_options={"coord_init_gain": 1.0})
    full, partial = robot_batch()
    z = torch.randn(full.num_nodes, model.latent_channels, generator=gen(9), dtype=torch.float64)
    fn, kinds = cvae_outputs(model, full, partial, z)
    assert_equivariant(fn, (full.pos, partial.pos), kinds, atol=1e-9, rtol=1e-9, num_trials=2)


@pytest.mark.parametrize("arch", ["mpnn", "sage"])
def test_non_equivariant_archs_fail_the_same_check(arch):
    model = small_cvae(arch)
    full, partial, _, _ = toy()
    with pytest.raises(AssertionError, match=r"output \(point\).*FAIL"):
        assert_equivariant(
            lambda p: model.sample(with_pos(partial, p), 2, generator=gen()),
            partial.pos,
            "point",
            num_trials=1,
        )


# -- sampling -----------------------------------------------------------------------------------


@pytest.mark.parametrize("arch", ARCHS)
def test_sample_batch_equals_one_goal_at_a_time(arch):
    model = small_cvae(arch).eval()
    _, partial, _, partials = toy()
    S = 5
    samples = model.sample(partial, S, generator=gen(3))
    assert samples.shape == (S, partial.num_nodes, 3)
    for b, single in enumerate(partials):
        nodes = slice(int(partial.ptr[b]), int(partial.ptr[b + 1]))
        alone = model.sample(single, S, generator=gen(3))  # a Data, generator reset
        assert_close(samples[:, nodes], alone, rtol=1e-10, atol=1e-10)
    # samples differ from one another and do not just echo the input
    assert (samples[0] - samples[1]).abs().max() > 1e-6
    assert (samples - partial.pos).abs().max() > 1e-6


def test_sample_in_chunks_equals_one_pass(monkeypatch):
    model = small_cvae()
    _, partial, _, _ = toy()
    one_pass = model.sample(partial, 6, generator=gen(5))
    budget = 2 * partial.edge_index.size(1) * model.hidden_channels  # two replicas per pass
    monkeypatch.setitem(cvae_module._DECODE_BUFFER_ELEMENTS, "cpu", budget)
    chunked = model.sample(partial, 6, generator=gen(5))
    assert_close(chunked, one_pass, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("mixture", ["node", "graph"])
def test_sample_robot_batch_equals_one_goal_at_a_time(mixture):
    model = small_cvae("egnn", mixture=mixture).eval()
    _, partial = robot_batch()
    samples = model.sample(partial, 4, generator=gen(8))
    for b, single in enumerate(partial.to_data_list()):
        nodes = slice(int(partial.ptr[b]), int(partial.ptr[b + 1]))
        alone = model.sample(Batch.from_data_list([single]), 4, generator=gen(8))
        assert_close(samples[:, nodes], alone, rtol=1e-10, atol=1e-10)


def test_sample_runs_without_autograd_and_respects_the_default_rng():
    model = small_cvae()
    _, partial, _, _ = toy()
    torch.manual_seed(4)
    a = model.sample(partial, 2)
    torch.manual_seed(4)
    b = model.sample(partial, 2)
    assert not a.requires_grad
    assert torch.equal(a, b)


# -- robot graphs, config -----------------------------------------------------------------------


@pytest.mark.parametrize("arch", ARCHS)
def test_robot_batch_loss_and_float32(arch):
    torch.manual_seed(0)
    model = CVAE(arch=arch, hidden_channels=8, num_layers=2, **PLAIN)
    full, partial = robot_batch(torch.float32)
    out = model.loss(full, partial)
    assert all(torch.isfinite(v) for v in out.values())
    out["loss"].backward()
    assert model.sample(partial, 2).shape == (2, partial.num_nodes, 3)


def test_config_round_trip():
    model = small_cvae("gat", layer_options={"heads": 2}, beta=0.5)
    config = model.config
    assert json.loads(json.dumps(config)) == config  # plain types only
    torch.manual_seed(0)
    rebuilt = CVAE(**config).double()
    for (k, a), (_, b) in zip(
        model.state_dict().items(), rebuilt.state_dict().items(), strict=True
    ):
        assert torch.equal(a, b), k
    config["layer_options"]["heads"] = 4  # the returned dict is a copy
    assert model.config["layer_options"] == {"heads": 2}

    other = CVAE(**model.config).double()
    other.load_state_dict(model.state_dict())
    _, partial, _, _ = toy()
    assert torch.equal(other.sample(partial, 3, gen(1)), model.sample(partial, 3, gen(1)))
    assert "arch='gat'" in repr(model)


def test_every_option_is_documented_with_its_declared_default():
    """CVAE's signature and config come from ggik.models.options.OPTIONS; its docstring states
    every option once, with the declared default."""
    import ast
    import inspect
    import re

    from ggik.models.options import OPTIONS, option_defaults

    args = CVAE.__doc__.split("    Args:\n", 1)[1].split("\n\n", 1)[0]
    documented = dict(re.findall(r"^ {8}(\w+) \(.*?\(default: (.+?)\)\s*$", args, re.M | re.S))
    assert list(documented) == [o.name for o in OPTIONS]
    for o in OPTIONS:
        assert ast.literal_eval(documented[o.name].strip("`")) == o.default, o.name
    assert list(inspect.signature(CVAE).parameters) == [o.name for o in OPTIONS]
    assert CVAE().config == {**option_defaults(), "layer_options": {}}  # None: no options


def test_default_and_paper_models():
    default, paper = CVAE(), CVAE(**PAPER_CONFIG)
    # the CPU training model: 3 x 32 with free bits, pinned anchors and the pose term
    assert (default.hidden_channels, default.num_layers) == (32, 3)
    assert (default.free_bits, default.fix_anchors, default.pose_weight) == (0.25, True, 10.0)
    # the paper's: 5 x 128 and its plain ELBO
    assert (paper.hidden_channels, paper.num_layers) == (128, 5)
    assert (paper.free_bits, paper.fix_anchors, paper.pose_weight) == (0.0, False, 0.0)
    assert (paper.mixture, paper.decoder_passes) == ("node", 1)
    # the original implementation's reconstruction weights: 1 known, 10 unknown, no 1/2
    assert paper.anchor_weight == 0.1 and 0.5 / paper.recon_sigma**2 == pytest.approx(10.0)
    for model in (default, paper):
        assert (model.latent_channels, model.num_components) == (16, 16)
    n_default = sum(p.numel() for p in default.parameters())
    n_paper = sum(p.numel() for p in paper.parameters())
    assert 5e4 < n_default < 2e5 < 1e6 < n_paper


def test_parameter_counts_match_across_archs():
    counts = {arch: sum(p.numel() for p in CVAE(arch=arch).parameters()) for arch in ARCHS}
    ref = counts["egnn"]
    for count in counts.values():
        assert abs(count / ref - 1) <= 0.25, counts


def test_a_few_steps_reduce_the_loss():
    torch.manual_seed(0)
    model = CVAE(hidden_channels=16, num_layers=2, latent_channels=4, num_components=2, **PLAIN)
    full, partial, _, _ = toy(sizes=(9, 8, 9, 7), dtype=torch.float32)
    optim = torch.optim.AdamW(model.parameters(), lr=3e-3)
    losses = []
    for step in range(40):
        out = model.loss(full, partial, generator=gen(step))
        optim.zero_grad()
        out["loss"].backward()
        optim.step()
        losses.append(out["loss"].item())
    first, last = sum(losses[:5]) / 5, sum(losses[-5:]) / 5
    assert math.isfinite(last) and last < 0.7 * first, (first, last)


@pytest.mark.parametrize("arch", ["egnn", "mpnn", "gat"])
def test_autocast_bfloat16(arch):
    # what Lightning's bf16-mixed precision does; densities stay in float32
    torch.manual_seed(0)
    model = CVAE(arch=arch, hidden_channels=8, num_layers=2, **PLAIN)
    full, partial = robot_batch(torch.float32)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = model.loss(full, partial, generator=gen())
        samples = model.sample(partial, 2, generator=gen())
    assert all(torch.isfinite(v) and v.dtype == torch.float32 for v in out.values())
    out["loss"].backward()
    assert samples.dtype == torch.float32 and torch.isfinite(samples).all()


# -- decoder options: pinned anchors, decoder depth, the pose term -----------------------------


@pytest.mark.parametrize("arch", ["egnn", "sage"])
def test_fix_anchors_keeps_the_known_nodes_in_place(arch):
    full, partial, _, _ = toy()
    z = torch.randn(full.num_nodes, 3, generator=gen(4), dtype=torch.float64)
    options = {"coord_init_gain": 1.0} if arch == "egnn" else None
    free = small_cvae(arch, layer_options=options).decode(z, partial)
    pinned = small_cvae(arch, layer_options=options, fix_anchors=True).decode(z, partial)
    known = partial.known_node
    assert known.any() and (~known).any()
    assert torch.equal(pinned[known], partial.pos[known])
    assert not torch.allclose(free[known], partial.pos[known])  # without it they move
    if arch == "egnn":  # pinned after every layer: the other nodes see the anchors in place
        assert not torch.allclose(pinned[~known], free[~known])
    else:  # positions are inputs and an output head: pinned at the output only
        assert torch.equal(pinned[~known], free[~known])
    samples = small_cvae(arch, layer_options=options, fix_anchors=True).sample(partial, 3, gen())
    assert torch.equal(samples[:, known], partial.pos[known].expand(3, -1, -1))


def test_fix_anchors_keeps_exact_e3_equivariance():
    model = small_cvae("egnn", layer_options={"coord_init_gain": 1.0}, fix_anchors=True)
    full, partial = robot_batch()
    z = torch.randn(full.num_nodes, model.latent_channels, generator=gen(9), dtype=torch.float64)
    fn, kinds = cvae_outputs(model, full, partial, z)
    assert_equivariant(fn, (full.pos, partial.pos), kinds, atol=1e-9, rtol=1e-9, num_trials=2)


def test_decoder_layers():
    model = small_cvae(decoder_layers=4)
    assert len(model.decoder.convs) == 4
    assert len(model.encoder.convs) == len(model.prior_net.convs) == 2
    assert CVAE(**model.config).decoder_layers == 4
    with pytest.raises(ValueError, match="decoder_layers"):
        CVAE(decoder_layers=0)
    with pytest.raises(ValueError, match="fix_anchors"):
        CVAE(fix_anchors=1)


def _robots():
    return [ggik.load_robot("panda").double(), ggik.load_robot("ur10").double()]


def test_pose_term_is_zero_for_true_points_and_matches_one_graph_at_a_time():
    full, _ = robot_batch()
    robots = _robots()
    assert cvae_module.pose_term(full.pos, full, robots) < 1e-20
    noisy = full.pos + 0.02 * torch.randn(full.pos.shape, generator=gen(3), dtype=torch.float64)
    got = cvae_module.pose_term(noisy, full, {r.name: r for r in robots})
    # oracle: each graph alone, through the public recovery and FK
    from ggik.graph import joints_from_points

    table, total = {r.name: r for r in robots}, 0.0
    for b in range(full.num_graphs):
        robot = table[full.robot_name[b]]
        pos = noisy[full.ptr[b] : full.ptr[b + 1]]
        goal = full.T_goal[b]
        q = joints_from_points(robot, pos, goal)
        total += 0.5 * (robot.fk(q)[:3, 3] - goal[:3, 3]).square().sum()
    assert got > 1e-8
    assert_close(got, total / full.num_graphs)


def test_pose_weight_adds_the_pose_term_and_trains_every_parameter():
    full, partial = robot_batch()
    base = small_cvae().loss(full, partial, generator=gen())
    model = small_cvae(pose_weight=3.0)
    out = model.loss(full, partial, generator=gen(), robots=_robots())
    assert "pose" not in base and out["pose"] > 0
    assert_close(out["loss"], base["loss"] + 3.0 * out["pose"])
    for key in ("recon", "kl", "elbo"):
        assert_close(out[key], base[key])  # the ELBO does not depend on the extra term
    out["loss"].backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.parameters())
    with pytest.raises(ValueError, match="needs robots="):
        model.loss(full, partial)
    with pytest.raises(ValueError, match="no robot named 'ur10'"):
        model.loss(full, partial, robots=_robots()[:1])
    with pytest.raises(ValueError, match="pose_weight"):
        CVAE(pose_weight=-1.0)


# -- mixture per graph, likelihood scale, decoder passes -------------------------------------


def test_graph_mixture_kl_matches_an_oracle():
    S = 3
    model = small_cvae(kl_samples=S, mixture="graph")
    full, partial, _, _ = toy()
    out = model.loss(full, partial, generator=gen(4))
    B = full.num_graphs
    eps, mu_q, sigma_q, log_pi, mu_p, sigma_p = kl_draws(model, full, partial, S, 4)
    # one set of mixture weights per graph, on every one of its nodes
    first = log_pi[partial.ptr[:-1]]
    assert_close(log_pi, first[partial.batch])
    assert_close(first.exp().sum(-1), torch.ones(B, dtype=torch.float64))
    z = mu_q + sigma_q * eps
    log_q = scatter(Normal(mu_q, sigma_q).log_prob(z).sum(-1), full.batch, 1, dim_size=B)
    comp = Normal(mu_p, sigma_p).log_prob(z.unsqueeze(-2)).sum(-1)  # (S, N, K)
    comp = scatter(comp, full.batch, 1, dim_size=B)  # (S, B, K): product over a graph's nodes
    log_p = torch.logsumexp(first + comp, -1)
    assert_close(out["kl"], (log_q - log_p).mean(0).mean())
    # the per-node prior is a different density
    node = small_cvae(kl_samples=S).loss(full, partial, generator=gen(4))
    assert not torch.allclose(node["kl"], out["kl"])


def _two_mode_prior(model, K=2):
    """Replace the prior by two far-apart, narrow, equally likely components (+10 / -10)."""

    def prior(g, dense=None, copy=False):
        N, L = g.num_nodes, model.latent_channels
        mu = torch.stack([torch.full((N, L), 10.0), torch.full((N, L), -10.0)], 1)
        sigma = torch.full((N, K, L), 1e-3)
        log_pi = torch.full((N, K), math.log(0.5))
        return log_pi.double(), mu.double(), sigma.double()

    return prior


@pytest.mark.parametrize("mixture", ["node", "graph"])
def test_mixture_component_per_node_or_per_graph(monkeypatch, mixture):
    model = small_cvae(mixture=mixture, num_components=2)
    _, partial, _, _ = toy()
    monkeypatch.setattr(model, "_prior", _two_mode_prior(model))
    drawn = []
    decode = model._decode
    monkeypatch.setattr(
        model, "_decode", lambda z, g, replicas=1: drawn.append(z) or decode(z, g, replicas)
    )
    S = 16
    model.sample(partial, S, generator=gen(6))
    z = torch.cat(drawn).view(S, partial.num_nodes, -1)
    sign = z[..., 0] > 0  # the component each node drew, per sample
    per_graph = [sign[:, partial.batch == b] for b in range(partial.num_graphs)]
    uniform = all(bool((s == s[:, :1]).all()) for s in per_graph)
    assert uniform == (mixture == "graph")
    assert sign.any() and not sign.all()  # both components are drawn


def test_recon_sigma_scales_the_likelihood():
    full, partial, _, _ = toy()
    base = small_cvae().loss(full, partial, generator=gen())
    sigma = 0.1
    model = small_cvae(recon_sigma=sigma)
    out = model.loss(full, partial, generator=gen())
    assert_close(out["recon"], base["recon"] / sigma**2)
    assert_close(out["kl"], base["kl"])
    # the ELBO is the Gaussian log-likelihood with that standard deviation, minus the KL
    z = model.posterior(full)[0] + model.posterior(full)[1] * torch.randn(
        full.num_nodes, model.latent_channels, generator=gen(), dtype=torch.float64
    )
    pos_hat = model.decode(z, partial)
    log_lik = Normal(pos_hat, torch.full_like(pos_hat, sigma)).log_prob(full.pos).sum(-1)
    log_lik = scatter(log_lik, full.batch, dim_size=full.num_graphs).mean()
    assert_close(out["elbo"], log_lik - out["kl"])
    with pytest.raises(ValueError, match="recon_sigma"):
        CVAE(recon_sigma=0.0)
    with pytest.raises(ValueError, match="recon_sigma"):
        CVAE(recon_sigma="fitted")
    with pytest.raises(ValueError, match=r"^recon_sigma='learned' was retired .* 0\.1\.0"):
        CVAE(recon_sigma="learned")


def test_decoder_passes_reuse_the_decoder_on_its_own_output():
    model = small_cvae(decoder_passes=2, fix_anchors=True)
    _, partial = robot_batch()
    z = torch.randn(partial.num_nodes, model.latent_channels, generator=gen(), dtype=torch.float64)
    g = model._unpack(partial, "partial")
    x = torch.cat([z, g.h], -1)
    _, once = model.decoder(x, g.pos, g.edge_index, g.edge_feat, g.batch, fixed=g.known)
    _, twice = model.decoder(x, once, g.edge_index, g.edge_feat, g.batch, fixed=g.known)
    assert_close(model.decode(z, partial), twice)
    assert not torch.allclose(once, twice)
    assert sum(p.numel() for p in model.parameters()) == sum(
        p.numel() for p in small_cvae(fix_anchors=True).parameters()
    )


def test_kept_options_keep_the_model_exactly_e3_equivariant():
    model = small_cvae(
        "egnn",
        layer_options={"coord_init_gain": 1.0},
        mixture="graph",
        recon_sigma=0.1,
        decoder_passes=2,
        fix_anchors=True,
    )
    full, partial = robot_batch()
    z = torch.randn(full.num_nodes, model.latent_channels, generator=gen(9), dtype=torch.float64)
    fn, kinds = cvae_outputs(model, full, partial, z)
    assert_equivariant(fn, (full.pos, partial.pos), kinds, atol=1e-9, rtol=1e-9, num_trials=2)


def test_options_reject_bad_values():
    for option, value in (("mixture", "edge"), ("decoder_passes", 0), ("fix_anchors", 1)):
        with pytest.raises(ValueError, match=option):
            CVAE(**{option: value})


# -- the dense sampling path (ggik.nn.complete) --------------------------------------------------


def _one_robot_partial(name="panda", goals=3, dtype=torch.float64):
    from ggik.graph import partial_graph

    robot = ggik.load_robot(name).to(dtype)
    return partial_graph(robot, robot.fk(robot.sample(goals, generator=gen(7)).to(dtype)))


def _dense_and_edge_list(model, partial, samples, monkeypatch, seed=2):
    """The samples of the dense path and of the edge-list path; fails if the dense path did
    not run (the decoder passes through complete_forward once; the prior stays on the edge
    list)."""
    calls = []
    real = cvae_module.complete_forward
    monkeypatch.setattr(
        cvae_module, "complete_forward", lambda *a, **kw: calls.append(1) or real(*a, **kw)
    )
    model.dense_sampling = False
    edge_list = model.sample(partial, samples, generator=gen(seed))
    assert not calls
    model.dense_sampling = True
    dense = model.sample(partial, samples, generator=gen(seed))
    assert len(calls) == 1
    return dense, edge_list


DENSE_OPTIONS = [
    {},  # the default model: pinned anchors, one mixture component per graph, two passes
    {"fix_anchors": False, "mixture": "node"},
    {"decoder_passes": 3},
    {"decoder_passes": 1, "mixture": "node"},
    {
        "layer_options": {
            "tanh": True,
            "normalize": True,
            "coords_agg": "sum",
            "msg_agg": "mean",
            "act": "relu",
            "norm": False,
            "residual": False,
        }
    },  # fmt: skip
    {"layer_options": {"act": "gelu"}, "decoder_layers": 1},
]


@pytest.mark.parametrize("options", DENSE_OPTIONS, ids=lambda o: ",".join(o) or "default")
def test_dense_sampling_equals_the_edge_list_path(options, monkeypatch):
    torch.manual_seed(0)
    kwargs = dict(hidden_channels=8, num_layers=2, latent_channels=3, num_components=4)
    model = CVAE(**{**kwargs, **options}).double().eval()
    partial = _one_robot_partial()
    dense, edge_list = _dense_and_edge_list(model, partial, 4, monkeypatch)
    assert_close(dense, edge_list, atol=1e-12, rtol=0)
    assert (dense[0] - dense[1]).abs().max() > 1e-6  # samples differ: the check can fail
    if model.fix_anchors:
        known = partial.known_node
        assert torch.equal(dense[:, known], partial.pos[known].expand(4, -1, -1))


@pytest.mark.parametrize("name", ["panda", "ur10"])
def test_dense_sampling_of_the_shipped_model_float32(name, monkeypatch):
    from ggik.solve.solver import pretrained_path

    if not pretrained_path().is_file():
        pytest.skip("no shipped checkpoint in this checkout")
    cvae = ggik.IKSolver.pretrained().cvae
    dense, edge_list = _dense_and_edge_list(
        cvae, _one_robot_partial(name, 4, torch.float32), 8, monkeypatch
    )
    assert dense.dtype == torch.float32
    assert_close(dense, edge_list, atol=1e-5, rtol=0)


def test_dense_sampling_chunks_change_nothing(monkeypatch):
    import ggik.nn.complete as complete

    model = small_cvae(fix_anchors=True, decoder_passes=2).eval()
    partial = _one_robot_partial("ur10", 5)
    whole = model.sample(partial, 6, generator=gen(4))
    per_graph = 16 * 15 * model.hidden_channels
    for budget in (3 * per_graph, 12 * per_graph):  # blocks of goals; whole replicas
        monkeypatch.setattr(complete, "MAX_ELEMENTS", budget)
        assert_close(model.sample(partial, 6, generator=gen(4)), whole, atol=1e-12, rtol=0)


def test_dense_sampling_falls_back_where_graphs_differ(monkeypatch):
    """Graphs of two robots in one batch, or an edge list that is not the complete graph's:
    the edge-list path runs."""
    calls = []
    monkeypatch.setattr(cvae_module, "complete_forward", lambda *a, **kw: calls.append(1))
    model = small_cvae().eval()
    _, mixed = robot_batch()
    assert model.sample(mixed, 2, generator=gen()).shape == (2, mixed.num_nodes, 3)
    partial = _one_robot_partial()
    partial.edge_index = partial.edge_index.flip(0)  # same pairs, other direction order
    assert model.sample(partial, 2, generator=gen()).shape == (2, partial.num_nodes, 3)
    assert not calls


@pytest.mark.parametrize(
    "option",
    ["start", "encoder_layers", "squared_distances", "context_pos_updates", "pass_weight",
     "pose_rot_weight"],
)  # fmt: skip
def test_retired_options_are_refused_with_the_last_release_that_had_them(option):
    from ggik.models.options import RETIRED_OPTIONS

    with pytest.raises(ValueError, match=rf"^option {option} was retired .*commit [0-9a-f]{{7}}"):
        CVAE(**{option: RETIRED_OPTIONS[option]})
