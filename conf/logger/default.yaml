# CSV and TensorBoard, both under the run directory.
defaults:
  - csv
  - tensorboard
