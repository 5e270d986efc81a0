"""Interchangeable GNN layers behind one interface, and the backbone that stacks them.

``LAYERS`` maps a name to a layer class; ``build_layer(name, channels, edge_channels,
**options)`` instantiates one; ``register_layer(name)`` adds a new one. Every layer has the
signature ``forward(h, pos, edge_index, edge_attr=None, batch=None) -> (h, pos)``.
"""

from __future__ import annotations

from .convs import GATLayer, GCNLayer, SAGELayer
from .egnn import EGNNLayer
from .gnn import GNN
from .mpnn import MPNNLayer
from .registry import LAYERS, GNNLayer, build_layer, layer_class, layer_options, register_layer

__all__ = [
    "LAYERS",
    "GNNLayer",
    "register_layer",
    "build_layer",
    "layer_class",
    "layer_options",
    "EGNNLayer",
    "MPNNLayer",
    "SAGELayer",
    "GATLayer",
    "GCNLayer",
    "GNN",
]
