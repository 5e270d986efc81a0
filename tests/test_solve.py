"""IKSolver (Algorithm 1), its validation, checkpoints and the ``python -m ggik.solve`` CLI."""

from __future__ import annotations

import copy
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from torch import nn

import ggik
from ggik.graph import points
from ggik.metrics import M_TO_MM, RAD_TO_DEG, pose_errors
from ggik.solve import (
    RAW_TOL,
    REFINED_TOL,
    CheckpointError,
    GoalError,
    IKSolver,
    random_restart_ik,
)
from ggik.solve.solver import pretrained_path


class OracleCVAE(nn.Module):
    """A stand-in sampler that knows the answer: the point sets of numerical IK solutions of
    each goal, plus Gaussian noise. It checks the solver's plumbing (graph order, reshapes,
    joint recovery, sorting) independently of how well a learned model works."""

    def __init__(self, robots, noise=1e-3):
        super().__init__()
        self.robots = {r.name: r for r in robots}
        self.noise = noise
        self.weight = nn.Parameter(torch.zeros(1))  # gives the solver a device and dtype

    def sample(self, partial, num_samples, generator=None, batch_invariant=False):
        names = partial.robot_name if isinstance(partial.robot_name, list) else [partial.robot_name]
        out = []
        for b, name in enumerate(names):
            robot = self.robots[name]
            T = partial.T_goal[b].to(torch.float64)
            g = torch.Generator().manual_seed(b)
            sol = random_restart_ik(robot.double(), T, 2 * num_samples, generator=g)  # one goal
            # the converged restarts (sorted first), cycled; unreachable goals keep the best
            num_ok = max(1, int(sol.success.sum()))
            q = sol.q[torch.arange(num_samples) % num_ok]
            out.append(points(robot.double(), q))  # (S, N, 3)
        pos = torch.stack(out, 1)  # (S, B, N, 3)
        pos = pos + self.noise * torch.randn(pos.shape, generator=generator, dtype=pos.dtype)
        return pos.reshape(num_samples, -1, 3).to(self.weight.dtype)


@pytest.fixture(scope="module")
def panda():
    return ggik.load_robot("panda")


@pytest.fixture(scope="module")
def goals(panda):
    g = torch.Generator().manual_seed(5)
    return panda.fk(panda.sample(3, g).double())


def _score(sol):
    tol_mm, tol_deg = sol.tolerance
    return torch.maximum(
        sol.position_error * M_TO_MM / tol_mm, sol.rotation_error * RAD_TO_DEG / tol_deg
    )


def test_solve_shapes_sorting_and_flags(panda, goals):
    solver = IKSolver(OracleCVAE([panda]))
    sol = solver.solve(panda, goals, num_samples=8)
    assert sol.q.shape == (3, 8, 7)
    assert sol.position_error.shape == sol.rotation_error.shape == sol.success.shape == (3, 8)
    assert sol.T_ee.shape == (3, 8, 4, 4)
    assert sol.q.dtype == torch.float64  # follows the goals' dtype
    assert sol.tolerance == RAW_TOL and not sol.refined
    score = _score(sol)
    assert bool((score[:, 1:] >= score[:, :-1]).all()), "not sorted best first"
    pos, rot = pose_errors(panda.fk(sol.q), goals[:, None])
    torch.testing.assert_close(sol.position_error, pos)
    torch.testing.assert_close(sol.rotation_error, rot)
    torch.testing.assert_close(sol.T_ee, panda.fk(sol.q))
    expected = (pos * 1000 <= 10) & (rot * 180 / math.pi <= 1)
    assert torch.equal(sol.success, expected)
    # 1 mm point noise: the samples belong to their own goals, so most succeed at 1 cm / 1°
    assert sol.success.float().mean() > 0.7
    assert bool(sol.any_success.all())


def test_solve_k_keeps_the_best(panda, goals):
    solver = IKSolver(OracleCVAE([panda]))
    full = solver.solve(panda, goals, num_samples=8, generator=torch.Generator().manual_seed(1))
    best = solver.solve(
        panda, goals, num_samples=8, k=3, generator=torch.Generator().manual_seed(1)
    )
    assert best.q.shape == (3, 3, 7)
    torch.testing.assert_close(best.q, full.q[:, :3])
    torch.testing.assert_close(best.position_error, full.position_error[:, :3])


