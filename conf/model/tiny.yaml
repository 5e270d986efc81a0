# A few thousand parameters: for smoke tests and debugging only. The plain ELBO (no free
# bits, no pinned anchors, no pose term); everything else comes from the default below.
defaults:
  - default
hidden_channels: 8
num_layers: 1
latent_channels: 4
num_components: 2
free_bits: 0.0
fix_anchors: false
pose_weight: 0.0
