# Distributed data parallel over all visible GPUs (and nodes: trainer.num_nodes, e.g. under
# SLURM with hydra/launcher=slurm). On CPU: trainer.accelerator=cpu trainer.devices=2.
defaults:
  - default
strategy: ddp
accelerator: auto
devices: auto
num_nodes: 1