def test_sort_solutions_distinct_puts_different_successes_first():
    from ggik.solve.solution import sort_solutions

    # five solutions of one goal, best first: 1 is next to 0, 3 next to 2 (across the +-pi
    # wrap), 4 is far from all but fails
    q = torch.tensor([[[0.0, 0.0], [0.01, 0.0], [3.13, 0.0], [-3.13, 0.0], [1.5, 0.0]]])
    pos_err = torch.tensor([[0.001, 0.002, 0.003, 0.004, 0.5]])
    args = (q, torch.eye(4).expand(1, 5, 4, 4), pos_err, torch.zeros(1, 5), torch.ones(1, 5) > 0)

    def order(**kw):
        sol = sort_solutions(*args, RAW_TOL, refined=False, **kw)
        return [int(i) for i in (sol.position_error[0] * 1000).round()]  # ranks by error, mm

    assert order() == [1, 2, 3, 4, 500]
    assert order(distinct=0.1) == [1, 3, 2, 4, 500]  # the failing one never moves up
    assert order(distinct=0.1, k=3) == [1, 3, 2]
    assert order(distinct=0.005) == [1, 2, 3, 4, 500]  # all far enough apart: plain order
    assert order(distinct=10.0) == [1, 2, 3, 4, 500]  # only the best is kept


def test_solve_distinct_reorders_the_same_samples(panda, goals):
    from ggik.evaluate import count_distinct, wrapped_distances

    solver = IKSolver(OracleCVAE([panda], noise=2e-3))  # repeats its few IK solutions
    # every sample from the model, each refined to the end: the order of one set of samples
    kwargs = dict(num_samples=12, refine=True, seeding="learned", stop_at_k=False)
    plain = solver.solve(panda, goals, generator=torch.Generator().manual_seed(1), **kwargs)
    sol = solver.solve(
        panda, goals, generator=torch.Generator().manual_seed(1), distinct=0.2, **kwargs
    )
    # the same samples in another order (compared column by column, sorted)
    torch.testing.assert_close(sol.q.sort(dim=1).values, plain.q.sort(dim=1).values)
    counts = count_distinct(sol.q, sol.success, 0.2)
    assert int(counts.max()) >= 2
    for b, n in enumerate(counts.tolist()):
        # the first n are the different successes (pairwise >= 0.2 apart), best first
        D = wrapped_distances(sol.q[b : b + 1, :n])[0]
        assert bool((D + torch.eye(n, dtype=D.dtype) * 1e3 >= 0.2).all())
        assert bool(sol.success[b, :n].all())
        assert bool((_score(sol)[b, : n - 1] <= _score(sol)[b, 1:n]).all())
        assert int(count_distinct(plain.q[b : b + 1], plain.success[b : b + 1], 0.2)) == n
    # k keeps the first k of that order
    best = solver.solve(
        panda, goals, generator=torch.Generator().manual_seed(1), distinct=0.2, k=3, **kwargs
    )
    torch.testing.assert_close(best.q, sol.q[:, :3])


@pytest.mark.parametrize("bad", [0, -0.1, True, "0.1", float("nan")])
def test_solve_bad_distinct_raises(panda, goals, bad):
    solver = IKSolver(OracleCVAE([panda]))
    with pytest.raises(ValueError, match="distinct"):
        solver.solve(panda, goals, num_samples=4, distinct=bad)


def test_solve_refined_meets_tight_tolerance_within_limits(panda, goals):
    solver = IKSolver(OracleCVAE([panda], noise=5e-3))
    sol = solver.solve(panda, goals.float(), num_samples=6, refine=True, seeding="learned")
    assert sol.refined and sol.tolerance == REFINED_TOL
    assert sol.q.dtype == torch.float32
    assert bool(sol.within_limits.all())
    assert bool(panda.within_limits(sol.q.double(), tol=1e-6).all())
    assert sol.success.float().mean() > 0.8
    assert bool((sol.position_error[sol.success] <= 1e-3).all())


@pytest.mark.parametrize("refine", [False, True])
def test_results_keep_the_shape_that_was_asked(panda, goals, refine):
    solver = IKSolver(OracleCVAE([panda], noise=0.0))  # goal 0 gets the same samples alone
    gen = lambda: torch.Generator().manual_seed(2)  # noqa: E731
    batched = solver.solve(panda, goals, num_samples=4, k=3, refine=refine, generator=gen())
    one = solver.solve("panda", goals[0], num_samples=4, k=3, refine=refine, generator=gen())
    assert one.q.shape == (3, 7) and one.T_ee.shape == (3, 4, 4)
    for name in ("position_error", "rotation_error", "success", "within_limits"):
        assert getattr(one, name).shape == (3,), name
        torch.testing.assert_close(getattr(one, name), getattr(batched, name)[0])
    torch.testing.assert_close(one.q, batched.q[0])
    assert not one.batched and one.num_goals == 1 and one.num_solutions == 3
    assert one.any_success.shape == () and one.as_batched().q.shape == (1, 3, 7)
    with pytest.raises(TypeError, match="unbatched"):
        one[0]
    # a batch of one stays a batch; an empty batch gives empty results
    assert solver.solve(panda, goals[:1], num_samples=4, refine=refine).q.shape == (1, 4, 7)
    empty = solver.solve(panda, goals[:0], num_samples=4, k=2, refine=refine, distinct=0.1)
    assert empty.q.shape == (0, 2, 7) and empty.success.shape == (0, 2)
    assert empty.T_ee.shape == (0, 2, 4, 4) and empty.q.dtype == torch.float64
    assert empty.any_success.shape == (0,) and empty.num_goals == 0
    # numpy and nested lists: the same shapes
    assert solver.solve(panda, goals[0].numpy(), num_samples=4).q.shape == (4, 7)
    assert solver.solve(panda, goals[:2].tolist(), num_samples=4).q.shape == (2, 4, 7)
    assert solver.solve(panda, np.zeros((0, 4, 4)), num_samples=4).q.shape == (0, 4, 7)


