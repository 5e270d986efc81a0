"""The per-robot layout of the distance-geometric graph: nodes, anchors and known edges.

Everything here is computed once per robot object (float64) and cached; graph building and
joint recovery only index into it.
"""

from __future__ import annotations

import math
import weakref

import torch

from ..robots import Robot, sample_uniform

__all__ = ["GraphStructure", "structure", "BASE", "JOINT", "END_EFFECTOR"]

# Node types (the first three channels of ``h``).
BASE, JOINT, END_EFFECTOR = 0, 1, 2

# Constant-distance detection: configurations drawn within the limits and the relative spread
# below which a distance counts as constant (measured: constant ~1e-15, next smallest ~1e-2).
_DETECT_SAMPLES = 1024
_DETECT_SEED = 20230417
_CONST_TOL = 1e-9
# A zero-angle point closer than this to its joint axis carries no angle information.
_AXIS_TOL = 1e-9

# p0, x, y, q0 in F0: identical in every problem.
_BASE_POINTS = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class GraphStructure:
    r"""Node layout, anchors and known edges of one robot's graph (see :func:`structure`).

    Attributes (CPU tensors; float tensors are float64 masters):
        robot_name (str), dof (int) n, num_nodes (int) N, num_edges (int) E = N(N-1),
        has_rn (bool): the extra end-effector anchor :math:`r_n = p_n + x_n` is the last node.
        node_type (N,) long: 0 base (p0, x, y, q0), 1 joint, 2 end effector (pn, qn, rn).
        known_node (N,) bool: anchors, i.e. positions known in a partial graph.
        h (N, 4): one-hot ``node_type`` (3 channels) + ``known_node`` as 0/1 (1 channel).
        edge_index (2, E) long: every ordered pair i != j, grouped by target
            (``edge_index[1]`` is non-decreasing).
        known_edge (E,) bool: distance known in a partial graph (constant or anchor-anchor).
        constant_edge (E,) bool: distance the same in every configuration.
        edge_length (E,): the constant distances (0 where not constant).
        constant_node (N,) bool: position the same in every configuration (e.g. p1 on joint
            1's axis); informational, such nodes are not treated as known.
        base_points (4, 3): p0, x, y, q0.
        lower, upper (n,): joint limits used for wrapping recovered angles.
    """

    def __init__(self, robot: Robot):
        self._casts: dict = {}
        self._layouts: dict = {}
        self.robot_name = robot.name
        n = self.dof = robot.dof
        self.has_rn = _needs_rn(robot)
        N = self.num_nodes = 2 * (n + 1) + 2 + int(self.has_rn)
        self.num_edges = N * (N - 1)
        f64 = torch.float64

        node_type = torch.full((N,), JOINT, dtype=torch.long)
        node_type[:4] = BASE
        ee_nodes = [N - 2, N - 1] if not self.has_rn else [N - 3, N - 2, N - 1]
        node_type[ee_nodes] = END_EFFECTOR
        self.node_type = node_type
        known_node = torch.zeros(N, dtype=torch.bool)
        known_node[:4] = True
        known_node[ee_nodes] = True
        self.known_node = known_node
        self.h = torch.cat(
            [torch.nn.functional.one_hot(node_type, 3).to(f64), known_node.to(f64)[:, None]], 1
        )
        self.base_points = torch.tensor(_BASE_POINTS, dtype=f64)
        self.ee_nodes = torch.tensor(ee_nodes, dtype=torch.long)

        # Edges grouped by target node: for target i, sources 0..N-1 without i.
        tgt = torch.arange(N).repeat_interleave(N - 1)
        src = torch.arange(N).repeat(N, 1)[~torch.eye(N, dtype=torch.bool)]
        self.edge_index = torch.stack([src, tgt])
        # Each undirected pair once (src < tgt) and, per directed edge, its undirected slot.
        und = src < tgt
        self.und_src, self.und_dst = src[und], tgt[und]
        slot = torch.full((N, N), -1, dtype=torch.long)
        slot[self.und_src, self.und_dst] = torch.arange(int(und.sum()))
        slot = torch.maximum(slot, slot.T)
        self.edge_to_und = slot[src, tgt]

        # the robot's float64 masters: exact whatever its dtype
        self.lower = robot.limits64[0].detach().to("cpu", f64).clone()
        self.upper = robot.limits64[1].detach().to("cpu", f64).clone()

        # --- constant distances, detected numerically on random configurations -------------
        gen = torch.Generator().manual_seed(_DETECT_SEED)
        q = sample_uniform(self.lower, self.upper, _DETECT_SAMPLES, gen)
        P = _points(robot, q, self)  # (S, N, 3)
        d = (P[:, self.und_src] - P[:, self.und_dst]).norm(dim=-1)  # (S, E/2)
        d_max, d_min = d.max(0).values, d.min(0).values
        const_und = (d_max - d_min) <= _CONST_TOL * d_max.clamp(min=1.0)
        self.constant_edge = const_und[self.edge_to_und]
        self.edge_length = torch.where(const_und, d.mean(0), 0.0)[self.edge_to_und]
        anchor_pair = known_node[src] & known_node[tgt]
        self.known_edge = self.constant_edge | anchor_pair
        # Partial graphs rely on this layout: base anchors first, goal anchors last.
        k = len(ee_nodes)
        assert bool(known_node[:4].all() and known_node[N - k :].all())
        assert not bool(known_node[4 : N - k].any())
        spread = (P.amax(0) - P.amin(0)).norm(dim=-1)
        self.constant_node = spread <= _CONST_TOL

        # --- joint recovery: zero-angle geometry of the points each link carries -----------
        self._init_recovery(robot)

    # -- joint recovery tables ------------------------------------------------------------

    def _init_recovery(self, robot: Robot) -> None:
        n, N = self.dof, self.num_nodes
        A_R = robot.A_R.detach().to("cpu", torch.float64)
        A_t = robot.A_t.detach().to("cpu", torch.float64)
        self.A_R, self.A_t = A_R.clone(), A_t.clone()
        # Link i (1-based) carries p_i, q_i (and r_n on the last link); in F(i-1) at theta_i = 0
        # they sit at A_t, A_t + z and A_t + x of A_i.
        idx = torch.zeros(n, 3, dtype=torch.long)
        local = torch.zeros(n, 3, 3, dtype=torch.float64)
        weight = torch.zeros(n, 3, dtype=torch.float64)
        for i in range(n):
            idx[i, 0], idx[i, 1] = 4 + 2 * i, 5 + 2 * i
            local[i, 0] = A_t[i]
            local[i, 1] = A_t[i] + A_R[i, :, 2]
            if i == n - 1 and self.has_rn:
                idx[i, 2] = N - 1
                local[i, 2] = A_t[i] + A_R[i, :, 0]
            else:
                idx[i, 2] = idx[i, 0]  # padding, weight 0
            k = 3 if (i == n - 1 and self.has_rn) else 2
            off_axis = local[i, :k, :2].norm(dim=-1) > _AXIS_TOL
            weight[i, :k] = off_axis.to(torch.float64)
        # Python-float tables for the coordinates-first sweep in recover.py. Only the
        # components perpendicular to the axis enter the 1-D Procrustes; points on the axis
        # (weight 0) are left out.
        self.link_points = [
            [
                (int(idx[i, k]), float(local[i, k, 0]), float(local[i, k, 1]))
                for k in range(3)
                if weight[i, k] > 0
            ]
            for i in range(n)
        ]
        # The last joint also maps the zero-angle EE frame axes (columns of A_n in F(n-1))
        # onto the goal's: direction vectors with the same perpendicular components.
        self.goal_axes = [(k, float(A_R[n - 1, 0, k]), float(A_R[n - 1, 1, k])) for k in range(3)]
        self.A_R_list = A_R.tolist()
        self.A_t_list = A_t.tolist()

        # Joints all of whose points lie on their axis (i < n) are collinear with the next
        # joint: their angles only matter as a sum, split after the sweep (see recover.py).
        degenerate = [bool(weight[i].sum() == 0) and i < n - 1 for i in range(n)]
        self.degenerate = degenerate
        groups = []
        i = 0
        while i < n:
            j = i
            while degenerate[j]:
                j += 1
            if j > i:
                # sign of each member's axis relative to the group's last axis
                signs = []
                for k in range(i, j + 1):
                    s = 1.0
                    for m in range(k, j):
                        s *= float(torch.sign(A_R[m, 2, 2]))
                    signs.append(s)
                groups.append((list(range(i, j + 1)), signs))
            i = j + 1
        self.collinear_groups = groups
        self._split_tables = [_split_table(m, sg, self.lower, self.upper) for m, sg in groups]

    # -- per dtype/device copies ----------------------------------------------------------

    def cast(self, name: str, dtype: torch.dtype | None, device: torch.device) -> torch.Tensor:
        """A cached copy of tensor attribute ``name`` in ``dtype`` (None: keep) on ``device``."""
        key = (name, dtype, device)
        out = self._casts.get(key)
        if out is None:
            out = getattr(self, name).to(device=device, dtype=dtype)
            self._casts[key] = out
        return out

    def split_table(self, group: int, dtype: torch.dtype, device: torch.device) -> dict:
        """The split constants of collinear group ``group`` in ``dtype`` on ``device``."""
        key = ("split", group, dtype, device)
        out = self._casts.get(key)
        if out is None:
            table = self._split_tables[group]
            out = {k: v.to(device=device, dtype=dtype) for k, v in table.items()}
            self._casts[key] = out
        return out

    def __repr__(self) -> str:
        und = int(self.known_edge.sum()) // 2
        return (
            f"GraphStructure(robot={self.robot_name!r}, dof={self.dof}, num_nodes="
            f"{self.num_nodes}, known_edges={und}/{self.num_edges // 2} undirected, "
            f"has_rn={self.has_rn})"
        )

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_casts"], state["_layouts"] = {}, {}
        return state


