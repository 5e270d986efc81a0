"""Where the refined solver starts (ggik.solve.seeding) and stopping a goal at k solutions:
never worse than random restarts where the learned samples are poor, k-stopping keeps every
goal's success, option errors."""

from __future__ import annotations

import pytest
import torch
from torch import nn

import ggik
from ggik.evaluate import count_distinct
from ggik.graph import points
from ggik.metrics import greedy_distinct
from ggik.solve import IKSolver, random_restart_ik, refine
from ggik.solve.seeding import SEEDINGS, Seeding, resolve_seeding

pytestmark = pytest.mark.usefixtures("one_thread")


class CornerCVAE(nn.Module):
    """A stand-in model whose every sample is the robot's lower-limit corner: learned samples
    that are as poor as they get (all alike, on every limit at once)."""

    def __init__(self, robot):
        super().__init__()
        self.robot = robot.double()
        self.weight = nn.Parameter(torch.zeros(1, dtype=torch.float64))

    def sample(self, partial, num_samples, generator=None, batch_invariant=False):
        corner = points(self.robot, self.robot.lower.double())  # (N, 3)
        return corner.repeat(num_samples, partial.num_graphs, 1)


@pytest.fixture(scope="module")
def panda():
    return ggik.load_robot("panda").double()


@pytest.fixture(scope="module")
def goals(panda):
    return panda.fk(panda.sample(8, torch.Generator().manual_seed(11)))


def gen(seed=0):
    return torch.Generator().manual_seed(seed)


def test_seeding_splits_and_presets():
    assert Seeding().split(32) == (2, 30)
    assert Seeding(learned=0.0).split(5) == (0, 5)
    assert Seeding(learned=1.0).split(5) == (5, 0)
    assert Seeding(learned=1e-9).split(4) == (1, 3)  # a share > 0 draws at least one
    assert Seeding(learned=0.5).split(1) == (1, 0)
    assert SEEDINGS["learned"] == Seeding(learned=1.0, fallback_rounds=0)
    assert resolve_seeding("mixed") == SEEDINGS["mixed"]
    assert resolve_seeding("uniform", learned=0.5) == Seeding(learned=0.5)
    assert resolve_seeding(Seeding(0.1, 3), fallback_rounds=0) == Seeding(0.1, 0)


@pytest.mark.parametrize(
    "make, says",
    [
        (lambda: Seeding(learned=1.5), "learned"),
        (lambda: Seeding(learned=-0.1), "learned"),
        (lambda: Seeding(learned=True), "learned"),
        (lambda: Seeding(learned="half"), "learned"),
        (lambda: Seeding(fallback_rounds=-1), "fallback_rounds"),
        (lambda: Seeding(fallback_rounds=1.5), "fallback_rounds"),
        (lambda: resolve_seeding("smart"), "seeding must be one of"),
        (lambda: resolve_seeding(3), "seeding must be one of"),
        (lambda: resolve_seeding("mixed", learned=2), "learned"),
    ],
)
def test_bad_seedings_raise_value_errors_naming_the_setting(make, says):
    with pytest.raises(ValueError, match=says):
        make()


def test_bad_solve_and_refine_options(panda, goals):
    solver = IKSolver(CornerCVAE(panda))
    with pytest.raises(ValueError, match="seeding must be one of"):
        solver.solve(panda, goals, num_samples=4, refine=True, seeding="best")
    with pytest.raises(ValueError, match="stop_at_k"):
        solver.solve(panda, goals, num_samples=4, refine=True, k=2, stop_at_k="yes")
    q = panda.sample(4, gen())
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="stop_after"):
            refine(panda, q, goals[0], stop_after=bad)
    with pytest.raises(ValueError, match="stop_distance"):
        refine(panda, q, goals[0], stop_after=1, stop_distance=0.0)