def test_cli_output_of_an_unbatched_solution(panda, goals, tmp_path):
    from ggik.solve.cli import format_solutions, write_solutions

    sol = IKSolver(OracleCVAE([panda])).solve(panda, goals[0], num_samples=3)
    text = format_solutions(sol, goals[0])
    assert "goal 0:" in text and "goal 1:" not in text
    write_solutions(tmp_path / "one.npz", sol, goals[0], panda.joint_names)
    assert np.load(tmp_path / "one.npz")["q"].shape == (1, 3, 7)


def _far_goals(robot):
    T_far = torch.eye(4, dtype=torch.float64)
    T_far[:3, 3] = torch.tensor([5.0, 0.0, 0.0])
    # just outside the workspace: a stretched-out pose pushed 5 cm further out
    q = torch.zeros(robot.dof, dtype=torch.float64)
    q[3] = robot.upper[3].double()  # the Panda's elbow as straight as it goes
    T_edge = robot.fk(q)
    reach = T_edge[:3, 3] - robot.base_from_canonical(torch.eye(4, dtype=torch.float64))[:3, 3]
    T_edge[:3, 3] += 0.05 * reach / reach.norm()
    return torch.stack([T_far, T_edge])


@pytest.mark.parametrize("refine", [False, True])
def test_unreachable_goals_fail_gracefully(panda, refine):
    solver = IKSolver(OracleCVAE([panda]))
    T = _far_goals(panda)
    sol = solver.solve(panda, T, num_samples=4, refine=refine)
    assert sol.q.shape == (2, 4, 7)
    assert not bool(sol.success[0].any())
    assert bool((sol.position_error[0] > 3).all())
    assert bool(torch.isfinite(sol.q).all()) and bool(torch.isfinite(sol.position_error).all())


def test_bad_goals_raise_goal_error(panda, goals):
    solver = IKSolver(OracleCVAE([panda]))
    bad = goals.clone()
    bad[1, 0, 3] = float("nan")
    with pytest.raises(GoalError, match="NaN"):
        solver.solve(panda, bad)
    inf = goals.clone()
    inf[0, 2, 2] = float("inf")
    with pytest.raises(GoalError, match="NaN or inf"):
        solver.solve(panda, inf)
    sheared = goals.clone()
    sheared[2, 0, 1] += 0.1
    with pytest.raises(GoalError, match=r"T_goal\[2\] is not a rigid"):
        solver.solve(panda, sheared)
    mirrored = goals.clone()
    mirrored[0, :3, 0] *= -1
    with pytest.raises(GoalError, match="rigid"):
        solver.solve(panda, mirrored)
    with pytest.raises(GoalError, match="shape"):
        solver.solve(panda, torch.eye(3))
    with pytest.raises(GoalError, match="shape"):
        solver.solve(panda, torch.eye(4).expand(2, 2, 4, 4))
    with pytest.raises(ValueError, match="num_samples"):
        solver.solve(panda, goals, num_samples=0)
    with pytest.raises(ValueError, match="k must be"):
        solver.solve(panda, goals, num_samples=4, k=5)
    with pytest.raises(TypeError, match="IKSolver needs"):
        IKSolver(nn.Linear(2, 2))


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_one_goal_check_with_one_tolerance_everywhere(panda, goals, dtype):
    """Graphs, joint recovery, the solver and refinement share ggik.graph.check_pose: the same
    verdict and error for the same goal, with RIGID_TOL whatever the dtype."""
    from ggik.graph import RIGID_TOL, check_pose, joints_from_points, partial_graph, points
    from ggik.solve import refine

    solver = IKSolver(OracleCVAE([panda]))
    robot = copy.deepcopy(panda).to(dtype)
    q = robot.sample(3, torch.Generator().manual_seed(1))
    T = robot.fk(q.double()).to(dtype)
    users = {
        "check_pose": lambda T: check_pose(T),
        "partial_graph": lambda T: partial_graph(robot, T),
        "joints_from_points": lambda T: joints_from_points(robot, points(robot, q), T),
        "solve": lambda T: solver.solve(panda, T, num_samples=2),
        "refine": lambda T: refine(panda, q, T, max_iters=1),
    }
    slightly, clearly = T.clone(), T.clone()
    slightly[1, 0, 1] += RIGID_TOL / 4  # within the tolerance (e.g. a goal typed with 5 digits)
    clearly[1, 0, 1] += RIGID_TOL * 4
    for name, use in users.items():
        use(slightly)  # accepted by every user, float64 included
        with pytest.raises(GoalError, match=r"^T_goal\[1\] is not a rigid transform") as err:
            use(clearly)
        assert f"tolerance {RIGID_TOL:g}" in str(err.value), name


