"""The graph layer: node layout, known edges, vectorised batches and joint recovery."""

from __future__ import annotations

import math
import pickle

import pytest
import torch
from torch.testing import assert_close
from torch_geometric.data import Batch, Data

import ggik
from ggik.graph import (
    BASE,
    END_EFFECTOR,
    JOINT,
    concat_batches,
    full_graph,
    joints_from_points,
    partial_graph,
    points,
    problem_graphs,
    structure,
)

ROBOTS = ["kuka", "lwa4d", "lwa4p", "panda", "ur10"]
# docs/design.md, "The distance-geometric graph": known undirected edges of N(N-1)/2.
KNOWN_EDGES = {"kuka": (61, 153), "lwa4d": (73, 153), "lwa4p": (60, 120), "panda": (67, 153)}
KNOWN_EDGES["ur10"] = (54, 120)


pytestmark = pytest.mark.usefixtures("one_thread")  # tiny tensor ops (see conftest.py)


@pytest.fixture(scope="module")
def robots64():
    return {name: ggik.load_robot(name).double() for name in ROBOTS}


def _wrap_diff(a, b):
    return torch.remainder(a - b + math.pi, 2 * math.pi) - math.pi


def _angle_close(robot, q_rec, q, atol=1e-6):
    """Equal, modulo 2π on joints whose limits span more than 2π."""
    wide = (robot.upper - robot.lower) > 2 * math.pi + 1e-12
    diff = torch.where(wide, _wrap_diff(q_rec, q), q_rec - q)
    assert float(diff.abs().max()) <= atol, float(diff.abs().max())


# -- random chains written as URDF -----------------------------------------------------------


def _joint_xml(name, parent, child, xyz, rpy, axis, lower=None, upper=None, kind="revolute"):
    fmt = lambda v: " ".join(f"{x:.17g}" for x in v)
    limit = ""
    if kind == "revolute":
        limit = f'<limit lower="{lower:.17g}" upper="{upper:.17g}" effort="1" velocity="1"/>'
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/><axis xyz="{fmt(axis)}"/>{limit}</joint>'
    )


def write_chain(path, joints, ee_xyz, ee_rpy, name="chain"):
    """joints: list of dicts with xyz, rpy, axis, and lower/upper or kind="continuous"."""
    links = ["base"] + [f"l{i}" for i in range(len(joints))] + ["tool"]
    xml = [f'<?xml version="1.0"?><robot name="{name}">']
    xml += [f'<link name="{link}"/>' for link in links]
    for i, j in enumerate(joints):
        xml.append(
            _joint_xml(
                f"j{i}",
                links[i],
                links[i + 1],
                j["xyz"],
                j["rpy"],
                j["axis"],
                j.get("lower"),
                j.get("upper"),
                j.get("kind", "revolute"),
            )
        )
    xml.append(_joint_xml("tool_joint", links[-2], "tool", ee_xyz, ee_rpy, (1, 0, 0), kind="fixed"))
    xml.append("</robot>")
    path.write_text("\n".join(xml))
    return path


def random_joints(gen, n):
    def u(lo, hi, k=3):
        return (lo + (hi - lo) * torch.rand(k, generator=gen, dtype=torch.float64)).tolist()

    axes = [(0, 0, 1), (0, 1, 0), (0, 0, -1), (1, 0, 0), (0, -1, 0)]
    joints = []
    for _ in range(n):
        pick = int(torch.randint(len(axes) + 1, (1,), generator=gen))
        axis = axes[pick] if pick < len(axes) else u(-1, 1)
        span = float(torch.rand(1, generator=gen, dtype=torch.float64)) * 2.5 + 0.5
        joints.append(dict(xyz=u(-0.3, 0.3), rpy=u(-math.pi, math.pi), axis=axis))
        joints[-1].update(lower=-span, upper=span)
    return joints


