# No callbacks: no checkpoints, no progress bar callback.