def test_checkpoint_errors_are_clear(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        IKSolver.from_checkpoint(tmp_path / "missing.ckpt")
    corrupt = tmp_path / "corrupt.ckpt"
    corrupt.write_bytes(b"\x80\x04not really a checkpoint" * 10)
    with pytest.raises(CheckpointError, match="corrupt"):
        IKSolver.from_checkpoint(corrupt)
    other = tmp_path / "other.ckpt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CheckpointError, match="not a Lightning checkpoint"):
        IKSolver.from_checkpoint(other)


def test_pretrained_missing_is_a_clear_error():
    if pretrained_path().is_file():
        assert isinstance(IKSolver.pretrained(), IKSolver)
    else:
        with pytest.raises(CheckpointError, match="no pretrained checkpoint"):
            IKSolver.pretrained()


def test_shipped_models_load_by_name():
    from ggik.solve.solver import DEFAULT_PRETRAINED, PRETRAINED

    assert pretrained_path() == pretrained_path(DEFAULT_PRETRAINED)
    assert {"five_robots", "any_arm"} <= set(PRETRAINED)
    assert pretrained_path("any_arm").name == PRETRAINED["any_arm"] != pretrained_path().name
    with pytest.raises(CheckpointError, match=r"unknown pretrained model 'cuda'.*any_arm"):
        IKSolver.pretrained("cuda")
    for name in PRETRAINED:
        if pretrained_path(name).is_file():
            solver = IKSolver.pretrained(name)
            assert isinstance(solver, IKSolver) and solver.cvae.training is False


def test_cli_pretrained_setting_is_checked(tiny_ckpt):
    from ggik.solve.cli import load_solver

    with pytest.raises(CheckpointError, match=r"^pretrained: unknown pretrained model 'nope'"):
        load_solver(None, torch.device("cpu"), "nope")
    with pytest.raises(CheckpointError, match="not both"):
        load_solver(str(tiny_ckpt), torch.device("cpu"), "any_arm")
    solver, source = load_solver(str(tiny_ckpt), torch.device("cpu"))
    assert source == str(tiny_ckpt) and isinstance(solver, IKSolver)


# -- with the real model: a tiny, randomly initialised GGIK --------------------------------------


def save_tiny_checkpoint(path, seed=0, **model_options):
    """A Lightning-format checkpoint of a tiny random GGIK, written without a Trainer."""
    import lightning

    from ggik.training import GGIK

    torch.manual_seed(seed)
    model = GGIK(
        model={
            "hidden_channels": 8,
            "num_layers": 1,
            "latent_channels": 4,
            "num_components": 2,
            **model_options,
        },
        data={"robots": ["panda", "ur10"]},
    )
    ckpt = {
        "state_dict": model.state_dict(),
        "hyper_parameters": dict(model.hparams),
        "pytorch-lightning_version": lightning.__version__,
    }
    model.on_save_checkpoint(ckpt)
    torch.save(ckpt, path)
    return path


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    return save_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny.ckpt")


def test_real_model_batch_equals_single(tiny_ckpt, panda, goals):
    from ggik.graph import partial_graph
    from ggik.training import GGIK

    solver = IKSolver.from_checkpoint(tiny_ckpt)
    assert solver.device == torch.device("cpu")
    assert solver.to("cpu") is solver and solver.dtype == torch.float32
    # with batch_invariant, the model's samples of a batch are bit for bit those of each goal
    # alone; by default (chunks that mix goals) equal up to float32 rounding
    cvae = solver.cvae

    def draw(T, batch_invariant):
        partial = partial_graph(panda, T.float())
        return cvae.sample(partial, 6, torch.Generator().manual_seed(3), batch_invariant)

    batch = draw(goals, True)
    mixed = draw(goals, False)
    n = batch.shape[1] // goals.shape[0]
    for b in range(goals.shape[0]):
        alone = draw(goals[b], True)
        assert torch.equal(alone, batch[:, b * n : (b + 1) * n])
        # one goal: the same chunks; the prior's scales from a contiguous copy (another kernel)
        torch.testing.assert_close(draw(goals[b], False), alone, atol=1e-5, rtol=0)
    torch.testing.assert_close(mixed, batch, atol=1e-5, rtol=0)
    # and so are the solver's results. In float64: a random model's points are ill-conditioned
    # for joint recovery, and float32 kernels that round a tensor's tail differently (AVX2)
    # turn one-ulp differences into 1e-2 rad; in float64 they stay below 1e-9.
    solver = IKSolver(GGIK.load_from_checkpoint(tiny_ckpt).double())
    for batch_invariant in (False, True):
        kw = dict(num_samples=6, batch_invariant=batch_invariant)
        batched = solver.solve(panda, goals, generator=torch.Generator().manual_seed(3), **kw)
        for b in range(goals.shape[0]):
            single = solver.solve(panda, goals[b], generator=torch.Generator().manual_seed(3), **kw)
            torch.testing.assert_close(single.q, batched.q[b], atol=1e-8, rtol=0)
            torch.testing.assert_close(
                single.position_error, batched.position_error[b], atol=1e-8, rtol=0
            )
    # chunking the goals into several model passes changes nothing either
    chunked = solver.solve(
        panda,
        goals,
        num_samples=6,
        generator=torch.Generator().manual_seed(3),
        max_graphs_per_pass=6,
    )
    torch.testing.assert_close(chunked.q, batched.q, atol=1e-8, rtol=0)


def test_batch_invariant_reaches_the_decoder(tiny_ckpt, panda, goals, monkeypatch):
    """The option selects goal-by-goal decoding on both paths that sample, the raw solve and
    the refined one (its learned seeds); the default mixes goals."""
    import ggik.models.cvae as cvae_module

    seen = []
    real = cvae_module.complete_forward

    def spy(*args, **kwargs):
        seen.append(kwargs["per_goal"])
        return real(*args, **kwargs)

    monkeypatch.setattr(cvae_module, "complete_forward", spy)
    solver = IKSolver.from_checkpoint(tiny_ckpt)
    for refine in (False, True):
        for batch_invariant in (False, True):
            seen.clear()
            kw = dict(refine=refine, batch_invariant=batch_invariant)
            solver.solve(panda, goals, 4, max_refine_iters=2, **kw)
            assert seen == [batch_invariant], kw
    seen.clear()
    solver.solve(panda, goals, 4)
    assert seen == [False]
    with pytest.raises(ValueError, match="batch_invariant must be True or False"):
        solver.solve(panda, goals, 4, batch_invariant=1)


def test_validation_solver_and_evaluation_share_one_pipeline(tiny_ckpt, panda, goals):
    """samples -> joints -> FK -> errors is ggik.models.inference: the solver's errors are those
    of its samples, training validation measures the same samples (recovered in float64) and
    the evaluation reports the solver's errors without recomputing them."""
    from ggik.data.problems import make_generator
    from ggik.evaluate import evaluate_robot
    from ggik.graph import partial_graph
    from ggik.models.inference import sample_joints, score_joints
    from ggik.training import GGIK
    from ggik.training.validation import sample_errors

    # float64 throughout: a random model's points are ill-conditioned for joint recovery, where
    # float32 rounding differences grow to millimetres (see test_real_model_batch_equals_single)
    model = GGIK.load_from_checkpoint(tiny_ckpt).double()
    solver = IKSolver(model)
    partial = partial_graph(panda, goals)

    def gen():
        return torch.Generator().manual_seed(3)

    sol = solver.solve(panda, goals, num_samples=6, generator=gen())
    q = sample_joints(model.cvae, panda, partial, goals, 6, gen(), dtype=torch.float64)
    T_ee, pos, rot = score_joints(panda, q, goals)
    assert q.shape == (3, 6, 7) and T_ee.shape == (3, 6, 4, 4) and pos.dtype == torch.float64
    for b in range(3):  # the same samples, sorted best first by the solver
        assert torch.equal(sol.position_error[b].sort().values, pos[b].sort().values)
        assert torch.equal(sol.rotation_error[b].sort().values, rot[b].sort().values)
    val_pos, val_rot = sample_errors(model.cvae, panda, partial, goals, 6, gen())
    torch.testing.assert_close(val_pos, pos, rtol=0, atol=1e-9)
    torch.testing.assert_close(val_rot, rot, rtol=0, atol=1e-9)

    result = evaluate_robot(solver, panda, goals, num_samples=6, refine=False, seed=5)
    gen5 = make_generator(5, "evaluate-sample", "panda")
    expected = solver.solve(panda, goals, num_samples=6, generator=gen5)
    assert torch.equal(result.errors["pos_mm"], expected.position_error * 1000.0)
    assert torch.equal(result.errors["q"], expected.q)


def test_real_model_on_an_unseen_urdf_robot(tiny_ckpt, erd_robots):
    # the UR5 of example-robot-data (never trained on; it needs the extra r_n anchor)
    robot = ggik.load_robot(
        erd_robots / "ur_description/urdf/ur5_robot.urdf", base_link="base_link", ee_link="tool0"
    )
    solver = IKSolver.from_checkpoint(tiny_ckpt)
    T = robot.fk(robot.sample(2, torch.Generator().manual_seed(0)))
    sol = solver.solve(robot, T, num_samples=5, k=2, refine=True)
    assert sol.q.shape == (2, 2, robot.dof)
    assert bool(torch.isfinite(sol.position_error).all())
    assert bool(sol.within_limits.all())


def _cli(*args, cwd):
    env = dict(os.environ, HYDRA_FULL_ERROR="0", OMP_NUM_THREADS="1")
    return subprocess.run(
        [sys.executable, "-m", "ggik.solve", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cli_solves_a_pose_and_writes_csv(tiny_ckpt, tmp_path):
    out = tmp_path / "sol.csv"
    res = _cli(
        f"ckpt={tiny_ckpt}", "robot=panda", "pose=[0.4,0.1,0.5,0,1,0,0]", "num_samples=6", "k=4",
        "refine=true", f"out={out}", cwd=tmp_path,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "goal 0" in res.stdout and "pos_mm" in res.stdout and "success:" in res.stdout
    rows = out.read_text().strip().splitlines()
    assert rows[0].startswith("goal,rank,success,position_error_mm")
    assert len(rows) == 1 + 4
    assert len(rows[1].split(",")) == 6 + 7


def _compose(*overrides):
    from hydra import compose, initialize_config_dir

    from ggik.train import config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return compose(config_name="solve", overrides=list(overrides))


def test_cli_config_pose_file_npz(tiny_ckpt, tmp_path, capsys):
    from ggik.solve.cli import run as run_solve

    robot = ggik.load_robot("ur10")
    T = robot.fk(robot.sample(3, torch.Generator().manual_seed(0)).double())
    np.save(tmp_path / "poses.npy", T.numpy())
    cfg = _compose(
        f"ckpt={tiny_ckpt}", "robot=ur10", f"pose_file={tmp_path / 'poses.npy'}", "num_samples=4",
        "out=sol.npz", "device=cpu",
    )  # fmt: skip
    sol = run_solve(cfg, output_dir=tmp_path / "run")
    assert sol.q.shape == (3, 4, 6)
    data = np.load(tmp_path / "run" / "sol.npz")
    assert data["q"].shape == (3, 4, 6) and data["T_goal"].shape == (3, 4, 4)
    np.testing.assert_allclose(data["T_goal"], T.numpy())
    np.testing.assert_allclose(data["q"], sol.q.numpy())
    assert "goal 2" in capsys.readouterr().out


def test_pose_file_csv_formats(tmp_path):
    from ggik.solve.cli import load_poses

    (tmp_path / "p.csv").write_text("x,y,z,qw,qx,qy,qz\n0.1,0.2,0.3,1,0,0,0\n0.4,0.5,0.6,0,0,0,2\n")
    T = load_poses(tmp_path / "p.csv")
    assert T.shape == (2, 4, 4)
    torch.testing.assert_close(T[1, :3, :3], torch.diag(torch.tensor([-1.0, -1.0, 1.0])).double())
    torch.testing.assert_close(T[0, :3, 3], torch.tensor([0.1, 0.2, 0.3]).double())
    (tmp_path / "bad.csv").write_text("1,2,3\n")
    with pytest.raises(GoalError, match="7 numbers"):
        load_poses(tmp_path / "bad.csv")


@pytest.mark.gpu
def test_solver_runs_on_the_models_cuda_device(tiny_ckpt, panda, goals):
    if not torch.cuda.is_available():
        pytest.skip("no CUDA device")
    solver = IKSolver.from_checkpoint(tiny_ckpt, map_location="cuda")
    assert solver.device.type == "cuda"
    gen = torch.Generator(device="cuda").manual_seed(0)
    sol = solver.solve(panda, goals, num_samples=16, refine=True, generator=gen)
    assert sol.q.device.type == "cuda" and sol.q.shape == (3, 16, 7)
    assert panda.lower.device.type == "cpu"  # the user's robot is not moved
    pos, rot = pose_errors(panda.fk(sol.q.cpu()), goals[:, None])
    torch.testing.assert_close(sol.position_error.cpu(), pos, atol=1e-9, rtol=1e-6)
    assert bool(sol.within_limits.all())
    with pytest.raises(ValueError, match="generator is on cpu"):
        solver.solve(panda, goals, generator=torch.Generator())


LIGHTNING_FREE = """
import sys

def lightning():
    return sorted(m for m in sys.modules
                  if m.split(".")[0] in ("lightning", "pytorch_lightning", "lightning_fabric"))

import ggik, ggik.solve, ggik.evaluate
assert not lightning(), ("import", lightning())
solver = ggik.IKSolver.pretrained()
sol = solver.solve("panda", [[0, 1, 0, 0.4], [1, 0, 0, 0.1], [0, 0, -1, 0.5], [0, 0, 0, 1]],
                   num_samples=5, k=2, refine=True)
assert sol.q.shape == (2, 7), sol.q.shape
assert not lightning(), ("solve", lightning())

from hydra import compose, initialize_config_dir
from ggik._cli import config_dir
from ggik.solve.cli import run
with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
    cfg = compose("solve", ["robot=ur10", "pose=[0.5,0.2,0.4,0,1,0,0]", "k=2", "refine=true"])
run(cfg, output_dir=".")
assert not lightning(), ("ggik-solve", lightning())

from ggik.data import ProblemSet, load_robots
from ggik.evaluate import evaluate, test_elbo
problems = ProblemSet(load_robots(["ur10"]), 2, seed=0, split="test", cache_dir=False)
results = evaluate(solver, problems, num_samples=4, refine=True)
elbo = test_elbo(solver.cvae, problems, 2, 0)
assert results[0].success_refined >= 0 and "elbo" in elbo
assert not lightning(), ("evaluate", lightning())

from ggik.training import GGIK  # training does need it
assert "lightning" in sys.modules
print("ok", GGIK.__name__)
"""


def test_solving_and_evaluating_a_saved_model_do_not_import_lightning(tmp_path):
    """`import ggik`, IKSolver.pretrained(), a solve, the ggik-solve command's run and the
    evaluation of a saved model read the checkpoint without Lightning (~2 s of imports)."""
    if not pretrained_path().is_file():
        pytest.skip("no shipped checkpoint in this checkout")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, "-c", LIGHTNING_FREE],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    assert out.stdout.strip().splitlines()[-1] == "ok GGIK"


def test_cli_distinct_with_the_shipped_model(tmp_path, capsys):
    from ggik.evaluate import wrapped_distances
    from ggik.solve.cli import run as run_solve

    if not pretrained_path().is_file():
        pytest.skip("no shipped checkpoint in this checkout")
    # the model's own samples: the five are picked among them (their refinement stops at k)
    args = ("robot=panda", "pose=[0.4,0.1,0.5,0,1,0,0]", "refine=true", "seeding=learned", "k=5",
            "device=cpu")  # fmt: skip
    every = run_solve(_compose(*args[:4], "device=cpu"), output_dir=tmp_path)  # all 32
    sol = run_solve(_compose(*args, "distinct=0.1"), output_dir=tmp_path)
    assert bool(sol.success.all())
    D = wrapped_distances(sol.q.double())[0] + 1e3 * torch.eye(5, dtype=torch.float64)
    assert bool((D >= 0.1).all())  # five different solutions
    S = every.q.shape[-2]
    near = wrapped_distances(every.q.double())[0] + 1e3 * torch.eye(S, dtype=torch.float64)
    assert bool((near < 0.1).any())  # refined samples of this goal hold near-duplicates
    # the five are among the refined samples (the same draw, reordered)
    to_all = wrapped_distances(torch.cat([sol.q, every.q], -2).double())[0][:5, 5:]
    assert bool((to_all.amin(-1) < 1e-6).all())
    assert "5/5 within 1 mm" in capsys.readouterr().out


@pytest.mark.slow
def test_a_long_solve_stays_flat():
    """benchmarks/solve_soak.py: 10,000 goals of every kind, GoalError only for invalid ones,
    peak RSS at the end within 10 % of the peak after 1,000 goals (about 1-2 minutes)."""
    from pathlib import Path

    if not pretrained_path().is_file():
        pytest.skip("no shipped checkpoint in this checkout")
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "solve_soak.py"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run(
        [sys.executable, str(script), "--goals", "10000"], capture_output=True, text=True, env=env
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert out.stdout.strip().endswith("ok") and "10000 goals" in out.stdout


def _bench_module(name: str = "solve"):
    """A script of benchmarks/ imported as a module."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_solve_benchmark_stage_split_times_the_real_pipeline(monkeypatch):
    """benchmarks/solve.py's stage split: ggik refined and random restarts run stage by stage
    give the solvers' own results (else it raises), with every stage timed and the LM
    iterations counted."""
    bench = _bench_module()
    robot = ggik.load_robot("ur10").double()
    T = robot.fk(robot.sample(3, torch.Generator().manual_seed(5)))
    solver = IKSolver(OracleCVAE([robot]))
    g = bench.split_ggik(solver, robot, T, 4, seed=0)
    r = bench.split_random(robot, T, 4, seed=0)
    for row in (g, r):
        assert row["goals"] == 3 and row["S"] == 4
        stages = [row[f"ms_{k}"] for k in ("sampling", "recovery", "refinement", "rest")]
        assert all(v >= 0 for v in stages) and row["ms_total"] == pytest.approx(sum(stages))
        assert row["ms_refinement"] > 0 and row["iterations"] >= 1
        assert 0 <= row["converged"] <= 1 and row["success_1mm"] == 1.0
    assert g["ms_sampling"] > 0 and r["ms_recovery"] == 0
    # near-exact oracle samples need fewer LM steps than random starts
    assert g["iterations"] < r["iterations"]
    table = bench.split_table([g, r])
    assert "ggik refined" in table and "median LM iters" in table
    # a staged pipeline that differs from the solver's is caught, not timed
    one_step = bench.refine
    monkeypatch.setattr(bench, "refine", lambda robot, q, T: one_step(robot, q, T, max_iters=1))
    with pytest.raises(AssertionError, match="differs from IKSolver.solve"):
        bench.split_ggik(solver, robot, T, 4, seed=0)


def test_single_goal_benchmark_splits_a_call_and_restores_what_it_wraps(capsys):
    """benchmarks/single_goal.py: the stages of one goal's solve are timed where they run
    (learned seeds only for ggik, the refinement for both, its steps counted), the table is
    printed, and the wrapped functions are the package's own again afterwards."""
    import ggik.solve.seeding as seeding

    bench = _bench_module("single_goal")
    refine_module = bench.refine_module
    saved = (seeding._refine, refine_module.refine)
    robot = ggik.load_robot("ur10").double()
    T = robot.fk(robot.sample(1, torch.Generator().manual_seed(6)))[0]
    solver = IKSolver(OracleCVAE([robot]))
    with bench.Stages(solver, time.perf_counter) as stages:
        solver.solve(robot, T, 8, k=2, refine=True)
        learned = dict(stages.times)
        assert learned["learned seeds"] > 0 and learned["refinement"] > 0
        assert len(stages.steps) == 1 and stages.steps[0] >= 1
        stages.reset()
        random_restart_ik(robot, T, 8, k=2)
        assert stages.times["learned seeds"] == 0 and stages.times["refinement"] > 0
    assert (seeding._refine, refine_module.refine) == saved
    assert "sample_configurations" not in vars(solver)
    assert bench.main(["--arms", "ur10", "--goals", "2", "--k", "2", "--clock", "wall"]) == 0
    out = capsys.readouterr().out
    assert "| ur10 | ggik refined      | 2 |" in out and "random_restart_ik" in out
    assert (seeding._refine, refine_module.refine) == saved


@pytest.mark.slow
def test_compiled_benchmark_compares_eager_and_compiled_steps(capsys):
    """benchmarks/compiled.py: the refinement step under torch.compile reaches the eager
    step's configurations (the table's largest difference) and the table is printed (it
    compiles: slow)."""
    bench = _bench_module("compiled")
    argv = ["--arms", "panda", "--steps", "2", "--rounds", "1", "--no-sampling", "--clock", "wall"]
    assert bench.main(argv) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if "refinement step" in line)
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[0] == "panda" and float(cells[2]) > 0 and float(cells[3]) > 0
    assert float(cells[-1]) < 1e-9


DEFERRED_IMPORTS = """
import sys
import ggik, torch

def dynamo():
    return type(sys.modules["torch._dynamo"]).__name__

assert dynamo() == "_Deferred", dynamo()
solver = ggik.IKSolver.pretrained()
sol = solver.solve("panda", [[0, 1, 0, 0.4], [1, 0, 0, 0.1], [0, 0, -1, 0.5], [0, 0, 0, 1]],
                   num_samples=8, k=2, refine=True)
assert bool(sol.success.all())
# neither the compiler front end nor the URDF reader (trimesh, scipy) was imported for it
assert dynamo() == "_Deferred", ("solve", dynamo())
assert not [m for m in ("yourdfpy", "trimesh") if m in sys.modules]
# code that walks sys.modules reading dunders does not import it (inspect.getmodule does so
# in the middle of torch.distributed's imports, where importing it would be circular)
import inspect
import torch.distributed.tensor
assert inspect.getmodule(ggik.load_robot).__name__ == "ggik.robots"
assert dynamo() == "_Deferred", ("walk", dynamo())
# the first use imports torch._dynamo for real, and everything that uses it works
import torch._dynamo
assert torch._dynamo.is_compiling() is False and dynamo() == "module"
f = torch.compile(lambda x: torch.sin(x) + 1, backend="eager")
x = torch.linspace(0, 1, 5)
assert torch.equal(f(x), torch.sin(x) + 1)
import torch_geometric
assert torch_geometric.is_torch_instance(torch.nn.Linear(1, 1), torch.nn.Module)
print("ok")
"""

SUBMODULE_FIRST = """
import sys
import ggik
import torch._dynamo.config as config  # a submodule before any attribute of the package
assert hasattr(config, "cache_size_limit")
assert type(sys.modules["torch._dynamo"]).__name__ == "module"
import torch
assert torch._dynamo is sys.modules["torch._dynamo"] and torch._dynamo.config is config
print("ok")
"""


@pytest.mark.parametrize("script", [DEFERRED_IMPORTS, SUBMODULE_FIRST], ids=["solve", "submodule"])
def test_the_solver_starts_without_the_compiler_and_urdf_imports(tmp_path, script):
    """import ggik defers torch._dynamo (torch_geometric imports it eagerly: 2-3 s) and the
    built-in robots load from their chain table, without yourdfpy (~2 s); torch.compile,
    PyG's compile checks and a submodule import still get the real module."""
    if script is DEFERRED_IMPORTS and not pretrained_path().is_file():
        pytest.skip("no shipped checkpoint in this checkout")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=tmp_path, env=env)  # fmt: skip
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    assert out.stdout.strip().splitlines()[-1] == "ok"
