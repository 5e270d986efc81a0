"""The evaluation protocol, its tables and pictures, and ``python -m ggik.evaluate``."""

from __future__ import annotations

import csv
import json
import math
import re

import numpy as np
import pytest
import torch
from test_solve import OracleCVAE, save_tiny_checkpoint

import ggik
from ggik.data import ProblemSet, load_robots
from ggik.evaluate import (
    PAPER_TABLE_I,
    count_distinct,
    evaluate,
    mean_pairwise_distance,
    per_problem_stats,
    summarize,
    table_i_markdown,
    wrapped_distances,
)
from ggik.solve import IKSolver


def test_per_problem_stats_match_numpy():
    g = torch.Generator().manual_seed(0)
    err = torch.rand(4, 9, generator=g, dtype=torch.float64)
    stats = per_problem_stats(err)
    e = err.numpy()
    expected = np.stack(
        [e.mean(1), e.min(1), e.max(1), np.quantile(e, 0.25, 1), np.quantile(e, 0.75, 1)], 1
    )
    np.testing.assert_allclose(stats.numpy(), expected, rtol=0, atol=1e-12)


def test_wrapped_distances_and_distinct_counts():
    base = torch.tensor([0.1, -0.2, 0.3], dtype=torch.float64)
    q = torch.stack(
        [
            base,
            base + torch.tensor([2 * math.pi, 0, 0], dtype=torch.float64),  # same posture
            base + 0.05,  # 0.087 rad away
            base + torch.tensor([1.0, 0, 0], dtype=torch.float64),  # far
        ]
    )[None]
    D = wrapped_distances(q)[0]
    torch.testing.assert_close(D[0, 1], torch.tensor(0.0, dtype=torch.float64), atol=1e-12, rtol=0)
    torch.testing.assert_close(D[0, 2], torch.tensor(0.05 * math.sqrt(3), dtype=torch.float64))
    torch.testing.assert_close(D[0, 3], torch.tensor(1.0, dtype=torch.float64))
    all_ok = torch.ones(1, 4, dtype=torch.bool)
    assert int(count_distinct(q, all_ok, 0.1)) == 2
    assert int(count_distinct(q, all_ok, 0.05)) == 3
    assert int(count_distinct(q, torch.tensor([[False, True, False, False]]), 0.1)) == 1
    # mean over the 6 pairs, and over the one pair of a mask of two
    torch.testing.assert_close(mean_pairwise_distance(q)[0], D.triu(1).sum() / 6)
    mask = torch.tensor([[True, False, False, True]])
    torch.testing.assert_close(mean_pairwise_distance(q, mask)[0], D[0, 3])
    assert math.isnan(float(mean_pairwise_distance(q, torch.tensor([[True, False, False, False]]))))


@pytest.fixture(scope="module")
def two_robots():
    return load_robots(["panda", "ur10"])


def test_protocol_with_an_oracle_sampler(two_robots):
    problems = ProblemSet(two_robots, 3, seed=1, split="test", cache_dir=False)
    solver = IKSolver(OracleCVAE(two_robots, noise=2e-3))
    results = evaluate(solver, problems, num_samples=4, refine=True)
    assert [r.robot for r in results] == ["panda", "ur10"]
    for r in results:
        assert r.num_problems == 3 and r.num_samples == 4
        pos = r.errors["pos_mm"]
        assert pos.shape == (3, 4)
        # the table's figures are the per-problem statistics averaged over problems
        expected = per_problem_stats(pos).mean(0)
        torch.testing.assert_close(
            torch.tensor([r.pos_mm[k] for k in ("mean", "min", "max", "q1", "q3")]),
            expected.float(),
        )
        assert r.pos_mm["min"] <= r.pos_mm["q1"] <= r.pos_mm["q3"] <= r.pos_mm["max"]
        assert r.success_raw >= 2 / 3 and r.success_refined == 1.0
        assert r.within_limits > 0.5 and r.distinct_refined >= 1
        assert r.refined_pos_mm["max"] < 1.0
        # the validation metric on these problems: median of each problem's smallest error
        assert r.best_pos_mm_median == pytest.approx(float(pos.amin(-1).median()))
        assert r.best_pos_mm_median <= float(pos.median())
    md = table_i_markdown(results)
    best = re.search(r"Best-of-4 position error.*: panda ([0-9.]+) mm, ur10 ([0-9.]+) mm", md)
    assert best and float(best[1]) == pytest.approx(results[0].best_pos_mm_median, abs=0.05)
    assert re.search(r"\| panda +\| paper +\| 12\.3 ", md) and "success 1 mm/0.1°" in md
    s = summarize(results)
    assert s["num_problems"] == 6
    assert s["pos_mm_mean"] == pytest.approx(
        (results[0].pos_mm["mean"] + results[1].pos_mm["mean"]) / 2
    )


