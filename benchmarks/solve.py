"""Solving speed and quality: ggik (raw and refined) beside numerical IK, in one run.

    python benchmarks/solve.py [--ckpt PATH] [--robots panda ur10] [--goals 20]
                               [--ikpy-goals 5] [--threads 2] [--seed 0] [--random-model default]

(``ckpt=PATH`` works too.) Methods, each asked for S = 1 and S = 32 solutions per goal:

* ``ggik raw``: :meth:`ggik.IKSolver.solve` (partial graph, one batched CVAE pass, joint
  recovery, FK, errors, sort);
* ``ggik refined``: the same with ``refine=True`` (batched Levenberg–Marquardt polish of every
  sample inside the joint limits, ``ggik.solve.refine``);
* ``random-restart LM``: the same polish from S configurations uniform within the limits
  (``ggik.solve.random_restart_ik``), i.e. the numerical baseline without the model;
* ``pytorch-kinematics``: its batched ``PseudoInverseIK`` (damped least squares, S uniform
  retries, joint limits enforced, 100 iterations, tolerances 1e-5 m / 1e-4 rad);
* ``ikpy``: ``Chain.inverse_kinematics_frame`` (scipy, one solution per call) from S uniform
  starts, on the first ``--ikpy-goals`` goals only (it is slow).

Figures per method: success rate (share of goals with a solution within 1 cm / 1° and within
1 mm / 0.1°; every method's solutions are checked with ggik's FK and metrics), distinct
solutions per goal (successful at 1 mm / 0.1°, pairwise ≥ 0.1 rad apart in wrapped joint
space; for ggik raw at 1 cm / 1°), wall time per goal solving one goal per call (mean over the
goals) and all goals in one call (batched), and time ratios against ggik refined.

Without ``--ckpt`` the model has RANDOM WEIGHTS (``--compare``: the shipped model): the timings
are real, its accuracy is not. On a shared CPU compare the rows of one run, not numbers across
runs.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
import warnings

os.environ.setdefault("MALLOC_MMAP_THRESHOLD_", "1073741824")
os.environ.setdefault("MALLOC_TRIM_THRESHOLD_", "1073741824")

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch_geometric  # noqa: E402

import ggik  # noqa: E402
from ggik.evaluate import count_distinct  # noqa: E402
from ggik.evaluate.report import markdown_table  # noqa: E402
from ggik.metrics import greedy_distinct, is_success, pose_errors  # noqa: E402
from ggik.models.inference import score_joints  # noqa: E402
from ggik.robots import builtin_urdf_path  # noqa: E402
from ggik.solve import IKSolver, random_restart_ik, refine  # noqa: E402
from ggik.solve.seeding import DEFAULT_SEEDING, resolve_seeding  # noqa: E402
from ggik.solve.solution import REFINED_TOL, sort_solutions  # noqa: E402

SAMPLE_COUNTS = (1, 32)
#: --clock: the wall clock, or the process's CPU time (on a core shared with other work the
#: wall clock also counts the time the process waited for it)
CLOCK = {"wall": time.perf_counter, "cpu": time.process_time}


def build_solver(ckpt: str | None, random_model: str, seed: int) -> tuple[IKSolver, str]:
    if ckpt:
        return IKSolver.from_checkpoint(ckpt), f"checkpoint {ckpt}"
    from ggik.models import CVAE, PAPER_CONFIG

    torch.manual_seed(seed)
    config = PAPER_CONFIG if random_model == "paper" else {}
    cvae = CVAE(arch="egnn", **config).eval()
    return IKSolver(cvae), f"RANDOM WEIGHTS ({random_model} size): accuracy meaningless"


class Method:
    """One IK method: ``solve(T (G, 4, 4) float64, S) -> q (G, S, dof) float64``."""

    def __init__(self, name: str, robot, fn, goals: int | None = None):
        self.name, self.robot, self.fn, self.goals = name, robot, fn, goals

    def __call__(self, T, S):
        return self.fn(T, S)


def ggik_methods(solver, robot, seed):
    def run(refine):
        def fn(T, S):
            gen = torch.Generator().manual_seed(seed)
            sol = solver.solve(robot, T, num_samples=S, refine=refine, generator=gen)
            return sol.q.double()

        return fn

    return [Method("ggik raw", robot, run(False)), Method("ggik refined", robot, run(True))]


def random_restart_method(robot, seed):
    def fn(T, S):
        gen = torch.Generator().manual_seed(seed)
        return random_restart_ik(robot, T, S, generator=gen).q

    return Method("random-restart LM", robot, fn)


def pk_method(robot):
    import pytorch_kinematics as pk

    with open(builtin_urdf_path(robot.name)) as f:
        chain = pk.build_serial_chain_from_urdf(f.read(), robot.ee_link, robot.base_link)
    chain = chain.to(dtype=torch.float64)
    limits = torch.stack([robot.lower, robot.upper], -1).double()
    solvers = {}

    def fn(T, S):
        if S not in solvers:
            solvers[S] = pk.PseudoInverseIK(
                chain, num_retries=S, joint_limits=limits, max_iterations=100,
                pos_tolerance=1e-5, rot_tolerance=1e-4, early_stopping_any_converged=False,
            )  # fmt: skip
        sol = solvers[S].solve(pk.Transform3d(matrix=T, dtype=torch.float64))
        return sol.solutions.double()

    return Method("pytorch-kinematics", robot, fn)


def ikpy_method(robot, seed, goals):
    import ikpy.chain

    path = str(builtin_urdf_path(robot.name))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        probe = ikpy.chain.Chain.from_urdf_file(path, base_elements=[robot.base_link])
        mask = [getattr(link, "joint_type", None) in ("revolute", "continuous") for link in
                probe.links]  # fmt: skip
        chain = ikpy.chain.Chain.from_urdf_file(
            path, base_elements=[robot.base_link], active_links_mask=mask
        )
    active = np.array(mask)
    lower, upper = robot.lower.double().numpy(), robot.upper.double().numpy()

    def fn(T, S):
        rng = np.random.default_rng(seed)
        out = np.zeros((T.shape[0], S, robot.dof))
        for g in range(T.shape[0]):
            for s in range(S):
                start = np.zeros(len(active))
                start[active] = lower + rng.random(robot.dof) * (upper - lower)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    full = chain.inverse_kinematics_frame(
                        T[g].numpy(), initial_position=start, orientation_mode="all"
                    )
                out[g, s] = full[active]
        return torch.from_numpy(out)

    return Method("ikpy", robot, fn, goals=goals)


def measure(method: Method, T: torch.Tensor, S: int) -> dict:
    robot = method.robot
    G = T.shape[0] if method.goals is None else min(method.goals, T.shape[0])
    T = T[:G]
    method(T[:1], S)  # warm-up (caches, graph structure, first-call allocations)
    times = []
    for g in range(G):
        start = time.perf_counter()
        method(T[g : g + 1], S)
        times.append(time.perf_counter() - start)
    one_per_call = statistics.median(times)
    start = time.perf_counter()
    q = method(T, S)
    batched = (time.perf_counter() - start) / G
    pos, rot = pose_errors(robot.fk(q), T[:, None])
    in_limits = robot.within_limits(q, tol=1e-6)
    raw_ok = is_success(pos, rot, 10.0, 1.0) & in_limits
    ok = is_success(pos, rot, 1.0, 0.1) & in_limits
    distinct_mask = raw_ok if method.name == "ggik raw" else ok
    return {
        "method": method.name,
        "robot": robot.name,
        "S": S,
        "goals": G,
        "success_1cm": float(raw_ok.any(-1).double().mean()),
        "success_1mm": float(ok.any(-1).double().mean()),
        "distinct": float(count_distinct(q, distinct_mask, 0.1).double().mean()),
        "ms_per_goal": 1000 * one_per_call,
        "ms_per_goal_batched": 1000 * batched,
    }


def _clock(stages: dict, name: str, fn):
    start = time.perf_counter()
    out = fn()
    stages[name] = stages.get(name, 0.0) + time.perf_counter() - start
    return out


def _finish(robot, q, res_iterations, T, stages, name, S):
    """FK, errors and sorting as both solvers end; the row of the split table."""

    def rest():
        T_ee, pos, rot = score_joints(robot, q, T)
        return sort_solutions(q, T_ee, pos, rot, robot.within_limits(q, tol=1e-6),
                              REFINED_TOL, refined=True)  # fmt: skip

    sol = _clock(stages, "rest", rest)
    ok = sol.success
    total = sum(stages.values())
    return sol, {
        "robot": robot.name,
        "method": name,
        "goals": T.shape[0],
        "S": S,
        "success_1mm": float(ok.any(-1).double().mean()),
        "distinct": float(count_distinct(sol.q, ok, 0.1).double().mean()),
        "iterations": float(res_iterations.double().median()),
        "converged": float(ok.double().mean()),
        **{f"ms_{k}": 1000 * v / T.shape[0] for k, v in stages.items()},
        "ms_total": 1000 * total / T.shape[0],
    }


def split_ggik(solver: IKSolver, robot, T: torch.Tensor, S: int, seed: int) -> dict:
    """ggik refined from the model's samples only, stage by stage, exactly as
    ``IKSolver.solve(refine=True, seeding="learned")`` runs it."""
    from ggik.graph import partial_graph
    from ggik.models.inference import points_to_joints, sample_points

    stages: dict[str, float] = {}
    gen = torch.Generator().manual_seed(seed)
    T_model = T.to(solver.dtype)

    def sample():
        partial = partial_graph(robot, T_model, validate=False)
        return sample_points(solver.cvae, partial, S, gen)

    pos = _clock(stages, "sampling", sample)
    q = _clock(stages, "recovery", lambda: points_to_joints(robot, pos, T_model, solver.dtype))

    def polish():
        q64 = q.to(torch.float64)
        mid = ((robot.lower + robot.upper) / 2).to(q64)
        return refine(robot, torch.where(torch.isfinite(q64), q64, mid), T)

    res = _clock(stages, "refinement", polish)
    sol, row = _finish(robot, res.q, res.iterations, T, stages, "ggik refined, learned seeds", S)
    ref = solver.solve(robot, T, num_samples=S, refine=True, seeding="learned",
                       generator=torch.Generator().manual_seed(seed))  # fmt: skip
    if not torch.equal(ref.q, sol.q):
        raise AssertionError("the staged ggik pipeline differs from IKSolver.solve")
    return row


def split_random(robot, T: torch.Tensor, S: int, seed: int) -> dict:
    """``random_restart_ik``, stage by stage, exactly as it runs."""
    stages: dict[str, float] = {}
    gen = torch.Generator().manual_seed(seed)
    B = T.shape[0]
    q0 = _clock(stages, "sampling", lambda: robot.sample(B * S, gen, dtype=torch.float64))
    stages["recovery"] = 0.0
    res = _clock(stages, "refinement", lambda: refine(robot, q0.view(B, S, robot.dof), T))
    sol, row = _finish(robot, res.q, res.iterations, T, stages, "random-restart LM", S)
    ref = random_restart_ik(robot, T, S, generator=torch.Generator().manual_seed(seed))
    if not torch.equal(ref.q, sol.q):
        raise AssertionError("the staged random-restart pipeline differs from random_restart_ik")
    return row


def split_table(rows: list[dict]) -> str:
    base = {r["robot"]: r for r in rows if r["method"] == "random-restart LM"}
    headers = ["robot", "method", "goals", "S", "ok 1mm/0.1°", "distinct", "median LM iters",
               "converged", "sampling", "recovery", "refinement", "rest", "ms/goal",
               "× random restart"]  # fmt: skip
    table = [
        [r["robot"], r["method"], str(r["goals"]), str(r["S"]),
         f"{100 * r['success_1mm']:.1f} %", f"{r['distinct']:.1f}", f"{r['iterations']:.0f}",
         f"{100 * r['converged']:.1f} %", f"{r['ms_sampling']:.2f}", f"{r['ms_recovery']:.2f}",
         f"{r['ms_refinement']:.2f}", f"{r['ms_rest']:.2f}", f"{r['ms_total']:.2f}",
         f"{r['ms_total'] / base[r['robot']]['ms_total']:.2f}"]
        for r in rows
    ]  # fmt: skip
    return markdown_table(headers, table)


def methods_table(solver, args) -> None:
    rows = []
    for name in args.robots:
        robot = ggik.load_robot(name).double()
        gen = torch.Generator().manual_seed(args.seed + 1)
        T = robot.fk(robot.sample(args.goals, gen))
        methods = ggik_methods(solver, robot, args.seed) + [random_restart_method(robot, args.seed)]
        if not args.no_pk:
            methods.append(pk_method(robot))
        if not args.no_ikpy and args.ikpy_goals > 0:
            methods.append(ikpy_method(robot, args.seed, args.ikpy_goals))
        for method in methods:
            for S in SAMPLE_COUNTS:
                row = measure(method, T, S)
                rows.append(row)
                print(f"  {row['robot']:6s} {row['method']:19s} S={S:<3d} done", flush=True)
    ref = {(r["robot"], r["S"]): r for r in rows if r["method"] == "ggik refined"}
    headers = ["robot", "method", "S", "goals", "ok 1cm/1°", "ok 1mm/0.1°", "distinct",
               "ms/goal", "ms/goal batched", "× ggik refined"]  # fmt: skip
    table = [
        [r["robot"], r["method"], str(r["S"]), str(r["goals"]),
         f"{100 * r['success_1cm']:.1f} %", f"{100 * r['success_1mm']:.1f} %",
         f"{r['distinct']:.1f}", f"{r['ms_per_goal']:.1f}", f"{r['ms_per_goal_batched']:.2f}",
         f"{r['ms_per_goal'] / ref[(r['robot'], r['S'])]['ms_per_goal']:.2f}"]
        for r in rows
    ]  # fmt: skip
    print()
    print(markdown_table(headers, table))
    print()
    print(
        "ok: share of goals with a solution inside the limits within the tolerance; distinct: "
        "successful solutions (1 mm/0.1°; ggik raw: 1 cm/1°) pairwise >= 0.1 rad apart; "
        "ms/goal: median over goals solved one per call; batched: all goals in one call; "
        "× ggik refined: ms/goal over ggik refined's at the same S."
    )
    if not args.ckpt:
        print("NOTE: random model weights (no --ckpt): ggik raw accuracy is meaningless; "
              "ggik refined then measures refinement from uninformed samples.")  # fmt: skip


def best_of_repeats(solver, robot, T, seed, repeats):
    """Both split rows from the repeat with the smallest total (the least disturbed one);
    ggik and random restarts alternate, so both see the same machine."""
    best_g = best_r = None
    for _ in range(max(1, repeats)):
        g = split_ggik(solver, robot, T, 32, seed)
        r = split_random(robot, T, 32, seed)
        best_g = g if best_g is None or g["ms_total"] < best_g["ms_total"] else best_g
        best_r = r if best_r is None or r["ms_total"] < best_r["ms_total"] else best_r
    return [best_g, best_r]


# Arms the shipped model was not trained on, from example-robot-data: (URDF under its robots/
# folder, base_link, ee_link). TALOS' left-arm file holds joints 2-7 (joint 1 is in the torso).
UNSEEN_ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "z1": ("z1_description/urdf/z1.urdf", "link00", "link06"),
    "jaco2": (
        "kinova_description/robots/kinova.urdf",
        "j2s6s200_link_base",
        "j2s6s200_end_effector",
    ),  # fmt: skip
    "talos_left_arm": (
        "talos_data/robots/talos_left_arm.urdf",
        "arm_left_1_link",
        "arm_left_7_link",
    ),  # fmt: skip
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_base", "link_eef"),
}
COMPARE_ARMS = ("kuka", "lwa4d", "lwa4p", "panda", "ur10", *UNSEEN_ARMS)


def erd_robots_dir():
    """The robots/ folder of the example-robot-data package (None when not installed)."""
    from ggik.testing import example_robot_data_dir

    return example_robot_data_dir()


def load_arm(name: str):
    if name not in UNSEEN_ARMS:
        return ggik.load_robot(name).double()
    root = erd_robots_dir()
    if root is None:
        raise SystemExit(f"arm {name!r} needs example-robot-data (pip install example-robot-data)")
    rel, base, ee = UNSEEN_ARMS[name]
    return ggik.load_robot(root / rel, base_link=base, ee_link=ee).double()


class AnalyticIK:
    """All analytic IK solutions of a 6R arm with a known decomposition (spherical wrist or
    three parallel axes), from the EAIK package (``pip install eaik``; benchmark only). The arm
    is given to EAIK as joint axes and offsets at q = 0 read from ggik's own frames, every
    solution is checked with ggik's FK, and joints are moved by 2 pi into the limits where
    that is possible (solutions that do not fit are dropped)."""

    def __init__(self, robot):
        from eaik.IK_HP import HPRobot

        q0 = torch.zeros(1, robot.dof, dtype=torch.float64)
        origins, zs, T0 = robot.frames_and_pose(q0)
        o, z = origins[0].numpy(), zs[0].numpy()
        H = z[:-1]
        P = np.concatenate([o[:1], o[1:] - o[:-1]])  # (dof + 1, 3)
        self.robot, self.M_R = robot, T0[0, :3, :3].numpy()
        self._ik = HPRobot(H, P)
        self.available = robot.dof == 6 and bool(self._ik.hasKnownDecomposition())

    def solve(self, T_base: torch.Tensor) -> torch.Tensor:
        """(4, 4) base-frame goal -> (m, dof) solutions inside the limits (m may be 0)."""
        robot = self.robot
        T = robot.canonical_from_base(T_base.double()).numpy()
        goal = T.copy()
        goal[:3, :3] = T[:3, :3] @ self.M_R.T  # EAIK's end frame is F0's orientation at q = 0
        sol = self._ik.IK(goal)
        q = np.array(sol.Q, dtype=np.float64).reshape(-1, robot.dof)  # a writable copy
        if q.size == 0:
            return torch.zeros(0, robot.dof, dtype=torch.float64)
        q = torch.from_numpy(q)
        pos, rot = pose_errors(robot.fk(q), T_base.double().expand(q.shape[0], 4, 4))
        q = q[(pos < 1e-6) & (rot < 1e-5)]  # exact solutions only (EAIK may add LS ones)
        two_pi = 2 * math.pi
        lower = robot.lower.double()
        shift = torch.ceil((lower - q) / two_pi)  # the smallest shift that is >= lower
        q = q + two_pi * shift
        q = q[robot.within_limits(q, tol=1e-9)]
        if q.shape[0] > 1:  # one branch once
            keep = greedy_distinct(q[None], torch.ones(1, q.shape[0], dtype=torch.bool), 1e-3)[0]
            q = q[keep]
        return q


def branch_coverage(analytic: AnalyticIK, T: torch.Tensor, q: torch.Tensor, ok: torch.Tensor):
    """(found, total): analytic solutions of the goals ``T`` (G, 4, 4) within 0.1 rad
    (wrapped) of a successful solution among ``q`` (G, S, dof) (``ok`` (G, S))."""
    found = total = 0
    for g in range(T.shape[0]):
        ref = analytic.solve(T[g])
        if ref.shape[0] == 0:
            continue
        total += ref.shape[0]
        sols = q[g][ok[g]]
        if sols.shape[0] == 0:
            continue
        d = torch.remainder(ref[:, None] - sols[None] + math.pi, 2 * math.pi) - math.pi
        found += int((torch.linalg.vector_norm(d, dim=-1).min(1).values < 0.1).sum())
    return found, total


def compare_methods(solver, learned=(), learned_only=True):
    """The rows of the comparison: name -> solve(robot, T, k, generator) -> IKSolution.
    ``learned``: shares of learned seeds, each a row of the default seeding with that share
    beside the default's; ``learned_only``: with the row of the learned seeding."""

    def ggik_with(seeding):
        def fn(robot, T, k, gen):
            return solver.solve(robot, T, num_samples=32, k=k, refine=True, generator=gen,
                                seeding=seeding)  # fmt: skip

        return fn

    def restarts(robot, T, k, gen):
        return random_restart_ik(robot, T, 32, k=k, generator=gen)

    rows = {"ggik refined": ggik_with(DEFAULT_SEEDING)}
    for share in learned:
        rows[f"ggik refined, learned={share:g}"] = ggik_with(
            resolve_seeding(DEFAULT_SEEDING, learned=share)
        )
    if learned_only:
        rows["ggik, learned seeds only"] = ggik_with("learned")
    rows["random_restart_ik"] = restarts
    return rows


