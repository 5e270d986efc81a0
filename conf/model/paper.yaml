# The paper's model and objective (= ggik.models.PAPER_CONFIG): 5 GNN layers of width 128,
# per-node latent 16, K = 16 mixture components; the plain ELBO (no free bits, no pose term), a
# decoder that moves every node, and the newer options at the values of the paper's model.
# Everything else comes from the default below.
defaults:
  - default
hidden_channels: 128
num_layers: 5
latent_channels: 16
num_components: 16
free_bits: 0.0
fix_anchors: false
pose_weight: 0.0
mixture: node
recon_sigma: 1.0
start: origin
decoder_passes: 1
