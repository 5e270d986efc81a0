"""Complete and partial graphs as PyG ``Data``/``Batch``, built vectorised from stacked tensors.

A batch of B graphs of one robot is assembled directly: an edge-index template plus per-graph
node offsets, and the bookkeeping PyG's ``Batch.from_data_list`` would have produced
(``batch``, ``ptr``, slice and increment tables, written by :mod:`ggik.graph._pyg`), so
``batch[i]``, ``to_data_list()`` and ``num_graphs`` behave as usual. The index tensors of the
most recent batch sizes are cached per robot and shared between batches (treat
``edge_index``, ``batch``, ``ptr`` and ``h`` as read-only).
"""

from __future__ import annotations

import torch
from torch_geometric.data import Batch, Data

from ..robots import Robot
from ..robots.poses import GoalError, check_pose
from . import _pyg
from .structure import GraphStructure, _assemble_points, _points, structure

__all__ = [
    "points",
    "full_graph",
    "partial_graph",
    "problem_graphs",
    "concat_batches",
    "check_pose",
    "GRAPH_KEYS",
]

# Per-graph fields and the dimension they stack along: nodes, edges or graphs.
_NODE_KEYS = ("pos", "h", "known_node")
_EDGE_KEYS = ("edge_index", "edge_attr", "known_edge")
_GRAPH_KEYS = ("T_goal", "robot_name")
GRAPH_KEYS = _NODE_KEYS + _EDGE_KEYS + _GRAPH_KEYS

_MAX_LAYOUTS = 2  # cached batch layouts per robot structure


# -- validation -----------------------------------------------------------------------------


def _check_q(robot: Robot, q) -> torch.Tensor:
    q = robot.check_q(q)
    if q.ndim > 2:
        raise ValueError(
            f"q must have shape ({robot.dof},) or (B, {robot.dof}) for {robot.name!r}, "
            f"got {tuple(q.shape)}"
        )
    if q.ndim == 2 and q.shape[0] == 0:
        raise ValueError("q holds no configuration (batch size 0)")
    if not bool(torch.isfinite(q).all()):
        raise ValueError("q contains NaN or inf")
    return q


def _check_robot(robot) -> None:
    if not isinstance(robot, Robot):
        raise TypeError(f"expected a ggik Robot, got {type(robot).__name__}")


# -- points -----------------------------------------------------------------------------------


def points(robot: Robot, q: torch.Tensor) -> torch.Tensor:
    """Node positions of configurations in the canonical frame F0.

    Node order: p0, x, y, q0, p1, q1, ..., pn, qn (, r_n when ``structure(robot).has_rn``),
    where p_i is the origin of frame F_i, q_i = p_i + z_i and r_n = p_n + x_n.

    Args:
        robot: the robot.
        q: (..., dof) joint angles, radians.
    Returns:
        pos: (..., N, 3), dtype and device of ``q``.
    """
    _check_robot(robot)
    q = robot.check_q(q)
    return _points(robot, q, structure(robot))


# -- batch assembly -----------------------------------------------------------------------------


class _Layout:
    """Index tensors and PyG bookkeeping for B graphs of one structure on one device."""

    def __init__(self, struct: GraphStructure, B: int, device: torch.device):
        N, E = struct.num_nodes, struct.num_edges
        self.B = B
        template = struct.cast("edge_index", None, device)
        node_offset = torch.arange(B, device=device) * N
        self.edge_index = (template.unsqueeze(1) + node_offset.view(1, B, 1)).reshape(2, B * E)
        self.batch = torch.arange(B, device=device).repeat_interleave(N)
        self.ptr = torch.arange(B + 1, device=device) * N
        graphs = torch.arange(B + 1)
        node_slices, edge_slices = graphs * N, graphs * E
        zeros = torch.zeros(B, dtype=torch.long)
        self.slice_dict = {}
        self.inc_dict = {}
        for key in _NODE_KEYS:
            self.slice_dict[key], self.inc_dict[key] = node_slices, zeros
        for key in _EDGE_KEYS:
            self.slice_dict[key], self.inc_dict[key] = edge_slices, zeros
        self.inc_dict["edge_index"] = graphs[:-1] * N
        self.slice_dict["T_goal"], self.inc_dict["T_goal"] = graphs, zeros
        self.slice_dict["robot_name"], self.inc_dict["robot_name"] = graphs, None
        self.num_nodes_list = [N] * B
        self._h: dict = {}

    def node_features(self, h: torch.Tensor) -> torch.Tensor:
        """``h`` (N, 4) repeated for the B graphs, cached per dtype."""
        out = self._h.get(h.dtype)
        if out is None:
            out = self._h[h.dtype] = h.repeat(self.B, 1)
        return out


