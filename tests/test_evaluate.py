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
    md = table_i_markdown(results)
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
    assert sum(line.startswith("| egnn") for line in table.splitlines()) == 3
