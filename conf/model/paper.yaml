# The paper's widths: 5 GNN layers of width 128, per-node latent 16, K = 16 mixture components.
hidden_channels: 128
num_layers: 5
latent_channels: 16
num_components: 16
kl_samples: 1
beta: 1.0
free_bits: 0.0
anchor_weight: 1.0
fix_anchors: false
decoder_layers: null
pose_weight: 0.0