def _compose(*overrides):
    from hydra import compose, initialize_config_dir

    from ggik.train import config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return compose(config_name="evaluate", overrides=list(overrides))


def test_evaluate_cli_writes_tables_and_pictures(tmp_path):
    from ggik.evaluate.cli import run as run_evaluate

    # with the pose term on, as the default model has it: the test ELBO pass needs the robots
    ckpt = save_tiny_checkpoint(tmp_path / "tiny.ckpt", pose_weight=1.0, fix_anchors=True)
    cfg = _compose(
        f"ckpt={ckpt}", "num_problems=5", "num_samples=4", "plot=true", "progress=false",
        f"cache_dir={tmp_path / 'cache'}", "device=cpu",
    )  # fmt: skip
    out = tmp_path / "run"
    entries = run_evaluate(cfg, out)
    assert len(entries) == 1 and entries[0]["arch"] == "egnn"
    with open(out / "table_i.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["robot"] for r in rows] == ggik.list_robots()
    for r in rows:
        assert int(r["num_problems"]) == 1
        assert float(r["paper_pos_mm_mean"]) == PAPER_TABLE_I[r["robot"]]["pos"][0]
        assert float(r["pos_mm_min"]) <= float(r["pos_mm_max"])
    md = (out / "table_i.md").read_text()
    assert "Table I" in md and "Test ELBO" in md
    assert math.isfinite(entries[0]["elbo"]["elbo"]) and entries[0]["elbo"]["pose"] > 0
    for name in ("solutions.png", "errors.png", "errors_refined.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["entries"][0]["summary"]["num_problems"] == 5
    # the problem set was cached for the next run
    assert len(list((tmp_path / "cache").glob("test-*.pt"))) == 5


def test_several_checkpoints_give_table_ii_and_summary_gathers_runs(tmp_path, capsys):
    from ggik.evaluate.cli import run as run_evaluate
    from ggik.evaluate.summary import main as summary_main

    a = save_tiny_checkpoint(tmp_path / "a.ckpt", seed=0)
    b = save_tiny_checkpoint(tmp_path / "b.ckpt", seed=1)
    cfg = _compose(
        f"ckpt=[{a},{b}]", "robots=[panda,ur10]", "num_problems=2", "num_samples=3",
        "refine=false", "progress=false", "cache_dir=false", "device=cpu",
    )  # fmt: skip
    entries = run_evaluate(cfg, tmp_path / "multi" / "0")
    assert [e["label"] for e in entries] == ["egnn", "egnn:b"]
    with open(tmp_path / "multi" / "0" / "table_ii.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and rows[0]["paper_test_elbo"] == "-0.05"
    assert float(rows[0]["test_elbo"]) != float(rows[1]["test_elbo"])  # different weights
    assert (tmp_path / "multi" / "0" / "table_i_egnn.csv").is_file()
    # a second "job" and the multirun summary
    run_evaluate(_compose(f"ckpt={a}", "robots=[panda]", "num_problems=1", "num_samples=2",
                          "refine=false", "progress=false", "cache_dir=false", "elbo=false"),
                 tmp_path / "multi" / "1")  # fmt: skip
    assert summary_main([str(tmp_path / "multi")]) == 0
    table = (tmp_path / "multi" / "table_ii.md").read_text()
    rows, per_layer = table.split("Table II per layer")
    assert sum(line.startswith("| egnn") for line in rows.splitlines()) == 3
    assert re.search(r"\| egnn +\| 3 +\|", per_layer)  # the mean over the three entries


def _random_poses(n, gen, angle=None):
    """(n, 4, 4) float64 poses: random axes, angles uniform in [0, pi) or exactly ``angle``."""
    axis = torch.randn(n, 3, generator=gen, dtype=torch.float64)
    axis = axis / axis.norm(dim=-1, keepdim=True)
    theta = (
        torch.rand(n, 1, generator=gen, dtype=torch.float64) * math.pi
        if angle is None
        else torch.full((n, 1), angle, dtype=torch.float64)
    )
    K = torch.zeros(n, 3, 3, dtype=torch.float64)
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K = K - K.transpose(1, 2)
    s, c = torch.sin(theta)[..., None], torch.cos(theta)[..., None]
    T = torch.eye(4, dtype=torch.float64).repeat(n, 1, 1)
    T[:, :3, :3] = torch.eye(3, dtype=torch.float64) + s * K + (1 - c) * K @ K
    T[:, :3, 3] = torch.randn(n, 3, generator=gen, dtype=torch.float64)
    return T


@pytest.mark.parametrize("angle", [None, 1e-7, 1e-3, math.pi - 1e-9])
def test_se3_error_is_the_norm_of_pinocchios_log6(angle):
    pin = pytest.importorskip("pinocchio")
    from ggik.metrics import se3_error

    gen = torch.Generator().manual_seed(3)
    A = _random_poses(200, gen)
    B = A @ _random_poses(200, gen, angle)
    ours = se3_error(A, B)
    ref = [
        np.linalg.norm(pin.log6(pin.SE3(a).inverse() * pin.SE3(b)).vector)
        for a, b in zip(A.numpy(), B.numpy(), strict=True)
    ]
    tol = 1e-4 if angle is not None and angle > 3 else 1e-9  # the axis is ill-posed near pi
    np.testing.assert_allclose(ours.numpy(), ref, rtol=0, atol=tol)
    assert float(se3_error(A, A).abs().max()) < 1e-12
    # broadcasts one goal against many poses
    assert se3_error(A[:5].unsqueeze(0), B[:1].unsqueeze(1)).shape == (1, 5)


def test_ranked_protocol_trims_over_all_robots_like_a_table_script():
    from ggik.evaluate import ranked_protocol
    from ggik.evaluate.protocol import RobotResult

    gen = torch.Generator().manual_seed(0)
    results = []
    for name in ("a", "b"):
        r = RobotResult(name, 6, 5, {}, {}, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
        r.errors["ranked_pos_mm"] = torch.rand(6, 5, generator=gen, dtype=torch.float64) * 10
        r.errors["ranked_rot_deg"] = torch.rand(6, 5, generator=gen, dtype=torch.float64)
        results.append(r)
    results[1].errors["ranked_pos_mm"][2, 3] = 1e4  # one outlier of one robot
    ranked_protocol(results, 0.9)
    # oracle: thresholds over the samples of both robots, then per-problem stats of the rest
    pos = np.concatenate([r.errors["ranked_pos_mm"].numpy().ravel() for r in results])
    rot = np.concatenate([r.errors["ranked_rot_deg"].numpy().ravel() for r in results])
    qp, qr = np.quantile(pos, 0.9), np.quantile(rot, 0.9)
    for r in results:
        p, o = r.errors["ranked_pos_mm"].numpy(), r.errors["ranked_rot_deg"].numpy()
        keep = (p <= qp) & (o <= qr)
        rows = [e[k] for e, k in zip(p, keep, strict=True) if k.any()]
        means = np.mean([e.mean() for e in rows])
        q1 = np.mean([np.quantile(e, 0.25) for e in rows])
        maxima = np.mean([e.max() for e in rows])
        assert r.ranked_pos_mm["mean"] == pytest.approx(means, abs=1e-12)
        assert r.ranked_pos_mm["q1"] == pytest.approx(q1, abs=1e-12)
        assert r.ranked_pos_mm["max"] == pytest.approx(maxima, abs=1e-12)
        assert r.ranked_kept == pytest.approx(keep.mean())
        assert r.trim_quantile == 0.9
    assert results[1].ranked_pos_mm["max"] < 10  # the outlier is gone
    ranked_protocol(results, None)  # no trimming: every sample counts
    assert results[1].ranked_pos_mm["max"] > 1e3 / 6 and results[1].ranked_kept == 1.0


def test_oversampled_protocol_keeps_the_plain_rows_and_ranks_by_se3_error(two_robots):
    problems = ProblemSet(two_robots, 3, seed=1, split="test", cache_dir=False)
    solver = IKSolver(OracleCVAE(two_robots, noise=2e-2))
    plain = evaluate(solver, problems, num_samples=4, refine=False)
    both = evaluate(solver, problems, num_samples=4, refine=False, oversample=3)
    for p, b in zip(plain, both, strict=True):
        assert p.pos_mm == b.pos_mm and p.rot_deg == b.rot_deg  # plain figures unchanged
        assert not p.ranked_pos_mm and b.oversample == 3
        assert b.errors["ranked_pos_mm"].shape == (3, 4)
        # the best 4 of 12 are no worse on average than 4 plain draws of the same sampler
        assert b.ranked_pos_mm["mean"] <= p.pos_mm["mean"]
        assert b.ranked_kept == 1.0
    md = table_i_markdown(both)
    assert "best 4 of 12 by SE(3) error" in md and re.search(r"\| ur10 +\| ggik, ranked ", md)
    s = summarize(both)
    assert s["protocol"] == "best 4 of 12 by SE(3) error" and "ranked_pos_mm_mean" in s
    with pytest.raises(ValueError, match="trim_quantile"):
        evaluate(solver, problems, num_samples=4, refine=False, trim_quantile=1.5)
    with pytest.raises(ValueError, match="oversample"):
        evaluate(solver, problems, num_samples=4, refine=False, oversample=0)


def _entry(label, arch, **summary_over):
    summary = {f"pos_mm_{k}": 100.0 for k in ("mean", "min", "max", "q1", "q3")}
    summary |= {f"rot_deg_{k}": 10.0 for k in ("mean", "min", "max", "q1", "q3")}
    summary |= {"success_raw": 0.0, "success_refined": 1.0, "best_pos_mm_median": 30.0,
                "recovered": 0.5, "nonfinite_samples": 0.0, "recover_tol_mm": 10.0}  # fmt: skip
    summary |= summary_over
    return {"label": label, "arch": arch, "ckpt": f"{label}.ckpt", "summary": summary,
            "elbo": {"elbo": -50.0}, "meta": {"skipped_steps": 0, "parameters": 81968}}  # fmt: skip


def test_table_ii_marks_diverged_and_non_finite_rows(tmp_path):
    from ggik.evaluate.report import entry_status, write_table_ii

    ok = _entry("egnn-seed0", "egnn")
    other = _entry("egnn-seed1", "egnn", best_pos_mm_median=40.0, recover_residual_mm_median=7.0)
    nan = float("nan")
    broken = _entry("gat-seed0", "gat", pos_mm_mean=nan, rot_deg_mean=nan, nonfinite_samples=1.0)
    broken["elbo"] = {"elbo": nan}
    diverged = _entry("gcn-seed0", "gcn")
    diverged["meta"] = {"skipped_steps": 37}
    entries = [ok, other, broken, diverged]
    assert entry_status(ok) == "ok"
    assert "non-finite outputs (100.0 % of samples)" in entry_status(broken)
    assert "non-finite test ELBO" in entry_status(broken)
    assert entry_status(diverged) == "diverged: 37 non-finite training steps skipped"
    md = write_table_ii(entries, tmp_path)
    lines = {line.split("|")[1].strip(): line for line in md.splitlines() if line.startswith("| ")}
    # every entry has its row, the broken ones too, with dashes where figures are not finite
    assert {"egnn-seed0", "egnn-seed1", "gat-seed0", "gcn-seed0"} <= set(lines)
    cells = [c.strip() for c in lines["gat-seed0"].split("|")[1:-1]]
    assert cells[2] == "–" and "non-finite outputs" in lines["gat-seed0"]
    assert "diverged: 37" in lines["gcn-seed0"]
    # the per-layer table: the mean over the two egnn seeds with both values
    assert re.search(r"\| egnn +\| 2 +\| 81,968 +\|.*\| 35\.0 \(30\.0 / 40\.0\)", md)
    assert re.search(r"\| gat +\| 1 +\| 81,968 +\| – ", md)
    # the recovery residual's median: per run, and per layer with a dash for the missing one
    assert re.search(r"\| egnn-seed1 +\|.*\| 50\.0 % +\| 7\.0 +\| -50\.000 ", md)
    assert re.search(r"\| egnn +\| 2 +\|.*\| 50\.0 % \(50\.0 / 50\.0\) +\| – \(– / 7\.0\)", md)
    with open(tmp_path / "table_ii.csv") as f:
        rows = {r["label"]: r for r in csv.DictReader(f)}
    assert rows["gcn-seed0"]["status"].startswith("diverged")
    assert rows["egnn-seed0"]["status"] == "ok"
    assert rows["gcn-seed0"]["run_skipped_steps"] == "37"


class _PointsCVAE(torch.nn.Module):
    """Returns fixed point sets: exact configuration points, moved or broken as asked."""

    def __init__(self, robot, q, shift=0.0, broken=None):
        super().__init__()
        self.weight = torch.nn.Parameter(torch.zeros(1, dtype=torch.float64))
        self.pts = ggik.graph.points(robot.double(), q.double())  # (P, N, 3)
        self.shift, self.broken = shift, broken

    def sample(self, partial, num_samples, generator=None, batch_invariant=False):
        pos = self.pts.unsqueeze(0).repeat(num_samples, 1, 1, 1)  # (S, P, N, 3)
        pos[..., 4:, 2] += self.shift  # the joint and end-effector points, 0.5 m up
        if self.broken is not None:
            pos[self.broken[1], self.broken[0], 5, 0] = float("nan")
        return pos.reshape(num_samples, -1, 3)


def test_recovery_residuals_of_configurations_broken_sets_and_far_sets():
    from ggik.evaluate.protocol import recovery_residuals

    robot = ggik.load_robot("ur10").double()
    q = robot.sample(3, torch.Generator().manual_seed(2))
    T = robot.fk(q)
    res, finite = recovery_residuals(_PointsCVAE(robot, q), robot, T, 4, seed=0)
    assert res.shape == (3, 4) and bool(finite.all())
    assert float(res.max()) < 1e-6  # a configuration's own points recover to it
    res, finite = recovery_residuals(_PointsCVAE(robot, q, broken=(1, 2)), robot, T, 4, seed=0)
    assert not bool(finite[1, 2]) and int(finite.sum()) == 11
    assert math.isnan(float(res[1, 2])) and float(torch.nan_to_num(res).max()) < 1e-6
    # points lifted off the arm: no configuration has them, the residual is large
    res, _ = recovery_residuals(_PointsCVAE(robot, q, shift=0.5), robot, T, 4, seed=0)
    assert float(res.min()) > 0.05


def _write_run(root, name, curve, seconds=60.0, steps=None):
    run = root / name
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "best-epoch000-step0000100.ckpt").write_bytes(b"")
    (run / "csv").mkdir()
    with open(run / "csv" / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["epoch", "step", "train/loss", "val/pos_err_mm"])
        for step, value in curve:
            w.writerow([0, step - 1, 1.0, ""])  # a training row
            w.writerow([0, step - 1, "", value])
    steps = steps if steps is not None else curve[-1][0]
    (run / "summary.json").write_text(json.dumps({"seconds": seconds, "global_step": steps}))
    return run


def test_runs_give_learning_curves_and_the_data_efficiency_table(tmp_path):
    from ggik.evaluate.runs import curve_at, efficiency_markdown, find_runs, read_curve

    root = tmp_path / "sweep"
    _write_run(root, "egnn-seed0", [(250, 200.0), (500, 100.0), (750, 60.0), (1000, 40.0)], 600)
    _write_run(root, "egnn-seed1", [(250, 220.0), (500, 120.0), (750, 70.0), (1000, 60.0)], 660)
    _write_run(root, "gcn-seed0", [(250, 300.0), (500, float("nan")), (1000, 280.0)], 120)
    runs = find_runs(root)
    assert [r.name for r in runs] == ["egnn-seed0", "egnn-seed1", "gcn-seed0"]
    assert runs[0].checkpoint.name.startswith("best-")
    curve = read_curve(runs[2].metrics_csv)
    assert [s for s, _ in curve] == [250, 500, 1000] and math.isnan(curve[1][1])
    assert curve_at(curve, 750) == curve[1] and curve_at(curve, 100) is None
    groups = {"egnn-seed0": "egnn", "egnn-seed1": "egnn", "gcn-seed0": "gcn"}
    md = efficiency_markdown(runs, groups)
    lines = {" ".join(c.strip() for c in ln.split("|")[1:3]): ln for ln in md.splitlines()}
    cells = [c.strip() for c in lines["egnn-seed0 egnn"].split("|")[1:-1]]
    assert cells[2:8] == ["200.0", "100.0", "40.0", "0.20", "1000", "10.0"]
    mean = [c.strip() for c in lines["mean of 2 egnn"].split("|")[1:-1]]
    assert mean[2:5] == ["210.0", "110.0", "50.0"] and mean[7] == "10.5"
    gcn = [c.strip() for c in lines["gcn-seed0 gcn"].split("|")[1:-1]]
    assert gcn[3] == "–" and gcn[4] == "280.0"  # the non-finite point stays visible as a dash
    assert "0.38 h of process time" in md  # 600 + 660 + 120 s
    with pytest.raises(ValueError, match="no training run"):
        find_runs(tmp_path / "sweep" / "egnn-seed0" / "csv")
    with pytest.raises(FileNotFoundError, match="runs="):
        find_runs(tmp_path / "nowhere")


def test_arms_table_sets_unseen_robots_beside_trained_ones(two_robots):
    from ggik.evaluate.report import arms_markdown

    problems = ProblemSet(two_robots, 3, seed=1, split="test", cache_dir=False)
    solver = IKSolver(OracleCVAE(two_robots, noise=2e-3))
    results = evaluate(solver, problems, num_samples=4, refine=False)
    for r in results:
        # the oracle's samples are solutions: far better than 4 uniform configurations
        assert r.best_pos_mm_median < 20 < r.chance_best_pos_mm_median
    md = arms_markdown(results, trained=["ur10"])
    rows = [[c.strip() for c in ln.split("|")[1:-1]] for ln in md.splitlines() if ln[:2] == "| "]
    assert [r[:2] for r in rows[1:]] == [["ur10", "yes"], ["panda", "no"]]  # trained first
    panda, ur10 = results
    assert float(rows[2][2]) == pytest.approx(panda.best_pos_mm_median, abs=0.05)
    assert float(rows[2][4]) == pytest.approx(panda.chance_best_pos_mm_median, abs=0.05)
    ratio = panda.best_pos_mm_median / ur10.best_pos_mm_median
    assert float(rows[2][7]) == pytest.approx(ratio, abs=0.01) and rows[1][7] == "1.00"
    assert f"over the trained robots': {ratio:.2f}" in md


def test_run_curves_of_a_procedural_run(tmp_path, capsys):
    from ggik.evaluate.curves import main, run_curve_keys, run_curves_figure

    run = tmp_path / "run"
    (run / "csv").mkdir(parents=True)
    header = ["epoch", "step", "train/loss", "val/pos_err_mm", "val_robot/ur10/pos_err_mm",
              "val_robot/procedural/pos_err_mm", "val_robot/procedural/random_pos_err_mm",
              "val_robot/named/pos_err_mm"]  # fmt: skip
    rows = [[0, 9, 1.0, "", "", "", "", ""], [0, 9, "", 80.0, 60.0, 100.0, 200.0, 60.0],
            [1, 19, "", 50.0, 40.0, 70.0, 200.0, 40.0]]  # fmt: skip
    with open(run / "csv" / "metrics.csv", "w") as f:
        f.write("\n".join(",".join(map(str, r)) for r in [header, *rows]) + "\n")
    # the overall curve and the two groups first, then the single robots; chance is not a curve
    assert run_curve_keys(run) == ["val/pos_err_mm", "val_robot/named/pos_err_mm",
                                   "val_robot/procedural/pos_err_mm",
                                   "val_robot/ur10/pos_err_mm"]  # fmt: skip
    fig = run_curves_figure(run)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert "procedural: chance" in labels and "ur10" in labels and len(labels) == 5
    ydata = dict(zip(labels, (line.get_ydata() for line in fig.axes[0].get_lines()), strict=True))
    assert list(ydata["procedural"]) == [100.0, 70.0]
    out = tmp_path / "curves.png"
    assert main([str(run), "-o", str(out)]) == 0 and out.stat().st_size > 1000
    assert main([str(tmp_path / "missing"), "-o", str(out)]) == 2
    assert "no metrics file" in capsys.readouterr().err
    bare = tmp_path / "bare.csv"
    bare.write_text("epoch,step,train/loss\n0,9,1.0\n")
    with pytest.raises(ValueError, match="no validation position-error column"):
        run_curves_figure(bare)
    assert main([str(bare), "-o", str(out)]) == 2
