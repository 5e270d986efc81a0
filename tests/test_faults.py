"""Faults during training: non-finite steps, processes killed while writing checkpoints, and
two processes building one problem-set cache."""

from __future__ import annotations

import copy
import math

import pytest
import torch
from lightning.pytorch.callbacks import Callback
from test_train import _cfg

from ggik.train import TrainError, train
from ggik.training import GGIK, NonFiniteTrainingError

# -- a bad step is skipped, never applied --------------------------------------------------------


def _snapshot(module, optimizer) -> tuple[dict, dict]:
    weights = {k: v.detach().clone() for k, v in module.state_dict().items()}
    return weights, copy.deepcopy(optimizer.state_dict())


def _same_optimizer_state(a: dict, b: dict) -> bool:
    if a["state"].keys() != b["state"].keys():
        return False
    for i, state in a["state"].items():
        for key, value in state.items():
            other = b["state"][i][key]
            same = torch.equal(value, other) if torch.is_tensor(value) else value == other
            if not same:
                return False
    return True


class Inject(Callback):
    """Puts NaN into the batch (the complete graph's positions) or into one gradient at the
    given steps (0-based indices of this run's steps) and records the weights and optimizer
    state before and after every step."""

    def __init__(self, nan_batch=(), nan_grad=()):
        self.nan_batch, self.nan_grad = set(nan_batch), set(nan_grad)
        self.before, self.after, self.i = {}, {}, -1

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        self.i += 1
        self.before[self.i] = _snapshot(pl_module, trainer.optimizers[0])
        if self.i in self.nan_batch:
            batch[0].pos[0, 0] = float("nan")

    def on_after_backward(self, trainer, pl_module):
        if self.i in self.nan_grad:
            p = next(p for p in pl_module.parameters() if p.grad is not None)
            p.grad.view(-1)[0] = float("nan")

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        self.after[self.i] = _snapshot(pl_module, trainer.optimizers[0])


def test_nan_in_a_batch_or_a_gradient_is_skipped_and_counted(tmp_path):
    inject = Inject(nan_batch=[1], nan_grad=[3])
    over = ["data.steps_per_epoch=3", "trainer.max_epochs=2", "max_consecutive_bad_steps=2"]
    r = train(_cfg(tmp_path, *over), callbacks=[inject])
    assert r["global_step"] == 6  # skipped steps count as steps (schedule and data move on)
    for i in range(6):
        (w0, o0), (w1, o1) = inject.before[i], inject.after[i]
        same_weights = all(torch.equal(w0[k], w1[k]) for k in w0)
        if i in (1, 3):
            assert same_weights and _same_optimizer_state(o0, o1), f"step {i} was applied"
        else:
            assert not same_weights and not _same_optimizer_state(o0, o1), f"step {i} was lost"
    assert r["metrics"]["train/skipped_steps"] == 2
    for value in GGIK.load_from_checkpoint(r["last_ckpt"]).state_dict().values():
        assert bool(torch.isfinite(value).all())
    saved = torch.load(r["last_ckpt"], weights_only=True)["ggik"]
    assert saved["skipped_steps"] == 2 and saved["bad_steps_in_a_row"] == 0


def test_too_many_bad_steps_in_a_row_stop_with_the_last_good_checkpoint(tmp_path):
    over = ["data.steps_per_epoch=2", "trainer.max_epochs=3", "max_consecutive_bad_steps=2"]
    inject = Inject(nan_batch=range(2, 6))  # every step after the first epoch's checkpoint
    with pytest.raises(NonFiniteTrainingError) as err:
        train(_cfg(tmp_path, *over), callbacks=[inject])
    message = str(err.value)
    last = tmp_path / "checkpoints" / "last.ckpt"
    assert f"last good checkpoint: {last} (step 2)" in message
    assert "2 steps in a row (steps 3-4)" in message and "weights are those after step 2" in message
    assert f"ckpt_path={last}" in message and "\n" not in message
    assert sorted(inject.after) == [0, 1, 2]  # stopped inside step index 3, the second bad one
    torch.testing.assert_close(inject.before[3][0], inject.before[2][0], rtol=0, atol=0)


def test_bad_step_limit_setting(tmp_path):
    for bad in (0, -3, "many", 1.5):
        with pytest.raises(TrainError, match="max_consecutive_bad_steps"):
            train(_cfg(tmp_path, f"max_consecutive_bad_steps={bad}"))


def test_all_finite():
    from ggik.training.module import all_finite

    ok = [torch.ones(3), torch.zeros(2, 2, dtype=torch.float64), torch.empty(0)]
    assert bool(all_finite(ok)) and bool(all_finite([]))
    for bad in (math.nan, math.inf, -math.inf):
        t = torch.ones(5)
        t[3] = bad
        assert not bool(all_finite([*ok, t]))
    assert torch.equal(ok[0], torch.ones(3))  # the check leaves the values alone