def chain_cases(tmp_path):
    """(label, path, expect_rn, expect_groups) for the hand-made and random chains."""
    gen = torch.Generator().manual_seed(7)
    cases = []
    # random chains with an EE off the last axis (r_n needed)
    for k, n in enumerate((3, 6, 7)):
        joints = random_joints(gen, n)
        path = write_chain(tmp_path / f"random{k}.urdf", joints, (0.05, 0.02, 0.1), (0.3, 0, 0))
        cases.append((f"random{n}", path, True, 0))
    # EE on the last axis, z along it: no r_n; axes along y and -z, a continuous and a
    # wider-than-2π joint
    joints = random_joints(gen, 5)
    joints[1]["axis"], joints[3]["axis"] = (0, 1, 0), (0, 0, -1)
    joints[2] = dict(xyz=(0.1, 0, 0.2), rpy=(0.5, 0, 0), axis=(0, 0, -1), kind="continuous")
    joints[4].update(axis=(0, 0, 1), lower=-2 * math.pi, upper=2 * math.pi)
    path = write_chain(tmp_path / "on_axis.urdf", joints, (0, 0, 0.12), (0, 0, 0.4))
    cases.append(("on_axis", path, False, 0))
    # EE on the last axis but its z turned away from it: r_n needed
    path = write_chain(tmp_path / "tilted_tool.urdf", joints, (0, 0, 0.1), (0.7, 0, 0))
    cases.append(("tilted_tool", path, True, 0))
    # two consecutive collinear axes (joint 3 on joint 2's axis, opposite sign)
    joints = random_joints(gen, 6)
    joints[1]["axis"] = (0, 0, 1)
    joints[2] = dict(xyz=(0, 0, 0.15), rpy=(0, 0, 0.7), axis=(0, 0, -1), lower=-2.0, upper=1.5)
    path = write_chain(tmp_path / "collinear2.urdf", joints, (0.03, 0, 0.08), (0, 0.2, 0))
    cases.append(("collinear2", path, True, 1))
    # three collinear axes, the last of them the first joint of the chain's tail
    joints = random_joints(gen, 5)
    joints[0]["axis"] = (0, 1, 0)
    joints[1] = dict(xyz=(0, 0.1, 0), rpy=(0, 0.3, 0), axis=(0, 1, 0), lower=-1.0, upper=2.5)
    joints[2] = dict(xyz=(0, -0.2, 0), rpy=(0, 1.1, 0), axis=(0, -1, 0), kind="continuous")
    joints[4]["axis"] = (0, 0, 1)
    path = write_chain(tmp_path / "collinear3.urdf", joints, (0, 0, 0.1), (0, 0, 0))
    cases.append(("collinear3", path, False, 1))
    return cases


# -- layout -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_layout_and_anchors(robots64, name):
    robot = robots64[name]
    s = structure(robot)
    n = robot.dof
    assert s.num_nodes == {7: 18, 6: 16}[n] and not s.has_rn
    N = s.num_nodes
    expected_type = [BASE] * 4 + [JOINT] * (2 * n - 2) + [END_EFFECTOR] * 2
    assert s.node_type.tolist() == expected_type
    assert s.known_node.nonzero().flatten().tolist() == [0, 1, 2, 3, N - 2, N - 1]
    assert_close(s.h[:, :3], torch.nn.functional.one_hot(s.node_type, 3).double())
    assert_close(s.h[:, 3], s.known_node.double())
    # every ordered pair once, no self loops
    src, dst = s.edge_index
    assert s.edge_index.shape == (2, N * (N - 1)) and bool((src != dst).all())
    assert len(set(zip(src.tolist(), dst.tolist(), strict=True))) == N * (N - 1)
    # the base points
    q = robot.sample(3)
    P = points(robot, q)
    base = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 0, 1]], dtype=torch.float64)
    assert_close(P[:, :4], base.expand(3, 4, 3))
    origins, zs = robot.frames(q)
    assert_close(P[:, 4::2], origins[:, 1:])
    assert_close(P[:, 5::2], origins[:, 1:] + zs[:, 1:])