def test_mixed_seeding_is_never_worse_than_random_restarts_with_poor_samples(panda, goals):
    """With learned samples that lead nowhere, the default seeding still solves every goal the
    baseline solves and finds at least as many different solutions per goal."""
    solver = IKSolver(CornerCVAE(panda))
    S = 8
    baseline = random_restart_ik(panda, goals, S, generator=gen(1))
    learned = solver.solve(panda, goals, S, refine=True, seeding="learned", generator=gen(1))
    mixed = solver.solve(panda, goals, S, refine=True, generator=gen(1))
    solved = {name: int(sol.any_success.sum()) for name, sol in
              (("baseline", baseline), ("learned", learned), ("mixed", mixed))}  # fmt: skip
    assert solved["learned"] < solved["baseline"], solved  # the stand-in really is poor
    assert solved["mixed"] >= solved["baseline"], solved
    assert solved["mixed"] == goals.shape[0], solved

    def distinct(sol):
        return float(count_distinct(sol.q, sol.success, 0.1).double().mean())

    assert distinct(learned) <= 1.0  # every learned sample is the same start
    assert distinct(mixed) >= distinct(baseline) - 1.0  # same seed count, a sixteenth wasted
    assert distinct(mixed) > distinct(learned)


def test_fallback_rounds_fill_goals_short_of_k_solutions(panda, goals):
    solver = IKSolver(CornerCVAE(panda))
    kw = dict(num_samples=4, k=3, refine=True, distinct=0.1)
    none = solver.solve(panda, goals, seeding=Seeding(1.0, 0), generator=gen(2), **kw)
    fallback = solver.solve(panda, goals, seeding=Seeding(1.0, 3), generator=gen(2), **kw)
    c0 = count_distinct(none.q, none.success, 0.1)
    c1 = count_distinct(fallback.q, fallback.success, 0.1)
    assert int(c0.max()) <= 1  # only the corner's one solution (if any)
    assert bool((c1 >= c0).all()) and int(c1.sum()) > int(c0.sum()) + goals.shape[0]
    assert bool(fallback.any_success.all())


def test_a_round_without_a_new_solution_ends_the_fallback(panda, goals, monkeypatch):
    """With ``distinct`` wider than any two configurations are apart, a goal never has more
    than one different solution: after one round that adds none, it leaves the fallback
    (rounds for goals without any solution go on)."""
    import ggik.solve.seeding as seeding

    calls = []

    def counted(robot, q, T, **kw):
        calls.append(q.shape[0])
        return refine(robot, q, T, **kw)

    monkeypatch.setattr(seeding, "_refine", counted)
    solver = IKSolver(CornerCVAE(panda))
    sol = solver.solve(panda, goals[:3], 8, k=2, refine=True, distinct=10.0,
                       seeding=Seeding(0.0, 3), generator=gen(5))  # fmt: skip
    assert bool(sol.any_success.all())
    # the first refinement, then one round for every goal (short of k = 2), then none
    assert calls == [3, 3], calls


def test_the_first_fallback_check_reads_the_refinements_errors(panda, goals, monkeypatch):
    """The check after the first refinement counts each goal's solutions from ``refine``'s own
    errors (no second FK and scoring), the same counts as scoring the configurations anew."""
    import ggik.models.inference as inference
    import ggik.solve.seeding as seeding

    seen, scored = [], []

    def counted(robot, q, T, k, distance, errors=None):
        count = solutions(robot, q, T, k, distance, errors)
        before = len(scored)
        seen.append((errors is not None, count, solutions(robot, q, T, k, distance)))
        del scored[before:]  # (the rescoring for the comparison does not count)
        return count

    solutions = seeding._solutions
    monkeypatch.setattr(seeding, "_solutions", counted)
    score = inference.score_joints
    monkeypatch.setattr(inference, "score_joints", lambda *a: scored.append(1) or score(*a))
    solver = IKSolver(CornerCVAE(panda))
    solver.solve(panda, goals[:4], 8, k=3, refine=True, distinct=0.1, seeding=Seeding(0.0, 1),
                 generator=gen(4))  # fmt: skip
    assert seen and seen[0][0] and not any(given for given, _, _ in seen[1:])
    for _, count, rescored in seen:
        assert torch.equal(count, rescored)
    assert int(seen[0][1].sum()) > 0
    # scoring: the one round's pool for the goals short of k, and the solve's final sort
    assert len(scored) == 1 + int((seen[0][1] < 3).any())


def test_uniform_seeding_does_not_use_the_model(panda, goals):
    class Refuses(CornerCVAE):
        def sample(self, *args, **kwargs):
            raise AssertionError("the model was asked for samples")

    sol = IKSolver(Refuses(panda)).solve(panda, goals[:2], 6, refine=True, seeding="uniform")
    assert sol.q.shape == (2, 6, 7) and bool(sol.any_success.all())


