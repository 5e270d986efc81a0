# Checkpoints: the best by the validation median best-of-32 position error, and last.ckpt after
# every epoch (a checkpoint callback without a monitor keeps the newest, overwriting it: unlike
# `save_last`, which Lightning 2.6 writes only in a step that also saved a best checkpoint);
# progress bar; learning-rate logging.
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best-epoch{epoch:03d}-step{step:07d}
  auto_insert_metric_name: false
  monitor: val/pos_err_mm
  mode: min
  save_top_k: 1
  every_n_epochs: 1
last_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  every_n_epochs: 1
  enable_version_counter: false
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