@pytest.mark.parametrize("name", ROBOTS)
def test_known_edge_counts(robots64, name):
    s = structure(robots64[name])
    known, total = KNOWN_EDGES[name]
    assert s.num_edges // 2 == total
    assert int(s.known_edge.sum()) == 2 * known
    # symmetric: (i, j) known iff (j, i) known
    M = torch.zeros(s.num_nodes, s.num_nodes, dtype=torch.bool)
    M[s.edge_index[0], s.edge_index[1]] = s.known_edge
    assert torch.equal(M, M.T)


def test_structure_is_cached(robots64):
    robot = ggik.load_robot("panda")
    s = structure(robot)
    assert structure(robot) is s
    robot.double()  # same object, new dtype: the structure (float64 masters) stays valid
    assert structure(robot) is s
    assert structure(ggik.load_robot("panda")) is not s


@pytest.mark.parametrize("name", ROBOTS)
def test_partial_matches_full(robots64, name):
    robot = robots64[name]
    q = robot.sample(1000)
    full = full_graph(robot, q)
    partial = partial_graph(robot, robot.fk(q))
    assert_close(full.T_goal, robot.fk(q))
    assert_close(partial.T_goal, robot.fk(q))
    ke, kn = partial.known_edge, partial.known_node
    assert bool(full.known_edge.all()) and bool(full.known_node.all())
    assert_close(partial.edge_attr[ke], full.edge_attr[ke], atol=1e-9, rtol=0)
    assert float(partial.edge_attr[~ke].abs().max()) == 0.0
    assert_close(partial.pos[kn], full.pos[kn], atol=1e-9, rtol=0)
    assert float(partial.pos[~kn].abs().max()) == 0.0
    # full distances are the distances of full positions
    src, dst = full.edge_index
    assert_close(full.edge_attr[:, 0], (full.pos[src] - full.pos[dst]).norm(dim=-1))
    assert_close(partial.h, full.h)


@pytest.mark.parametrize("name", ROBOTS)
def test_known_iff_constant_on_fresh_configurations(robots64, name):
    robot = robots64[name]
    s = structure(robot)
    gen = torch.Generator().manual_seed(12345)  # not the detection seed
    P = points(robot, robot.sample(2000, gen))
    src, dst = s.edge_index
    d = (P[:, src] - P[:, dst]).norm(dim=-1)
    spread = d.amax(0) - d.amin(0)
    assert float(spread[s.constant_edge].max()) < 1e-12
    assert float(spread[~s.constant_edge].min()) > 1e-3
    anchor_pair = s.known_node[src] & s.known_node[dst]
    assert torch.equal(s.known_edge, s.constant_edge | anchor_pair)
    assert_close(d[0, s.constant_edge], s.edge_length[s.constant_edge], atol=1e-12, rtol=0)


# -- joint recovery -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_round_trip_builtin(robots64, name):
    robot = robots64[name]
    q = robot.sample(1000)
    T = robot.fk(q)
    q_rec = joints_from_points(robot, points(robot, q), T)
    assert q_rec.shape == q.shape and q_rec.dtype == torch.float64
    _angle_close(robot, q_rec, q)
    assert bool(robot.within_limits(q_rec).all())
    assert_close(robot.fk(q_rec), T, atol=1e-9, rtol=0)


@pytest.mark.parametrize("name", ["kuka", "ur10"])
def test_round_trip_float32(name):
    robot = ggik.load_robot(name)  # float32 buffers
    q = robot.sample(1000)
    T = robot.fk(q)
    q_rec = joints_from_points(robot, points(robot, q), T)
    assert q_rec.dtype == torch.float32
    assert float(_wrap_diff(q_rec, q).abs().max()) < 1e-5
    assert_close(robot.fk(q_rec), T, atol=1e-5, rtol=0)


