# Checkpoints: last.ckpt after every epoch and the best by the validation median best-of-32
# position error; progress bar; learning-rate logging.
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best-epoch{epoch:03d}-step{step:07d}
  auto_insert_metric_name: false
  monitor: val/pos_err_mm
  mode: min
  save_top_k: 1
  save_last: true
  every_n_epochs: 1
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
