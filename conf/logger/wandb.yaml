# Weights & Biases. offline: null lets ggik decide: online only when you are logged in
# (WANDB_API_KEY, or `wandb login` credentials in ~/.netrc) and the server answers quickly;
# otherwise offline (sync later with `wandb sync <run dir>/wandb/offline-run-*`).
# WANDB_MODE in the environment always wins.
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: ggik
  name: ${task_name}-${model.arch}
  save_dir: ${paths.output_dir}
  offline: null
  log_model: false
  group: null
  tags: []
