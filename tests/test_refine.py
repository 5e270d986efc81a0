"""The Levenberg–Marquardt polish and the random-restart baseline."""

from __future__ import annotations

import math

import pytest
import torch

import ggik
from ggik.metrics import pose_errors
from ggik.solve import GoalError, random_restart_ik, refine
from ggik.solve.refine import geometric_jacobian

ROBOTS = ggik.list_robots()


@pytest.fixture(scope="module")
def robots():
    return {name: ggik.load_robot(name).double() for name in ROBOTS}


@pytest.mark.parametrize("name", ROBOTS)
def test_geometric_jacobian_matches_autograd(robots, name):
    robot = robots[name]
    q = robot.sample(3, torch.Generator().manual_seed(1))
    for qi in q:
        origins, zs = robot.frames(qi)
        J = geometric_jacobian(origins, zs)
        dT = torch.autograd.functional.jacobian(robot.fk_canonical, qi)  # (4, 4, dof)
        R = robot.fk_canonical(qi)[:3, :3]
        # angular velocity: vee(dR/dq_i Rᵀ)
        W = torch.einsum("abi,cb->iac", dT[:3, :3], R)
        omega = torch.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], -1).T
        torch.testing.assert_close(J[:3], dT[:3, 3], atol=1e-12, rtol=0)
        torch.testing.assert_close(J[3:], omega, atol=1e-12, rtol=0)


def test_random_restarts_solve_random_reachable_goals(robots, one_thread):
    """≥ 99.5 % of random reachable goals solved within 1 mm / 0.1° from random starts."""
    solved, total = 0, 0
    for i, name in enumerate(ROBOTS):
        robot = robots[name]
        g = torch.Generator().manual_seed(100 + i)
        T_goal = robot.fk(robot.sample(40, g))
        sol = random_restart_ik(robot, T_goal, num_samples=32, generator=g)
        assert sol.q.shape == (40, 32, robot.dof)
        assert bool(sol.within_limits.all())
        solved += int(sol.any_success.sum())
        total += 40
        # the reported errors are those of the returned configurations
        pos, rot = pose_errors(robot.fk(sol.q), T_goal[:, None])
        torch.testing.assert_close(sol.position_error, pos)
        torch.testing.assert_close(sol.rotation_error, rot)
    assert solved / total >= 0.995, f"solved {solved} of {total}"


@pytest.mark.parametrize("name", ["panda", "lwa4p", "ur10"])
def test_refine_respects_joint_limits_and_converges_from_nearby(robots, name):
    robot = robots[name]
    g = torch.Generator().manual_seed(7)
    q_true = robot.sample(64, g)
    T_goal = robot.fk(q_true)
    # start near the answer but pushed partly outside the limits
    q0 = q_true + 0.3 * torch.randn(q_true.shape, generator=g, dtype=torch.float64)
    q0[:8] = robot.upper + 0.5
    res = refine(robot, q0, T_goal)
    assert bool(robot.within_limits(res.q, tol=0).all())
    assert res.converged[8:].float().mean() >= 0.9
    conv = res.converged
    assert bool((res.position_error[conv] <= 1e-5).all())
    assert bool((res.rotation_error[conv] <= 1e-4).all())
    pos, rot = pose_errors(robot.fk(res.q), T_goal)
    torch.testing.assert_close(res.position_error, pos)
    torch.testing.assert_close(res.rotation_error, rot)


@pytest.mark.parametrize("rot_weight", [0.1, 10.0])
def test_rot_weight_scales_the_rotation_rows_and_still_converges(robots, rot_weight):
    """The rotation half of the residual and of the Jacobian are weighted alike, and the
    tolerance is the same in radians whatever the weight."""
    robot = robots["panda"]
    g = torch.Generator().manual_seed(8)
    q_true = robot.sample(32, g)
    q0 = q_true + 0.2 * torch.randn(q_true.shape, generator=g, dtype=torch.float64)
    T_goal = robot.fk(q_true)
    res = refine(robot, q0, T_goal, rot_weight=rot_weight)
    plain = refine(robot, q0, T_goal)
    assert res.converged.float().mean() >= 0.9
    assert bool((res.rotation_error[res.converged] <= 1e-4).all())
    assert bool((res.position_error[res.converged] <= 1e-5).all())
    assert not torch.equal(res.iterations, plain.iterations)  # the weight reaches the steps


