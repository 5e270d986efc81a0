# A few thousand parameters: for smoke tests and debugging only.
hidden_channels: 8
num_layers: 1
latent_channels: 4
num_components: 2
kl_samples: 1
beta: 1.0
free_bits: 0.0
anchor_weight: 1.0
fix_anchors: false
decoder_layers: null
pose_weight: 0.0