def test_mixed_seeding_batch_equals_single(panda, goals):
    """The uniform seeds of a round are shared by all goals: a goal's result does not depend
    on its batch mates (with fallback rounds that only some goals need)."""
    solver = IKSolver(CornerCVAE(panda))
    kw = dict(num_samples=6, k=4, refine=True, distinct=0.1, seeding=Seeding(0.5, 2))
    batch = solver.solve(panda, goals[:4], generator=gen(3), **kw)
    for b in range(4):
        one = solver.solve(panda, goals[b], generator=gen(3), **kw)
        torch.testing.assert_close(one.q, batch.q[b], atol=1e-9, rtol=0)


def test_stop_at_k_keeps_every_goal_solved_and_stops_early(panda, goals):
    solver = IKSolver(CornerCVAE(panda))
    kw = dict(num_samples=12, k=3, refine=True, seeding="uniform", generator=None)
    full = solver.solve(panda, goals, **{**kw, "generator": gen(4)}, stop_at_k=False)
    early = solver.solve(panda, goals, **{**kw, "generator": gen(4)})
    assert torch.equal(full.any_success, early.any_success)
    # goals stop with k different solutions where the full run has them
    same = 1e-3
    have = greedy_distinct(full.q, full.success, same).sum(-1)
    got = greedy_distinct(early.q, early.success, same).sum(-1)
    assert bool((got >= torch.clamp(have, max=3)).all())


def test_refine_stop_after_ends_goals_once_k_converged(panda):
    g = gen(5)
    T = panda.fk(panda.sample(5, g))
    q0 = panda.sample(5 * 16, g).view(5, 16, 7)
    full = refine(panda, q0, T)
    early = refine(panda, q0, T, stop_after=2, stop_distance=0.05)
    assert int(early.iterations.sum()) < int(full.iterations.sum())
    for b in range(5):
        kept = greedy_distinct(full.q[b : b + 1], full.converged[b : b + 1], 0.05).sum()
        if kept >= 2:  # stopped: two different solutions, no more steps than the full run
            found = greedy_distinct(early.q[b : b + 1], early.converged[b : b + 1], 0.05)
            assert int(found.sum()) >= 2
            assert int(early.iterations[b].max()) <= int(full.iterations[b].max())
        else:  # never stopped: exactly the full run
            torch.testing.assert_close(early.q[b], full.q[b], atol=1e-9, rtol=0)
    # a sample's path does not depend on when the others stop: converged ones agree
    both = early.converged & full.converged
    torch.testing.assert_close(early.q[both], full.q[both], atol=1e-9, rtol=0)


def test_random_restarts_stop_at_k_keeps_success(panda, goals):
    full = random_restart_ik(panda, goals, 16, k=2, generator=gen(6), stop_at_k=False)
    early = random_restart_ik(panda, goals, 16, k=2, generator=gen(6))
    assert torch.equal(full.any_success, early.any_success)
    assert early.q.shape == full.q.shape == (8, 2, 7)


def test_cli_seeding_options(tmp_path, capsys):
    from hydra import compose, initialize_config_dir
    from test_solve import save_tiny_checkpoint

    from ggik.solve.cli import run as run_solve
    from ggik.train import config_dir

    ckpt = save_tiny_checkpoint(tmp_path / "tiny.ckpt")

    def cfg(*overrides):
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            return compose(config_name="solve", overrides=[
                f"ckpt={ckpt}", "robot=panda", "pose=[0.4,0.1,0.5,0,1,0,0]", "num_samples=6",
                "refine=true", "device=cpu", *overrides])  # fmt: skip

    sol = run_solve(cfg("seeding=uniform", "fallback_rounds=0", "k=2"), output_dir=tmp_path)
    assert sol.q.shape == (1, 2, 7)  # the CLI keeps the goal dimension
    assert "seeding Seeding(learned=0.0, fallback_rounds=0)" in capsys.readouterr().out
    with pytest.raises(ValueError, match="learned"):
        run_solve(cfg("learned=1.5"), output_dir=tmp_path)
    with pytest.raises(ValueError, match="stop_at_k"):
        run_solve(cfg("stop_at_k=maybe"), output_dir=tmp_path)