def test_round_trip_urdf_chains(tmp_path):
    for label, path, expect_rn, expect_groups in chain_cases(tmp_path):
        robot = ggik.load_robot(path).double()
        s = structure(robot)
        assert s.has_rn == expect_rn, label
        assert len(s.collinear_groups) == expect_groups, label
        assert s.num_nodes == 2 * (robot.dof + 1) + 2 + int(expect_rn)
        q = robot.sample(1000)
        T = robot.fk(q)
        P = points(robot, q)
        if expect_rn:
            T0 = robot.canonical_from_base(T)
            assert_close(P[:, -1], T0[:, :3, 3] + T0[:, :3, 0])
            assert int(s.node_type[-1]) == END_EFFECTOR and bool(s.known_node[-1])
        q_rec = joints_from_points(robot, P, T)
        assert_close(robot.fk(q_rec), T, atol=1e-9, rtol=0, msg=label)
        assert_close(points(robot, q_rec), P, atol=1e-9, rtol=0, msg=label)
        assert bool(robot.within_limits(q_rec).all()), label
        # joints outside collinear groups come back as they were (groups: see the split test)
        grouped = {k for members, _ in s.collinear_groups for k in members}
        free = [k for k in range(robot.dof) if k not in grouped]
        wide = ((robot.upper - robot.lower) > 2 * math.pi + 1e-12)[free]
        d_free = torch.where(
            wide, _wrap_diff(q_rec[:, free], q[:, free]), q_rec[:, free] - q[:, free]
        )
        assert float(d_free.abs().max()) < 1e-6, label
        # the partial graph of the goal agrees with the full graph on known edges
        full, partial = full_graph(robot, q[:50]), partial_graph(robot, T[:50])
        ke = partial.known_edge
        assert_close(partial.edge_attr[ke], full.edge_attr[ke], atol=1e-9, rtol=0, msg=label)


@pytest.mark.parametrize("label", ["collinear2", "collinear3"])
def test_collinear_split_is_minimum_norm(tmp_path, label):
    path = [c for c in chain_cases(tmp_path) if c[0] == label][0][1]
    robot = ggik.load_robot(path).double()
    ((members, signs),) = structure(robot).collinear_groups
    assert len(members) == {"collinear2": 2, "collinear3": 3}[label]
    assert signs[-1] == 1.0 and -1.0 in signs  # one axis of each group points the other way
    q = robot.sample(100)
    q_rec = joints_from_points(robot, points(robot, q), robot.fk(q))
    s = torch.tensor(signs, dtype=torch.float64)
    lo, hi = robot.lower[members], robot.upper[members]
    # same combined rotation about the shared line (mod 2π), inside the limits
    psi = (q[:, members] * s).sum(-1)
    assert float(_wrap_diff((q_rec[:, members] * s).sum(-1), psi).abs().max()) < 1e-9
    assert bool(((q_rec[:, members] >= lo) & (q_rec[:, members] <= hi)).all())
    # random search over splits with the same rotation: none has a smaller norm than ours
    gen = torch.Generator().manual_seed(3)
    K = 20000
    head = lo[:-1] + torch.rand(100, K, len(members) - 1, generator=gen, dtype=torch.float64) * (
        hi[:-1] - lo[:-1]
    )
    last = psi[:, None] - (head * s[:-1]).sum(-1)  # s_last = 1
    shifts = torch.arange(-3, 4, dtype=torch.float64) * 2 * math.pi
    lasts = last[..., None] + shifts
    ok = (lasts >= lo[-1]) & (lasts <= hi[-1])
    cost = head.square().sum(-1, keepdim=True) + lasts.square()
    best = torch.where(ok, cost, math.inf).flatten(1).amin(1)
    ours = q_rec[:, members].square().sum(-1)
    assert bool(torch.isfinite(best).any())
    assert bool((ours <= best + 1e-9).all())
    assert float((best - ours).max()) > 0  # the search is not trivially matched


