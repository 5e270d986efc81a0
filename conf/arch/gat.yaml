# @package model
# GNN layer of the encoder, prior and decoder (see ggik.nn.LAYERS). layer_options: keyword
# options of the layer class, e.g. model.layer_options={aggr: max}; null keeps its defaults.
arch: gat
layer_options: null
