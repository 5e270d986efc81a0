# One GPU. Validation samples are always decoded in float32, whatever `precision` says.
defaults:
  - default
accelerator: gpu
devices: 1
precision: 32-true            # or 16-mixed / bf16-mixed for speed
