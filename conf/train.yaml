# Entry config of `python -m ggik.train`. Each group below is one concern; pick an option with
# `group=option` (e.g. arch=sage, logger=wandb, trainer=gpu, experiment=paper) and change
# single values with dotted keys (e.g. data.batch_size=32 trainer.max_epochs=4).
defaults:
  - _self_
  - model: default
  - arch: egnn          # after model: sets model.arch and model.layer_options
  - data: default
  - optim: adamw_cosine
  - trainer: default
  - logger: default
  - callbacks: default
  - paths: default
  - hydra: default
  - experiment: default # last: an experiment may change anything above

task_name: train
seed: 0
# Resume an interrupted run from a Lightning checkpoint (e.g. .../checkpoints/last.ckpt):
# global step, optimizer, scheduler and the position of the data stream are restored.
ckpt_path: null
# Fine-tune: start from the weights of this checkpoint (same model settings), new run state.
init_from: null
# torch CPU threads: a number, or auto = the CPU cores this process may run on (its affinity).
threads: auto
# Also evaluate the best checkpoint on the fixed test set after training.
test: false
# A step whose loss or gradient is NaN/inf is skipped (no change to the weights or the optimizer
# state) and counted in train/skipped_steps; after this many skipped steps in a row the run
# stops with an error naming the newest intact checkpoint. null: skip, never stop.
max_consecutive_bad_steps: 20

# Sampled validation: pose errors of `num_samples` samples per goal of the fixed validation set.
val:
  num_samples: 32
  pos_tol_mm: 10.0   # success: a sample within 1 cm ...
  rot_tol_deg: 1.0   # ... and 1 degree
  seed: 1
