# AdamW with the learning rate annealed along a cosine over the whole run (T_max: null = the
# run's length in steps), best for short budgets such as the CPU default. Plain dicts, read by
# ggik.training.GGIK: optimizer.name in {adamw, adam, sgd}, scheduler.name in
# {step, cosine, stable_cosine, exponential, none}; the other keys are the torch class's arguments.
optimizer:
  name: adamw
  lr: 2.0e-3
  weight_decay: 0.01
  fused: true   # one kernel for all parameters: ~5x faster steps than the per-tensor loop on CPU
scheduler:
  name: cosine
  interval: step
  T_max: null
  eta_min: 4.0e-5