def test_wrap_rules(robots64):
    # nearest 0 among several 2π shifts inside the limits (UR10: ±2π)
    ur10 = robots64["ur10"]
    q = torch.tensor([3.5, -0.3, 0.2, -4.0, 1.0, 5.0], dtype=torch.float64)
    q_rec = joints_from_points(ur10, points(ur10, q), ur10.fk(q))
    expected = [3.5 - 2 * math.pi, -0.3, 0.2, -4.0 + 2 * math.pi, 1.0, 5.0 - 2 * math.pi]
    assert_close(q_rec, torch.tensor(expected, dtype=torch.float64), atol=1e-9, rtol=0)
    # no shift fits: the angle nearest the limit interval, not clamped (Panda joint 4 < 0)
    panda = robots64["panda"]
    q = torch.tensor([0.1, 0.2, 0.3, 0.5, 0.4, 1.0, 0.2], dtype=torch.float64)
    q_rec = joints_from_points(panda, points(panda, q), panda.fk(q))
    assert_close(q_rec, q, atol=1e-9, rtol=0)


def test_ur10_wrap_prefers_nearest_zero(robots64):
    robot = robots64["ur10"]
    q = robot.sample(500)
    q_rec = joints_from_points(robot, points(robot, q), robot.fk(q))
    wide = (robot.upper - robot.lower) > 2 * math.pi + 1e-12
    assert bool((q_rec[:, wide].abs() <= math.pi + 1e-12).all())


def test_broadcast_leading_dims(robots64):
    robot = robots64["panda"]
    B, S = 4, 3
    q = robot.sample(B * S).view(B, S, -1)
    P = points(robot, q)  # (B, S, N, 3)
    T = robot.fk(q[:, :1])  # (B, 1, 4, 4): one goal per problem
    q_rec = joints_from_points(robot, P, T)
    assert q_rec.shape == (B, S, robot.dof)
    for b in range(B):
        for s in range(S):
            single = joints_from_points(robot, P[b, s], T[b, 0])
            assert_close(q_rec[b, s], single, atol=1e-12, rtol=0)
    # sample 0 of each problem is the configuration of its goal
    _angle_close(robot, q_rec[:, 0], q[:, 0])


def test_recovery_under_noise_stays_near_goal(robots64):
    robot = robots64["panda"]
    q = robot.sample(200)
    T = robot.fk(q)
    P = points(robot, q)
    s = structure(robot)
    noisy = P + 1e-3 * torch.randn_like(P) * (~s.known_node)[:, None]
    err = (robot.fk(joints_from_points(robot, noisy, T))[:, :3, 3] - T[:, :3, 3]).norm(dim=-1)
    assert float(err.median()) < 5e-3  # of the order of the 1 mm noise, not of the arm


