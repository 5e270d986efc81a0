# @package _global_
# The paper's settings: 5 x 128 EGNN CVAE, AdamW lr 3e-4 halved every 60 epochs, batch 128,
# 360 epochs of 2.56M problems, on a GPU. Plus a last.ckpt every 2000 steps (long epochs).
defaults:
  - override /model: paper
  - override /data: paper
  - override /trainer: gpu
  - override /optim: adamw_step
optim:
  optimizer:
    lr: 3.0e-4
  scheduler:
    name: step
    step_size: 60
    gamma: 0.5
trainer:
  max_epochs: 360
  log_every_n_steps: 100
callbacks:
  step_checkpoint:  # last.ckpt also every 2000 steps (no monitor: the newest, overwritten)
    _target_: lightning.pytorch.callbacks.ModelCheckpoint
    dirpath: ${paths.output_dir}/checkpoints
    filename: last
    monitor: null
    every_n_train_steps: 2000
    save_top_k: 1
    enable_version_counter: false
