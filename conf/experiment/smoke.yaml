# @package _global_
# A few seconds end to end: tiny model, two robots, one epoch of three steps.
defaults:
  - override /model: tiny
  - override /logger: csv
data:
  robots: [panda, ur10]
  batch_size: 4
  steps_per_epoch: 3
  val_per_robot: 4
  test_per_robot: 4
  val_batch_size: 4
trainer:
  max_epochs: 1
  log_every_n_steps: 1
  num_sanity_val_steps: 0
val:
  num_samples: 8