def _degenerate_point_sets(robot, q):
    """Point sets (B, N, 3) where recovery meets 0/0: every point at the origin; every point
    at one spot (zero-length links); every frame collapsed onto the base frame's p0 and q0
    (zero-length links along joint 1's axis); every point on F0's z axis."""
    P = points(robot, q)
    s = structure(robot)
    collapsed = P.clone()
    collapsed[:, 4:] = P[:, [0, 3]].repeat(1, (s.num_nodes - 4 + 1) // 2, 1)[:, : s.num_nodes - 4]
    on_axis = P.clone()
    on_axis[..., :2] = 0
    return {
        "origin": torch.zeros_like(P),
        "one_spot": torch.full_like(P, 0.3),
        "collapsed": collapsed,
        "on_axis": on_axis,
    }


def _recovery_grad(robot, pos, T):
    pos = pos.clone().requires_grad_(True)
    q = joints_from_points(robot, pos, T, validate=False)
    loss = 0.5 * (robot.fk(q)[..., :3, 3] - T[..., :3, 3]).square().sum()  # the pose term
    loss.backward()
    return q, pos.grad


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_recovery_gradients_are_finite_at_degenerate_points(tmp_path, dtype):
    robots = [ggik.load_robot(name) for name in ROBOTS]
    robots += [ggik.load_robot(path) for label, path, _, _ in chain_cases(tmp_path)
               if label.startswith("collinear")]  # fmt: skip
    for robot in robots:
        robot = robot.to(dtype)
        q = robot.sample(3, torch.Generator().manual_seed(0))
        T = robot.fk(q)
        for label, pos in _degenerate_point_sets(robot, q).items():
            q_rec, grad = _recovery_grad(robot, pos, T)
            assert bool(torch.isfinite(q_rec).all()), (robot.name, label)
            assert bool(torch.isfinite(grad).all()), (robot.name, label)
        # and the pose term of the CVAE, as training calls it, on decoded points at the origin
        from ggik.models.cvae import pose_term

        full, _ = problem_graphs(robot, q)
        decoded = torch.zeros_like(full.pos, requires_grad=True)
        pose_term(decoded, full, [robot]).backward()
        assert bool(torch.isfinite(decoded.grad).all()), robot.name


def test_atan2_of_the_recovery_keeps_values_and_has_a_zero_gradient_at_the_origin():
    from ggik.graph.recover import _atan2

    y = torch.tensor([0.0, 0.0, -0.0, -0.0, 1.0, 0.0, -2.0], requires_grad=True)
    x = torch.tensor([0.0, -0.0, -0.0, 0.0, 2.0, -1.0, -3.0], requires_grad=True)
    theta = _atan2(y, x)
    assert_close(theta, torch.atan2(y, x), rtol=0, atol=0)  # signed zeros: 0, pi, -pi, -0
    assert torch.equal(torch.signbit(theta), torch.signbit(torch.atan2(y, x)))
    theta.sum().backward()
    r2 = y.detach() ** 2 + x.detach() ** 2
    expected_y = torch.where(r2 > 0, x.detach() / r2.clamp_min(1e-30), 0.0)
    expected_x = torch.where(r2 > 0, -y.detach() / r2.clamp_min(1e-30), 0.0)
    assert_close(y.grad, expected_y)
    assert_close(x.grad, expected_x)


# -- batches --------------------------------------------------------------------------------------


def _assert_graph_equal(a: Data, b: Data):
    assert sorted(a.keys()) == sorted(b.keys())
    for key in a.keys():
        va, vb = a[key], b[key]
        if isinstance(va, torch.Tensor):
            assert va.dtype == vb.dtype, key
            assert_close(va, vb, atol=0, rtol=0, msg=key)
        else:
            assert va == vb, key
    assert a.num_nodes == b.num_nodes


def test_single_data_and_batch_indexing(robots64):
    robot = robots64["lwa4p"]
    q = robot.sample(6)
    batch = full_graph(robot, q)
    assert isinstance(batch, Batch) and batch.num_graphs == 6 and len(batch) == 6
    assert batch.robot_name == ["lwa4p"] * 6
    N = structure(robot).num_nodes
    assert torch.equal(batch.batch, torch.arange(6).repeat_interleave(N))
    assert torch.equal(batch.ptr, torch.arange(7) * N)
    data_list = batch.to_data_list()
    assert len(data_list) == 6
    for i in range(6):
        single = full_graph(robot, q[i])
        assert isinstance(single, Data) and not isinstance(single, Batch)
        assert single.T_goal.shape == (1, 4, 4) and single.edge_attr.shape == (N * (N - 1), 1)
        _assert_graph_equal(batch[i], single)
        _assert_graph_equal(data_list[i], single)
    # PyG's own collation of the singles gives the same batch
    ref = Batch.from_data_list([full_graph(robot, q[i]) for i in range(6)])
    for key in ref.keys():
        if isinstance(ref[key], torch.Tensor):
            assert_close(batch[key], ref[key], atol=0, rtol=0, msg=key)
        else:
            assert batch[key] == ref[key]
    for key in ref._slice_dict:
        assert torch.equal(batch._slice_dict[key], ref._slice_dict[key]), key
    sub = batch[[1, 3]]
    _assert_graph_equal(sub[1], single := full_graph(robot, q[3]))
    # survives pickling (DataLoader workers) and partial graphs index the same way
    _assert_graph_equal(pickle.loads(pickle.dumps(batch))[2], full_graph(robot, q[2]))
    partial = partial_graph(robot, robot.fk(q))
    _assert_graph_equal(partial[4], partial_graph(robot, robot.fk(q[4])))
    assert single.num_nodes == N


def test_pyg_batch_bookkeeping_is_what_from_data_list_writes(robots64):
    """ggik writes PyG's private Batch fields itself (ggik.graph._pyg); if a PyG release renames
    or reshapes them, this fails and says where to look."""
    from ggik.graph import _pyg

    def fail(what):
        pytest.fail(f"PyG's Batch bookkeeping changed ({what}): update ggik/graph/_pyg.py")

    panda, ur10 = robots64["panda"], robots64["ur10"]
    qp, qu = panda.sample(3), ur10.sample(2)
    ours = {
        "one robot": full_graph(panda, qp),
        "two robots": concat_batches([full_graph(panda, qp), full_graph(ur10, qu)]),
    }
    singles = {
        "one robot": [full_graph(panda, qp[i]) for i in range(3)],
        "two robots": [full_graph(panda, qp[i]) for i in range(3)]
        + [full_graph(ur10, qu[i]) for i in range(2)],
    }
    for case, batch in ours.items():
        ref = Batch.from_data_list(singles[case])
        for name in ("_num_graphs", "_slice_dict", "_inc_dict"):
            if not hasattr(ref, name):
                fail(f"from_data_list no longer sets {name}")
        if getattr(ref._store, "_num_nodes", None) is None:
            fail("from_data_list no longer sets _store._num_nodes")
        if not (_pyg.has_layout(ref) and _pyg.has_layout(batch)):
            fail("has_layout")
        if batch.num_graphs != ref.num_graphs:
            fail(f"num_graphs {batch.num_graphs} != {ref.num_graphs}")
        if _pyg.num_nodes_list(batch) != _pyg.num_nodes_list(ref):
            fail("the node counts per graph")
        for table in (_pyg.slice_dict, _pyg.inc_dict):
            mine, theirs = table(batch), table(ref)
            if set(mine) != set(theirs):
                fail(f"{table.__name__} keys {sorted(mine)} != {sorted(theirs)}")
            for key, value in theirs.items():
                if (value is None) != (mine[key] is None) or (
                    value is not None and not torch.equal(mine[key], value)
                ):
                    fail(f"{table.__name__}[{key!r}]: {mine[key]} != {value}")
        # and what PyG derives from them: single graphs, index selection
        for i, single in enumerate(singles[case]):
            _assert_graph_equal(batch.get_example(i), single)
        _assert_graph_equal(batch.index_select([2, 0])[1], singles[case][0])


def test_problem_graphs_equal_separate_calls(robots64):
    robot = robots64["kuka"]
    q = robot.sample(5)
    full, partial = problem_graphs(robot, q)
    for got, ref in ((full, full_graph(robot, q)), (partial, partial_graph(robot, robot.fk(q)))):
        for i in range(5):
            _assert_graph_equal(got[i], ref[i])
    f1, p1 = problem_graphs(robot, q[0])
    _assert_graph_equal(f1, full_graph(robot, q[0]))
    _assert_graph_equal(p1, partial_graph(robot, robot.fk(q[0])))


def test_concat_batches_mixed_robots(robots64):
    parts, singles, qs = [], [], []
    for name, B in (("panda", 3), ("ur10", 2), ("lwa4p", 1), ("panda", 2)):
        robot = robots64[name]
        q = robot.sample(B)
        parts.append(partial_graph(robot, robot.fk(q)))
        singles += [partial_graph(robot, robot.fk(q[i])) for i in range(B)]
        qs.append((robot, q))
    parts.append(singles[0])  # a Data counts as one graph
    singles.append(singles[0])
    cat = concat_batches(parts)
    ref = Batch.from_data_list(singles)
    assert cat.num_graphs == ref.num_graphs == len(singles)
    for key in ref.keys():
        if isinstance(ref[key], torch.Tensor):
            assert_close(cat[key], ref[key], atol=0, rtol=0, msg=key)
        else:
            assert cat[key] == ref[key], key
    for i, single in enumerate(singles):
        _assert_graph_equal(cat[i], single)
    # concatenating concatenations works too
    twice = concat_batches([cat, parts[1]])
    _assert_graph_equal(twice[len(singles)], parts[1][0])
    # joints recovered from the concatenated positions, robot by robot, equal each alone
    full = concat_batches([full_graph(robot, q) for robot, q in qs])
    start = 0
    for robot, q in qs:
        N = structure(robot).num_nodes
        pos = full.pos[start : start + N * len(q)].view(len(q), N, 3)
        start += N * len(q)
        alone = joints_from_points(robot, full_graph(robot, q).pos.view(len(q), N, 3), robot.fk(q))
        assert_close(joints_from_points(robot, pos, robot.fk(q)), alone, atol=0, rtol=0)


def test_dtype_follows_input():
    robot = ggik.load_robot("ur10")
    q = robot.sample(3)
    full, partial = full_graph(robot, q), partial_graph(robot, robot.fk(q))
    for g in (full, partial):
        assert g.pos.dtype == g.h.dtype == g.edge_attr.dtype == torch.float32
        assert g.known_edge.dtype == g.known_node.dtype == torch.bool
        assert g.edge_index.dtype == torch.long
    assert full_graph(robot.double(), q.double()).pos.dtype == torch.float64


# -- bad input --------------------------------------------------------------------------------


def test_bad_inputs(robots64):
    panda, ur10 = robots64["panda"], robots64["ur10"]
    q = panda.sample(4)
    T = panda.fk(q)
    scaled = T.clone()
    scaled[1, :3, :3] *= 1.01
    with pytest.raises(ValueError, match=r"T_goal\[1\] is not a rigid transform"):
        partial_graph(panda, scaled)
    reflected = T.clone()
    reflected[2, :3, 0] *= -1  # orthonormal, det -1
    with pytest.raises(ValueError, match="not a rigid transform"):
        joints_from_points(panda, points(panda, q), reflected)
    bottom = T.clone()
    bottom[0, 3, 0] = 0.5
    with pytest.raises(ValueError, match="bottom row"):
        partial_graph(panda, bottom)
    nan = T.clone()
    nan[3, 0, 3] = float("nan")
    with pytest.raises(ValueError, match="NaN or inf"):
        partial_graph(panda, nan)
    with pytest.raises(ValueError, match="NaN or inf"):
        joints_from_points(panda, points(panda, q), nan)
    with pytest.raises(ValueError, match=r"T_goal must have shape \(4, 4\) or \(B, 4, 4\)"):
        partial_graph(panda, T.view(2, 2, 4, 4))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 4, 4\)"):
        partial_graph(panda, T[:, :3])
    P = points(panda, q)
    with pytest.raises(ValueError, match=r"robot 'ur10' has 16 nodes: expected \(\.\.\., 16, 3\)"):
        joints_from_points(ur10, P, T)
    with pytest.raises(ValueError, match="expected"):
        joints_from_points(panda, P[..., :2], T)
    with pytest.raises(ValueError, match="do not broadcast"):
        joints_from_points(panda, P, T[:3])
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 7\)"):
        full_graph(panda, ur10.sample(2))
    with pytest.raises(ValueError, match=r"\(B, 7\)"):
        full_graph(panda, q.view(2, 2, 7))
    with pytest.raises(ValueError, match="NaN or inf"):
        full_graph(panda, torch.full((7,), float("nan"), dtype=torch.float64))
    with pytest.raises(ValueError, match="non-empty list"):
        concat_batches([])
    with pytest.raises(ValueError, match="fields"):
        concat_batches([full_graph(panda, q), Batch.from_data_list([Data(pos=torch.zeros(2, 3))])])
    with pytest.raises(TypeError, match="ggik Robot"):
        structure("panda")