def compare_arm(solver, name, args) -> list[dict]:
    robot = load_arm(name)
    gen = torch.Generator().manual_seed(args.seed + 1)
    T = robot.fk(robot.sample(args.compare_goals, gen))
    methods = compare_methods(solver, args.learned, not args.no_learned_only)
    analytic = None
    if not args.no_analytic and robot.dof == 6:
        try:
            analytic = AnalyticIK(robot)
        except ImportError:
            print("  (no eaik installed: no analytic branch coverage)")
        if analytic is not None and not analytic.available:
            analytic = None
    for fn in methods.values():  # warm-up: caches, graph layouts, first-call allocations
        fn(robot, T[:2], None, torch.Generator().manual_seed(args.seed))
        fn(robot, T[:1], 5, torch.Generator().manual_seed(args.seed))
    batched: dict = {m: [] for m in methods}
    sols = {}
    for _ in range(max(1, args.compare_repeats)):
        for m, fn in methods.items():  # alternating, so every method sees the same machine
            start = CLOCK[args.clock]()
            sols[m] = fn(robot, T, None, torch.Generator().manual_seed(args.seed))
            batched[m].append((CLOCK[args.clock]() - start) / T.shape[0])
    single: dict = {(m, kk): ([], []) for m in methods for kk in (1, 5)}
    for g in range(min(args.single_goals, T.shape[0])):
        for kk in (1, 5):
            for m, fn in methods.items():
                start = CLOCK[args.clock]()
                sol = fn(robot, T[g], kk, torch.Generator().manual_seed(args.seed))
                single[(m, kk)][0].append(CLOCK[args.clock]() - start)
                single[(m, kk)][1].append(bool(sol.any_success))
    rows = []
    for m in methods:
        sol = sols[m]
        ok = sol.success & sol.within_limits
        row = {
            "arm": name,
            "method": m,
            "goals": T.shape[0],
            "solved": float(ok.any(-1).double().mean()),
            "distinct": float(count_distinct(sol.q.double(), ok, 0.1).double().mean()),
            "coverage": None,
            "ms_batched": 1000 * statistics.median(batched[m]),
        }
        if analytic is not None:
            cov_goals = min(args.coverage_goals, T.shape[0])
            found, total = branch_coverage(analytic, T[:cov_goals], sol.q.double()[:cov_goals],
                                           ok[:cov_goals])  # fmt: skip
            row["coverage"] = (found, total)
        for kk in (1, 5):
            times, solved = single[(m, kk)]
            row[f"ms_single_k{kk}"] = 1000 * statistics.median(times) if times else None
            row[f"solved_single_k{kk}"] = sum(solved) / len(solved) if solved else None
        rows.append(row)
    return rows


