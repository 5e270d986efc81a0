"""The one place where ggik reads and writes PyG's private ``Batch`` bookkeeping.

``Batch.from_data_list`` records, besides the public ``batch`` and ``ptr`` vectors, how to cut
a batch back into its graphs: ``_num_graphs``, ``_slice_dict`` (per field, where each graph's
rows start), ``_inc_dict`` (per field, what was added to each graph's values, e.g. the node
offsets of ``edge_index``) and the node count of each graph (``_store._num_nodes``).
``batch[i]``, ``to_data_list()`` and ``index_select`` read them. ggik builds batches of
thousands of graphs without ``from_data_list`` (one tensor operation per field instead of a
Python loop over graphs) and fills in the same bookkeeping here. These are not public PyG API:
``tests/test_graph.py::test_pyg_batch_bookkeeping_is_what_from_data_list_writes`` compares
them with what ``from_data_list`` writes and fails with a message naming this module when a
PyG release changes them.
"""

from __future__ import annotations

from torch_geometric.data import Batch

__all__ = ["set_layout", "slice_dict", "inc_dict", "num_nodes_list", "has_layout"]


def set_layout(
    batch: Batch, num_graphs: int, slices: dict, increments: dict, num_nodes: list[int]
) -> None:
    """Store what ``Batch.from_data_list`` stores so that graphs can be taken apart again.

    Args:
        batch: the batch, with its fields, ``batch`` and ``ptr`` already set.
        num_graphs: B.
        slices: per field, the (B + 1,) long tensor of where each graph's rows start.
        increments: per field, the (B,) long tensor added to each graph's values (None for
            fields that are lists, such as strings).
        num_nodes: the B node counts.
    """
    batch._num_graphs = num_graphs
    batch._slice_dict = dict(slices)
    batch._inc_dict = dict(increments)
    batch._store._num_nodes = list(num_nodes)


def has_layout(batch: Batch) -> bool:
    """Whether ``batch`` carries the bookkeeping (built by PyG or by ggik)."""
    return hasattr(batch, "_slice_dict") and hasattr(batch, "_inc_dict")


def slice_dict(batch: Batch) -> dict:
    """Per field, where each graph's rows start: a (B + 1,) long tensor."""
    return batch._slice_dict


def inc_dict(batch: Batch) -> dict:
    """Per field, the (B,) values added to each graph's entries (None for list fields)."""
    return batch._inc_dict


def num_nodes_list(batch: Batch) -> list[int]:
    """The node count of each graph."""
    return list(batch._store._num_nodes)