def _split_table(members, signs, lower, upper) -> dict:
    """Constants of the minimum-norm split of one collinear group (see recover._split): with
    phi_k = s_k theta_k the constraint is sum phi = Psi and the optimum is
    phi_k = clamp(lam, lo_k, hi_k), where g(lam) = sum_k phi_k is piecewise linear with
    breakpoints at the limits."""
    s = torch.tensor(signs, dtype=torch.float64)
    lo = torch.where(s > 0, lower[members], -upper[members])
    hi = torch.where(s > 0, upper[members], -lower[members])
    breaks = torch.cat([lo, hi]).sort().values
    g = torch.clamp(breaks.unsqueeze(-1), lo, hi).sum(-1)
    span = float(torch.maximum(lo.abs(), hi.abs()).sum())
    turns = int(math.ceil((span + math.pi) / (2 * math.pi)))
    shifts = torch.arange(-turns, turns + 1, dtype=torch.float64) * (2 * math.pi)
    return {"signs": s, "lo": lo, "hi": hi, "breaks": breaks, "g": g, "shifts": shifts}


def _needs_rn(robot: Robot) -> bool:
    """True unless the EE origin lies on the last joint axis with its z along that axis (then
    p_n and q_n pin everything but the roll, which the last joint supplies)."""
    A_R = robot.A_R[-1].detach().to("cpu", torch.float64)
    A_t = robot.A_t[-1].detach().to("cpu", torch.float64)
    on_axis = float(A_t[:2].norm()) <= _AXIS_TOL
    z_along = float(A_R[:2, 2].norm()) <= _AXIS_TOL
    return not (on_axis and z_along)


