# Lightning Trainer on the CPU.
_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
accelerator: cpu
devices: 1
max_epochs: 10
max_steps: -1
max_time: null               # e.g. 00:00:20:00 (DD:HH:MM:SS): stop after that wall time
precision: 32-true            # on GPU also 16-mixed or bf16-mixed
gradient_clip_val: 1.0
gradient_clip_algorithm: norm
accumulate_grad_batches: 1
log_every_n_steps: 25
check_val_every_n_epoch: 1
num_sanity_val_steps: 1
enable_progress_bar: true
deterministic: false
