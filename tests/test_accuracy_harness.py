"""benchmarks/accuracy.py, the accuracy study harness: the overrides it trains with, how it
reads a run's summary, and the table it prints (its training runs are real ggik.train
processes, exercised by tests/test_train.py)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from ggik.train import config_dir

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "accuracy.py"


@pytest.fixture(scope="module")
def accuracy():
    spec = importlib.util.spec_from_file_location("accuracy_harness", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_overrides_fix_steps_robot_seed_and_put_the_variant_last(accuracy):
    ovr = accuracy.overrides(accuracy.VARIANTS["before"], "panda", 1, 3000, 1, ["x.y=2"])
    assert ovr[:5] == [
        "data.robots=[panda]",
        "seed=1",
        "threads=1",
        "data.steps_per_epoch=1000",
        "trainer.max_epochs=3",
    ]
    assert "trainer.max_time=null" in ovr and "logger=csv" in ovr
    assert ovr[-3:] == ["x.y=2", "model.mixture=node", "model.decoder_passes=1"]
    # a step count that is not a multiple of 1000 is one epoch of that many steps
    odd = accuracy.overrides([], "ur10", 0, 2500, 2, [])
    assert "data.steps_per_epoch=2500" in odd and "trainer.max_epochs=1" in odd


def test_every_named_variant_composes_with_the_train_config(accuracy):
    with initialize_config_dir(str(config_dir()), version_base="1.3"):
        for name, ovr in accuracy.VARIANTS.items():
            cfg = compose("train", overrides=accuracy.overrides(ovr, "ur10", 0, 3000, 1, []))
            assert cfg.trainer.max_epochs == 3, name
    assert accuracy.VARIANTS["default"] == []  # the default config itself


def test_read_metrics_and_summary_table(accuracy, tmp_path):
    rows = []
    for seed, best in ((0, 40.0), (1, 50.0)):
        run = tmp_path / f"default-ur10-s{seed}"
        run.mkdir()
        metrics = {"val/pos_err_mm": best, "val/pos_err_mm_mean": 200.0 + seed,
                   "val/posterior_pos_err_mm": 80.0, "val/rot_err_deg": 4.0,
                   "val/random_pos_err_mm": 340.0}  # fmt: skip
        summary = {"metrics": metrics, "global_step": 3000, "fit_seconds": 300.0}
        (run / "summary.json").write_text(json.dumps(summary))
        row = accuracy.read_metrics(run)
        assert row["best32"] == best and row["steps"] == 3000 and row["steps_per_s"] == 10.0
        row.update(variant="default", robot="ur10", seed=seed, wall=320.0)
        rows.append(row)
    table = accuracy.summarize(rows)
    line = table.splitlines()[2]
    assert line.startswith("| default | ur10 | 0,1 | 45.0 (10.0) | 200 | 80.0 | 4.00 | 3000 |")
    text = accuracy.write_results(tmp_path, rows)
    assert (tmp_path / "results.md").read_text().strip() == text
    assert (tmp_path / "results.csv").read_text().splitlines()[0].startswith("variant,robot,seed")