def comparison_table(rows: list[dict]) -> str:
    base = {r["arm"]: r for r in rows if r["method"] == "random_restart_ik"}
    headers = ["arm", "method", "goals solved", "distinct", "analytic branches",
               "ms/goal batched", "× baseline", "single k=1 ms (solved)",
               "single k=5 ms (solved)", "× baseline k=5"]  # fmt: skip
    table = []

    def single(r, kk):
        if r[f"ms_single_k{kk}"] is None:
            return "–"
        return f"{r[f'ms_single_k{kk}']:.1f} ({100 * r[f'solved_single_k{kk}']:.0f} %)"

    for r in rows:
        b = base[r["arm"]]
        cov = "–"
        if r["coverage"] is not None:
            found, total = r["coverage"]
            cov = f"{100 * found / max(total, 1):.1f} % of {total}"
        table.append([
            r["arm"], r["method"], f"{100 * r['solved']:.1f} %", f"{r['distinct']:.2f}", cov,
            f"{r['ms_batched']:.2f}", f"{r['ms_batched'] / b['ms_batched']:.2f}",
            single(r, 1), single(r, 5),
            "–" if r["ms_single_k5"] is None else f"{r['ms_single_k5'] / b['ms_single_k5']:.2f}",
        ])  # fmt: skip
    return markdown_table(headers, table)


