# Run the jobs of a multirun in parallel local processes (joblib), e.g.
#   python -m ggik.train -m hydra/launcher=local arch=egnn,sage
defaults:
  - joblib
n_jobs: 2