def _layout(struct: GraphStructure, B: int, device: torch.device) -> _Layout:
    key = (B, device)
    cache = struct._layouts
    layout = cache.pop(key, None)
    if layout is None:
        layout = _Layout(struct, B, device)
    cache[key] = layout  # most recent last
    while len(cache) > _MAX_LAYOUTS:
        cache.pop(next(iter(cache)))
    return layout


def _graphs(
    struct: GraphStructure,
    pos: torch.Tensor,  # (B, N, 3)
    edge_attr: torch.Tensor,  # (B, E)
    known_node: torch.Tensor,  # (B*N,) bool
    known_edge: torch.Tensor,  # (B*E,) bool
    T_goal: torch.Tensor,  # (B, 4, 4)
    single: bool,
    layout: _Layout | None = None,
):
    B, N = pos.shape[0], struct.num_nodes
    device, dtype = pos.device, pos.dtype
    h = struct.cast("h", dtype, device)
    if single:
        # own copies: a single graph is cheap, and the structure's templates must stay intact
        return Data(
            pos=pos[0],
            h=h.clone(),
            edge_index=struct.cast("edge_index", None, device).clone(),
            edge_attr=edge_attr.reshape(-1, 1),
            known_node=known_node,
            known_edge=known_edge,
            T_goal=T_goal,
            robot_name=struct.robot_name,
            num_nodes=N,
        )
    if layout is None:
        layout = _layout(struct, B, device)
    batch = Batch(_base_cls=Data)
    batch.pos = pos.reshape(B * N, 3)
    batch.h = layout.node_features(h)
    batch.edge_index = layout.edge_index
    batch.edge_attr = edge_attr.reshape(-1, 1)
    batch.known_node = known_node
    batch.known_edge = known_edge
    batch.T_goal = T_goal
    batch.robot_name = [struct.robot_name] * B
    batch.num_nodes = B * N
    batch.batch = layout.batch
    batch.ptr = layout.ptr
    _pyg.set_layout(batch, B, layout.slice_dict, layout.inc_dict, layout.num_nodes_list)
    return batch