def compare(solver, args) -> None:
    rows = []
    for name in args.arms:
        rows += compare_arm(solver, name, args)
        print(f"  {name:15s} comparison done", flush=True)
    print()
    print(
        f"Comparison: S = 32 seeds per goal, refined; {args.compare_goals} goals per arm "
        f"solved in one batched call (median of {args.compare_repeats} alternating repeats, "
        f"k = all), {args.single_goals} goals one per call with k = 1 and k = 5 (median); "
        f"analytic branches over the first {args.coverage_goals} goals"
    )
    print(comparison_table(rows))
    print()
    print(
        "goals solved: share with a solution within 1 mm / 0.1° inside the limits; distinct: "
        "such solutions per goal pairwise >= 0.1 rad apart (wrapped); analytic branches: the "
        "share of all analytic solutions inside the limits (EAIK, checked with ggik's FK) with "
        "a solution within 0.1 rad; × baseline: time over random_restart_ik's; single: one "
        "goal per call, median ms and the share of goals solved."
    )


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    argv = [f"--{a}" if "=" in a and not a.startswith("-") else a for a in argv]
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ckpt", default=None, help="a trained GGIK checkpoint")
    parser.add_argument("--robots", nargs="+", default=["panda", "ur10"])
    parser.add_argument("--goals", type=int, default=20)
    parser.add_argument("--ikpy-goals", type=int, default=5)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--random-model", choices=["default", "paper"], default="default")
    parser.add_argument("--no-ikpy", action="store_true")
    parser.add_argument("--no-pk", action="store_true")
    parser.add_argument(
        "--split-goals",
        type=int,
        default=100,
        help="goals per robot of the stage split (one batched call, S = 32)",
    )
    parser.add_argument("--split-repeats", type=int, default=3)
    parser.add_argument(
        "--no-methods",
        action="store_true",
        help="only the stage split, not the table of all methods",
    )
    parser.add_argument(
        "--compare",
        action="store_true",
        help="only the comparison of ggik refined with random_restart_ik on --arms",
    )
    parser.add_argument("--arms", nargs="+", default=list(COMPARE_ARMS), choices=COMPARE_ARMS)
    parser.add_argument("--compare-goals", type=int, default=100)
    parser.add_argument("--compare-repeats", type=int, default=3)
    parser.add_argument("--single-goals", type=int, default=100)
    parser.add_argument("--coverage-goals", type=int, default=50)
    parser.add_argument("--no-analytic", action="store_true", help="skip the EAIK coverage")
    parser.add_argument(
        "--learned",
        type=float,
        nargs="+",
        default=(),
        help="--compare: rows of the default seeding with these shares of learned seeds",
    )
    parser.add_argument("--no-learned-only", action="store_true",
                        help="--compare: without the row of seeding='learned'")  # fmt: skip
    parser.add_argument("--clock", choices=sorted(CLOCK), default="wall",
                        help="what --compare times (cpu: the process's CPU time)")  # fmt: skip
    args = parser.parse_args(argv)

    torch.set_num_threads(args.threads)
    if args.compare and not args.ckpt:  # success and coverage need a trained model
        solver, model_desc = IKSolver.pretrained(), "the shipped model"
    else:
        solver, model_desc = build_solver(args.ckpt, args.random_model, args.seed)
    params = sum(p.numel() for p in solver.cvae.parameters())
    print("benchmarks/solve.py: IK solving, ggik beside numerical IK")
    print(f"  device: CPU ({platform.processor() or platform.machine()}), threads {args.threads}")
    malloc = os.environ.get("MALLOC_MMAP_THRESHOLD_")
    print(f"  torch {torch.__version__}, torch_geometric {torch_geometric.__version__}, "
          f"seed {args.seed}, MALLOC_MMAP_THRESHOLD_={malloc}")  # fmt: skip
    print(f"  model: {model_desc}; {params:,} parameters, config {solver.cvae.config}")
    if args.compare:
        print(f"  arms: {', '.join(args.arms)}; goals: FK of q uniform within the limits; "
              f"clock {args.clock}")  # fmt: skip
        compare(solver, args)
        return 0
    print(f"  goals: {args.goals} per robot (ikpy: {args.ikpy_goals}), q uniform within limits")
    if not args.no_methods:
        methods_table(solver, args)
    if args.split_goals > 0:
        split_rows = []
        for name in args.robots:
            robot = ggik.load_robot(name).double()
            gen = torch.Generator().manual_seed(args.seed + 1)
            T = robot.fk(robot.sample(args.split_goals, gen))
            split_rows += best_of_repeats(solver, robot, T, args.seed, args.split_repeats)
            print(f"  {name:6s} stage split done", flush=True)
        print()
        print(
            f"Stage split: {args.split_goals} goals per robot in one batched call, S = 32, "
            f"refined; ms per goal, the fastest of {args.split_repeats} repeats"
        )
        print(split_table(split_rows))
        print()
        print(
            "sampling: partial graphs + CVAE pass (ggik) or the uniform draw (random restarts); "
            "recovery: joints from points; refinement: Levenberg-Marquardt; rest: FK, errors, "
            "sort; median LM iters: steps per sample; converged: share of samples within "
            "1 mm / 0.1°."
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