def test_wide_joints_wrap_instead_of_sticking(robots):
    # The UR10's elbow spans exactly ±π: a start at +π must be able to continue to −π + ε.
    robot = robots["ur10"]
    q_true = torch.tensor([0.3, -1.0, -math.pi + 0.2, 0.5, 1.0, -0.4], dtype=torch.float64)
    q0 = q_true.clone()
    q0[2] = math.pi - 0.1
    res = refine(robot, q0, robot.fk(q_true))
    assert bool(res.converged)
    assert bool(robot.within_limits(res.q, tol=0))


def _goals_and_starts(robot, seed: int, goals: int, starts: int):
    """(goals, 4, 4) reachable goals, (goals, starts, dof) random starts and the generator that
    drew them, seeded with ``seed``."""
    g = torch.Generator().manual_seed(seed)
    T_goal = robot.fk(robot.sample(goals, g))
    return T_goal, robot.sample(goals * starts, g).reshape(goals, starts, robot.dof), g


def test_refine_batched_equals_single(robots):
    robot = robots["kuka"]
    T_goal, q0, _ = _goals_and_starts(robot, seed=11, goals=3, starts=5)
    batched = refine(robot, q0, T_goal)
    for b in range(3):
        for s in range(5):
            single = refine(robot, q0[b, s], T_goal[b])
            # not bit for bit: float64 kernels may round a tensor's tail differently (AVX2),
            # and the LM steps carry that ulp along
            torch.testing.assert_close(batched.q[b, s], single.q, atol=1e-8, rtol=0)
            assert int(batched.iterations[b, s]) == int(single.iterations)


def test_refine_keeps_dtype_and_stops_at_once_when_exact():
    robot = ggik.load_robot("panda")  # float32
    q = robot.sample(4, torch.Generator().manual_seed(0))
    T = robot.fk(q.double())
    res = refine(robot, q, T)
    assert res.q.dtype == torch.float32 and res.position_error.dtype == torch.float32
    # float32 starting angles are ~1e-7 off; at most a step or two fixes that
    assert int(res.iterations.max()) <= 2
    assert bool(res.converged.all())


def test_refine_unreachable_goal_returns_best_effort(robots):
    robot = robots["panda"]
    T = torch.eye(4, dtype=torch.float64)
    T[0, 3] = 5.0
    res = refine(robot, robot.sample(4), T.expand(4, 4, 4))
    assert not bool(res.converged.any())
    assert bool(torch.isfinite(res.q).all())
    assert bool((res.position_error > 3.0).all())
    sol = random_restart_ik(robot, T, num_samples=4)
    assert sol.q.shape == (4, 7) and not bool(sol.success.any())


def test_refine_and_restarts_keep_the_shape_that_was_asked(robots):
    robot = robots["panda"]
    T, q0, g = _goals_and_starts(robot, seed=3, goals=2, starts=5)
    batched = refine(robot, q0, T)
    one = refine(robot, q0[0], T[0])  # (S, dof) with one (4, 4) goal
    assert one.q.shape == (5, 7) and one.position_error.shape == one.converged.shape == (5,)
    torch.testing.assert_close(one.q, batched.q[0], atol=1e-12, rtol=0)
    single = refine(robot, q0[0, 0], T[0].numpy())  # (dof,) and a numpy goal
    assert single.q.shape == (7,) and single.position_error.shape == ()
    # one (4, 4) goal for a whole (B, S, dof) batch, nested lists
    assert refine(robot, q0, T[0].tolist()).q.shape == (2, 5, 7)
    for shape in ((0, 7), (0, 5, 7), (2, 0, 7)):
        empty = refine(robot, torch.zeros(shape, dtype=torch.float64), T[0])
        assert empty.q.shape == shape and empty.iterations.shape == shape[:-1]
    assert refine(robot, torch.zeros(0, 5, 7), T[:0]).q.shape == (0, 5, 7)

    sol = random_restart_ik(robot, T[0], num_samples=6, k=4, generator=g)
    assert sol.q.shape == (4, 7) and sol.success.shape == sol.position_error.shape == (4,)
    assert sol.T_ee.shape == (4, 4, 4) and not sol.batched
    empty = random_restart_ik(robot, T[:0], num_samples=6)
    assert empty.q.shape == (0, 6, 7) and empty.success.shape == (0, 6)