def _points(robot: Robot, q: torch.Tensor, struct: GraphStructure) -> torch.Tensor:
    """(..., dof) -> (..., N, 3) node positions in F0 (see :func:`ggik.graph.points`)."""
    origins, zs = robot.frames(q)
    x_ee = robot.fk_canonical(q)[..., :3, 0] if struct.has_rn else None
    return _assemble_points(struct, origins, zs, x_ee)


def _assemble_points(struct: GraphStructure, origins, zs, x_ee) -> torch.Tensor:
    """Node positions from the frames' origins and z axes (..., n+1, 3) and, with r_n, the EE
    frame's x axis (..., 3)."""
    lead = origins.shape[:-2]
    o, z = origins[..., 1:, :], zs[..., 1:, :]
    joints = torch.stack([o, o + z], -2).reshape(lead + (2 * struct.dof, 3))
    base = struct.cast("base_points", origins.dtype, origins.device).expand(lead + (4, 3))
    parts = [base, joints]
    if struct.has_rn:
        parts.append((origins[..., -1, :] + x_ee).unsqueeze(-2))
    return torch.cat(parts, -2)


def structure(robot: Robot) -> GraphStructure:
    """The graph layout of ``robot``, computed once per robot object (float64) and cached.

    Nodes, in order: p0, x, y, q0, p1, q1, ..., pn, qn, and r_n = p_n + x_n when the end
    effector is off the last joint axis or its z is not along it (then N = 2(n+1) + 3, else
    2(n+1) + 2). Anchors (known positions in a partial graph): p0, x, y, q0, pn, qn (, rn).
    Known edges: every distance that is constant over 1,024 random configurations within the
    limits (relative spread <= 1e-9), plus every anchor-anchor pair.

    Args:
        robot: a :class:`ggik.Robot` (any dtype or device).
    Returns:
        its :class:`GraphStructure`.
    """
    if not isinstance(robot, Robot):
        raise TypeError(f"structure() needs a ggik Robot, got {type(robot).__name__}")
    struct = _CACHE.get(robot)
    if struct is None or struct.robot_name != robot.name:
        struct = GraphStructure(robot)
        _CACHE[robot] = struct
    return struct
