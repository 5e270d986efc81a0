# AdamW with a step schedule: the paper's lr 3e-4, halved every 60 epochs. Plain dicts, read by
# ggik.training.GGIK: optimizer.name in {adamw, adam, sgd}, scheduler.name in
# {step, cosine, stable_cosine, exponential, none}; the other keys are the torch class's arguments.
optimizer:
  name: adamw
  lr: 3.0e-4
  weight_decay: 0.01
  fused: true   # one kernel for all parameters: ~5x faster steps than the per-tensor loop on CPU
scheduler:
  name: step
  interval: epoch
  step_size: 60
  gamma: 0.5