def test_bad_goals_for_refine_raise_goal_errors(robots):
    robot = robots["panda"]
    q = robot.sample(3)
    T = robot.fk(q)
    bad = T.clone()
    bad[1, 0, 3] = float("nan")
    with pytest.raises(GoalError, match="NaN or inf"):
        refine(robot, q, bad)
    with pytest.raises(GoalError, match="rigid"):
        refine(robot, q, 2 * T)
    with pytest.raises(GoalError, match="shape"):
        refine(robot, q, torch.eye(3))
    with pytest.raises(GoalError, match="numbers"):
        refine(robot, q, [["a"] * 4] * 4)
    with pytest.raises(ValueError, match="num_samples"):
        random_restart_ik(robot, T, num_samples=0)
    with pytest.raises(ValueError, match="k must be"):
        random_restart_ik(robot, T, num_samples=4, k=5)


def test_bad_input_raises_clear_errors(robots):
    robot = robots["panda"]
    with pytest.raises(ValueError, match="shape"):
        refine(robot, torch.zeros(3, 6), torch.eye(4))
    with pytest.raises(ValueError, match="does not"):
        refine(robot, torch.zeros(2, 3, 7), torch.eye(4).expand(5, 4, 4))
    T = torch.eye(4)
    T[0, 0] = float("nan")
    with pytest.raises(GoalError, match="NaN"):
        random_restart_ik(robot, T)
    with pytest.raises(GoalError, match="rigid"):
        random_restart_ik(robot, 2 * torch.eye(4))


def test_one_lm_step_is_what_refine_takes_in_one_iteration():
    """``_lm_step`` (the step ``refine`` iterates, also what benchmarks/compiled.py compiles):
    one iteration of ``refine`` is one step from the projected starts; accepted rows lower
    their cost and shrink λ, rejected rows stay where they were and grow it."""
    import importlib

    R = importlib.import_module("ggik.solve.refine")
    robot = ggik.load_robot("ur10").double()  # joints that wrap, and ones that clamp
    gen = torch.Generator().manual_seed(7)
    q = robot.sample(16, gen) * 1.3  # some starts outside the limits
    T = robot.fk(robot.sample(1, gen))[0]
    one = refine(robot, q, T, max_iters=1)
    lower, upper = robot.lower, robot.upper
    consts = R._step_constants(lower, upper, robot.dof, R._wrapping(lower, upper))
    goal = robot.canonical_from_base(T)[:3].expand(16, 3, 4).contiguous()
    q0 = R._project(q, lower, upper, consts[2])
    pose, frames = robot.pose_and_frames(q0)
    e = R._residual(pose, goal, 1.0)
    cost, lam = (e * e).sum(-1), torch.full((16,), 1e-2, dtype=torch.float64)
    stall = torch.zeros(16, dtype=torch.long)
    q1, e1, cost1, lam1, frames1, _ = R._lm_step(robot, q0, e, cost, lam, frames, goal, stall,
                                                 consts, 1.0)  # fmt: skip
    assert torch.equal(q1, one.q)
    accepted = cost1 < cost
    assert accepted.any() and bool((cost1 <= cost).all())
    assert torch.equal(lam1 < lam, accepted) and torch.equal((q1 != q0).any(-1), accepted)
    assert torch.equal(frames1, robot.pose_and_frames(q1)[1])
    assert bool(robot.within_limits(q1).all())
