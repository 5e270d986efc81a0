# One SLURM job per multirun job (submitit), e.g.
#   python -m ggik.train -m hydra/launcher=slurm experiment=paper arch=egnn,sage,gat,gcn,mpnn \
#       hydra.launcher.partition=gpu
# For multi-GPU DDP per job: trainer=ddp trainer.devices=4 hydra.launcher.tasks_per_node=4
# hydra.launcher.gpus_per_node=4 (Lightning reads the SLURM environment).
defaults:
  - submitit_slurm
timeout_min: 2880
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 32
partition: null
signal_delay_s: 120
max_num_timeout: 3