def _distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, Na, 3) x (B, Nb, 3) -> (B, Na, Nb) Euclidean distances.

    Coordinates first and one fused multiply-add per axis: a gather of point pairs or a
    reduction over a trailing size-3 dimension is several times slower on CPU."""
    at = a.permute(2, 0, 1).contiguous()  # (3, B, Na)
    bt = at if b is a else b.permute(2, 0, 1).contiguous()
    diff = at.unsqueeze(-1) - bt.unsqueeze(-2)  # (3, B, Na, Nb)
    d2 = diff[0].square()
    d2.addcmul_(diff[1], diff[1]).addcmul_(diff[2], diff[2])
    return d2.sqrt_()


def _off_diagonal(D: torch.Tensor) -> torch.Tensor:
    """(B, N, N) -> (B, N(N-1)): entries [i, j], j != i, row-major: the edge order of
    :class:`GraphStructure` (target i, then source j)."""
    B, N = D.shape[0], D.shape[1]
    return D.reshape(B, N * N)[:, 1:].reshape(B, N - 1, N + 1)[:, :, :N].reshape(B, N * (N - 1))


def _full_from_chain(struct, T_F0_ee, origins, zs, T_base_ee, single, layout=None):
    pos = _assemble_points(struct, origins, zs, T_F0_ee[..., :3, 0])  # (B, N, 3)
    B, E = pos.shape[0], struct.num_edges
    edge_attr = _off_diagonal(_distances(pos, pos))
    ones_n = torch.ones(B * struct.num_nodes, dtype=torch.bool, device=pos.device)
    ones_e = torch.ones(B * E, dtype=torch.bool, device=pos.device)
    return _graphs(struct, pos, edge_attr, ones_n, ones_e, T_base_ee, single, layout)


def _partial_from_canonical(struct, T_F0_ee, T_base_ee, single, layout=None):
    B, N = T_F0_ee.shape[0], struct.num_nodes
    device, dtype = T_F0_ee.device, T_F0_ee.dtype
    t, R = T_F0_ee[:, :3, 3], T_F0_ee[:, :3, :3]
    ee = [t, t + R[:, :, 2]] + ([t + R[:, :, 0]] if struct.has_rn else [])
    goal = torch.stack(ee, 1)  # (B, k, 3): the last k nodes
    k = goal.shape[1]
    base = struct.cast("base_points", dtype, device)
    pos = torch.zeros(B, N, 3, dtype=dtype, device=device)
    pos[:, :4] = base
    pos[:, N - k :] = goal
    # Constant distances from the structure; goal-base anchor pairs from the goal. In the
    # (target, source slot) view, goal targets are the last k rows (base sources: slots 0..3),
    # base targets the first 4 rows (goal sources: slots N-k-1..N-2).
    edge_attr = struct.cast("edge_length", dtype, device).repeat(B, 1)
    grid = edge_attr.view(B, N, N - 1)
    d = _distances(goal, base.expand(B, 4, 3))  # (B, k, 4)
    grid[:, N - k :, :4] = d
    grid[:, :4, N - k - 1 :] = d.transpose(1, 2)
    known_node = struct.cast("known_node", None, device).repeat(B)
    known_edge = struct.cast("known_edge", None, device).repeat(B)
    return _graphs(struct, pos, edge_attr, known_node, known_edge, T_base_ee, single, layout)


# -- public builders ----------------------------------------------------------------------------


def _evaluate_chain(robot: Robot, q: torch.Tensor):
    """Checked, batched configurations and one pass along the chain: (single, qb (B, dof),
    structure, origins and z axes (B, dof+1, 3), T_F0_ee and T_base_ee (B, 4, 4))."""
    _check_robot(robot)
    q = _check_q(robot, q)
    single = q.ndim == 1
    qb = q.unsqueeze(0) if single else q
    T_F0_ee, frames = robot.pose_and_frames(qb)
    origins, zs = frames[..., 1, :], frames[..., 0, :]  # views: the points copy them once
    return single, qb, structure(robot), origins, zs, T_F0_ee, robot.base_from_canonical(T_F0_ee)


def full_graph(robot: Robot, q: torch.Tensor) -> Data | Batch:
    """Complete graph(s) of configuration(s): every node position and every distance.

    Args:
        robot: the robot.
        q: (dof,) -> one ``Data``; (B, dof) -> a ``Batch`` of B graphs.
    Returns:
        graphs with ``pos`` (N, 3) in F0, ``h`` (N, 4), ``edge_index`` (2, E), ``edge_attr``
        (E, 1) distances, ``known_node`` (N,) and ``known_edge`` (E,) all True, ``T_goal``
        (1, 4, 4) = FK(q) in the base frame, ``robot_name``, ``num_nodes``; dtype of ``q``.
    """
    single, qb, struct, origins, zs, T_F0_ee, T_base_ee = _evaluate_chain(robot, q)
    return _full_from_chain(struct, T_F0_ee, origins, zs, T_base_ee, single)


def partial_graph(robot: Robot, T_goal: torch.Tensor, *, validate: bool = True) -> Data | Batch:
    """Partial graph(s) of goal pose(s): anchors and known distances only.

    Known positions: p0, x, y, q0 and the goal anchors pn, qn (, rn) from ``T_goal``; unknown
    positions sit at the origin of F0. Known distances: the robot's constant distances and all
    anchor-anchor distances; unknown ones are 0 (``known_edge`` tells them apart).

    Args:
        robot: the robot.
        T_goal: (4, 4) -> one ``Data``; (B, 4, 4) -> a ``Batch``; end-effector goal pose(s) in
            the robot's **base** frame.
        validate: check shape, finiteness and rigidity (a host sync; skip only for poses
            already validated, e.g. FK outputs).
    Returns:
        graphs with the fields of :func:`full_graph`; ``T_goal`` (1, 4, 4) is the given goal.
    """
    _check_robot(robot)
    if validate or not isinstance(T_goal, torch.Tensor):
        check_pose(T_goal)
        if T_goal.ndim not in (2, 3):
            raise GoalError(
                f"T_goal must have shape (4, 4) or (B, 4, 4), got {tuple(T_goal.shape)}"
            )
        if T_goal.ndim == 3 and T_goal.shape[0] == 0:
            raise GoalError("T_goal holds no pose (batch size 0)")
    single = T_goal.ndim == 2
    Tb = T_goal.unsqueeze(0) if single else T_goal
    struct = structure(robot)
    return _partial_from_canonical(struct, robot.canonical_from_base(Tb), Tb, single)


def problem_graphs(robot: Robot, q: torch.Tensor) -> tuple[Data | Batch, Data | Batch]:
    """``(full_graph(robot, q), partial_graph(robot, FK(q)))`` in one pass.

    The chain is evaluated once and both batches share their index tensors; the result equals
    the two separate calls. This is the fast path for generating training problems.

    Args:
        robot: the robot.
        q: (dof,) or (B, dof).
    Returns:
        (full, partial): two ``Data`` or two ``Batch`` of the same problems in the same order.
    """
    single, qb, struct, origins, zs, T_F0_ee, T_base_ee = _evaluate_chain(robot, q)
    layout = None if single else _layout(struct, qb.shape[0], qb.device)
    full = _full_from_chain(struct, T_F0_ee, origins, zs, T_base_ee, single, layout)
    partial = _partial_from_canonical(struct, T_F0_ee, T_base_ee, single, layout)
    return full, partial


# -- concatenation ------------------------------------------------------------------------------


def concat_batches(batches: list[Batch | Data]) -> Batch:
    """Concatenate batches (possibly of different robots and sizes) into one ``Batch``.

    Graph order is kept; ``edge_index`` is offset by the nodes before it, ``batch``/``ptr`` and
    the slice tables are rebuilt, so indexing and ``to_data_list()`` work on the result. A
    ``Data`` counts as a batch of one graph. One ``torch.cat`` per field (no per-graph work).

    Args:
        batches: non-empty list of graphs from :func:`full_graph` / :func:`partial_graph` (or
            their concatenations); all must carry the same fields.
    Returns:
        the concatenated ``Batch``.
    """
    if not isinstance(batches, (list, tuple)) or not batches:
        raise ValueError("concat_batches needs a non-empty list of Batch or Data objects")
    parts = []
    for i, b in enumerate(batches):
        if isinstance(b, Batch):
            if not _pyg.has_layout(b):
                raise ValueError(f"batches[{i}] has no slice table (not built by ggik or PyG)")
            parts.append(b)
        elif isinstance(b, Data):
            parts.append(Batch.from_data_list([b]))
        else:
            raise ValueError(f"batches[{i}] is a {type(b).__name__}, not a Batch or Data")
    slices = [_pyg.slice_dict(b) for b in parts]
    keys = set(slices[0])
    for i, fields in enumerate(slices[1:], 1):
        if set(fields) != keys:
            raise ValueError(
                f"batches[{i}] has fields {sorted(fields)}, batches[0] has {sorted(keys)}"
            )
    if len(parts) == 1:
        return parts[0]

    node_counts = [int(b.num_nodes) for b in parts]
    graph_counts = [int(b.num_graphs) for b in parts]
    node_offsets = torch.tensor([0] + node_counts[:-1]).cumsum(0).tolist()
    graph_offsets = torch.tensor([0] + graph_counts[:-1]).cumsum(0).tolist()

    out = Batch(_base_cls=Data)
    slice_dict, inc_dict = {}, {}
    increments = [_pyg.inc_dict(b) for b in parts]
    for key in slices[0]:
        values = [b[key] for b in parts]
        if key == "edge_index":
            values = [v + off if off else v for v, off in zip(values, node_offsets, strict=True)]
        if isinstance(values[0], torch.Tensor):
            cat_dim = parts[0].__cat_dim__(key, values[0])
            out[key] = torch.cat(values, dim=cat_dim or 0)
        else:
            out[key] = [x for v in values for x in v]
        pieces = [slices[0][key]]
        total = slices[0][key][-1]
        for fields in slices[1:]:
            s = fields[key]
            pieces.append(s[1:] + total)
            total = total + s[-1]
        slice_dict[key] = torch.cat(pieces)
        incs = [fields[key] for fields in increments]
        if any(x is None for x in incs):
            inc_dict[key] = None
        else:
            if key == "edge_index":
                incs = [x + off for x, off in zip(incs, node_offsets, strict=True)]
            inc_dict[key] = torch.cat(incs)
    out.num_nodes = sum(node_counts)
    out.batch = torch.cat([b.batch + off for b, off in zip(parts, graph_offsets, strict=True)])
    ptrs = [parts[0].ptr] + [
        b.ptr[1:] + off for b, off in zip(parts[1:], node_offsets[1:], strict=True)
    ]
    out.ptr = torch.cat(ptrs)
    num_nodes_list = [n for b in parts for n in _pyg.num_nodes_list(b)]
    _pyg.set_layout(out, sum(graph_counts), slice_dict, inc_dict, num_nodes_list)
    return out
