"""Robots and batched FK, checked against independent oracles (pinocchio, pytorch-kinematics)
on example-robot-data's URDFs and on ggik's own built-in files."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
import torch

import ggik
from ggik.metrics import rotation_error
from ggik.robots import RobotError, builtin_urdf_path

pin = pytest.importorskip("pinocchio")

F64 = torch.float64
TOL = 1e-6  # metres and radians, float64

# Expected built-in robots: name -> dof (the joint tables of docs/design.md).
BUILTIN_DOF = {"kuka": 7, "lwa4d": 7, "lwa4p": 6, "panda": 7, "ur10": 6}


# -- oracle helpers ----------------------------------------------------------------------------


class PinOracle:
    """FK of a URDF chain by pinocchio, for ggik's joint order (names)."""

    def __init__(self, path, joint_names):
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.joints = []
        for name in joint_names:
            assert self.model.existJointName(name), name
            jid = self.model.getJointId(name)
            self.joints.append((jid, self.model.joints[jid]))

    def q_pin(self, q):
        qp = pin.neutral(self.model)
        for (_, joint), v in zip(self.joints, q, strict=True):
            if joint.nq == 2:  # continuous joint: (cos, sin)
                qp[joint.idx_q : joint.idx_q + 2] = (math.cos(v), math.sin(v))
            else:
                qp[joint.idx_q] = v
        return qp

    def _frame(self, name):
        assert self.model.existFrame(name), name
        return self.model.getFrameId(name)

    def fk(self, q, base, ee):
        """(B, dof) numpy -> (B, 4, 4) pose of frame ``ee`` in frame ``base``."""
        fb, fe = self._frame(base), self._frame(ee)
        out = []
        for qi in q:
            pin.framesForwardKinematics(self.model, self.data, self.q_pin(qi))
            out.append((self.data.oMf[fb].inverse() * self.data.oMf[fe]).homogeneous)
        return torch.from_numpy(np.array(out))

    def joint_frames(self, q, base):
        """Origins and unit axes (B, dof, 3) of the chain's joints in frame ``base``, from
        pinocchio's joint placements and the joint models' own axes."""
        fb = self._frame(base)
        origins, axes = [], []
        for qi in q:
            pin.framesForwardKinematics(self.model, self.data, self.q_pin(qi))
            oMb_inv = self.data.oMf[fb].inverse()
            o, a = [], []
            for jid, _ in self.joints:
                M = oMb_inv * self.data.oMi[jid]
                o.append(M.translation.copy())
                # angular part of the joint's motion subspace: its axis in its own frame
                a.append(M.rotation @ np.asarray(self.data.joints[jid].S).reshape(6, -1)[3:, 0])
            origins.append(o)
            axes.append(a)
        return torch.from_numpy(np.array(origins)), torch.from_numpy(np.array(axes))


def _assert_poses_close(T, T_ref, tol=TOL):
    pos = (T[..., :3, 3] - T_ref[..., :3, 3]).norm(dim=-1).max().item()
    rot = rotation_error(T, T_ref).max().item()
    assert pos < tol and rot < tol, f"max position diff {pos:.3g} m, rotation diff {rot:.3g} rad"
    torch.testing.assert_close(T[..., 3, :], T_ref[..., 3, :], atol=0, rtol=0)


def _sample(robot, n, seed=0):
    return robot.sample(n, torch.Generator().manual_seed(seed))


@pytest.fixture(scope="module")
def panda64():
    return ggik.load_robot("panda").double()


# -- FK against oracles ------------------------------------------------------------------------


def test_builtin_panda_matches_example_robot_data(erd_robots, panda64):
    path = erd_robots / "panda_description/urdf/panda.urdf"
    q = _sample(panda64, 1000)
    assert panda64.within_limits(q).all()
    T = panda64.fk(q)
    assert T.shape == (1000, 4, 4) and T.dtype == F64
    _assert_poses_close(T, PinOracle(path, panda64.joint_names).fk(q.numpy(), *LINKS["panda"]))


def test_builtin_panda_matches_pytorch_kinematics(erd_robots, panda64):
    pk = pytest.importorskip("pytorch_kinematics")
    path = erd_robots / "panda_description/urdf/panda.urdf"
    chain = pk.build_serial_chain_from_urdf(path.read_bytes(), "panda_link8", "panda_link0")
    chain = chain.to(dtype=F64)
    assert chain.get_joint_parameter_names() == panda64.joint_names
    q = _sample(panda64, 1000, seed=1)
    _assert_poses_close(panda64.fk(q), chain.forward_kinematics(q).get_matrix())


LINKS = {"panda": ("panda_link0", "panda_link8"), "ur10": ("base_link", "ee_link")}


def test_builtin_ur10_is_erd_ur10_with_shifted_shoulder_lift(erd_robots):
    """ggik's ur10 at q equals ur_description's UR10 ``ee_link`` at q with q[1] - pi/2, up to a
    constant rotation of the tool frame (measured: R_erd^T R_ggik = [[0,0,1],[-1,0,0],[0,-1,0]],
    i.e. ggik's tool z is erd's ee_link x, the axis of the last joint)."""
    robot = ggik.load_robot("ur10").double()
    oracle = PinOracle(erd_robots / "ur_description/urdf/ur10_robot.urdf", robot.joint_names)
    q = _sample(robot, 200)
    T = robot.fk(q)

    def oracle_at(shift):
        q_erd = q.clone()
        q_erd[:, 1] += shift
        return oracle.fk(q_erd.numpy(), *LINKS["ur10"])

    T_erd = oracle_at(-math.pi / 2)
    torch.testing.assert_close(T[:, :3, 3], T_erd[:, :3, 3], atol=TOL, rtol=0)
    R_rel = T_erd[:, :3, :3].transpose(-1, -2) @ T[:, :3, :3]
    torch.testing.assert_close(R_rel, R_rel[:1].expand_as(R_rel), atol=TOL, rtol=0)
    expected = torch.tensor([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], dtype=F64)
    torch.testing.assert_close(R_rel[0], expected, atol=TOL, rtol=0)
    # the shift's sign matters: +pi/2 gives other positions
    wrong = (oracle_at(math.pi / 2)[:, :3, 3] - T[:, :3, 3]).norm(dim=-1)
    assert wrong.median() > 0.1


# Arms ggik does not ship: (URDF under the erd robots folder, base_link, ee_link)
UNSEEN = {
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_base", "link_eef"),
    "jaco2": (
        "kinova_description/robots/kinova.urdf",
        "j2s6s200_link_base",
        "j2s6s200_end_effector",
    ),
    "ur5_tool0": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "ur5_ee_link": ("ur_description/urdf/ur5_robot.urdf", "base_link", "ee_link"),
}


@pytest.mark.parametrize("arm", sorted(UNSEEN))
def test_unseen_arm_from_example_robot_data(erd_robots, arm):
    rel, base, ee = UNSEEN[arm]
    robot = ggik.load_robot(erd_robots / rel, base_link=base, ee_link=ee).double()
    assert (robot.base_link, robot.ee_link) == (base, ee)
    assert robot.dof == (7 if arm == "xarm7" else 6)
    q = _sample(robot, 1000)
    T = robot.fk(q)
    _assert_poses_close(T, PinOracle(erd_robots / rel, robot.joint_names).fk(q.numpy(), base, ee))


@pytest.mark.parametrize("name", sorted(BUILTIN_DOF))
def test_builtin_files_fk_and_frames_match_pinocchio(name):
    """Every built-in URDF, read independently by pinocchio: FK, and frames' origins / z axes
    equal pinocchio's joint origins and URDF axes mapped into F0."""
    robot = ggik.load_robot(name).double()
    assert robot.dof == BUILTIN_DOF[name] and len(robot.joint_names) == robot.dof
    oracle = PinOracle(builtin_urdf_path(name), robot.joint_names)
    q = _sample(robot, 100)
    _assert_poses_close(robot.fk(q), oracle.fk(q.numpy(), robot.base_link, robot.ee_link))
    _assert_frames_match(robot, oracle, q)


@pytest.mark.parametrize("arm", ["xarm7", "ur5_tool0"])
def test_unseen_arm_frames_match_pinocchio(erd_robots, arm):
    rel, base, ee = UNSEEN[arm]
    robot = ggik.load_robot(erd_robots / rel, base_link=base, ee_link=ee).double()
    _assert_frames_match(robot, PinOracle(erd_robots / rel, robot.joint_names), _sample(robot, 50))


def _assert_frames_match(robot, oracle, q):
    origins, zs = robot.frames(q)
    n = robot.dof
    assert origins.shape == zs.shape == (q.shape[0], n + 1, 3)
    # F0 .. F(n-1) are the joint frames: map pinocchio's base-frame joint origins/axes into F0
    o_base, a_base = oracle.joint_frames(q.numpy(), robot.base_link)
    T_F0_base = robot.canonical_from_base(torch.eye(4, dtype=F64))
    o_F0 = o_base @ T_F0_base[:3, :3].T + T_F0_base[:3, 3]
    a_F0 = a_base @ T_F0_base[:3, :3].T
    torch.testing.assert_close(origins[:, :n], o_F0, atol=TOL, rtol=0)
    torch.testing.assert_close(zs[:, :n], a_F0, atol=TOL, rtol=0)
    # F0 itself: origin at joint 1, z along joint 1's axis, x = base x projected (or base y)
    T_base_F0 = robot.base_from_canonical(torch.eye(4, dtype=F64))
    torch.testing.assert_close(T_base_F0[:3, 3], o_base[0, 0], atol=TOL, rtol=0)
    torch.testing.assert_close(T_base_F0[:3, 2], a_base[0, 0], atol=TOL, rtol=0)
    z = T_base_F0[:3, 2]
    for hint in torch.eye(3, dtype=F64)[:2]:
        x = hint - (hint @ z) * z
        if x.norm() > 1e-9:
            torch.testing.assert_close(T_base_F0[:3, 0], x / x.norm(), atol=TOL, rtol=0)
            break
    # Fn is the ee frame
    T = robot.fk_canonical(q)
    torch.testing.assert_close(origins[:, n], T[:, :3, 3], atol=1e-12, rtol=0)
    torch.testing.assert_close(zs[:, n], T[:, :3, 2], atol=1e-12, rtol=0)
    torch.testing.assert_close(zs.norm(dim=-1), torch.ones_like(zs[..., 0]), atol=1e-12, rtol=0)


def test_frames_first_and_last_and_pose(panda64):
    q = _sample(panda64, 64)
    origins, zs = panda64.frames(q)
    torch.testing.assert_close(origins[:, 0], torch.zeros(64, 3, dtype=F64), atol=0, rtol=0)
    torch.testing.assert_close(zs[:, 0], torch.tensor([0.0, 0, 1], dtype=F64).expand(64, 3))
    T = panda64.fk_canonical(q)
    torch.testing.assert_close(origins[:, -1], T[:, :3, 3], atol=1e-12, rtol=0)
    torch.testing.assert_close(zs[:, -1], T[:, :3, 2], atol=1e-12, rtol=0)
    o2, z2, T2 = panda64.frames_and_pose(q)
    torch.testing.assert_close((o2, z2, T2), (origins, zs, T), atol=0, rtol=0)
    torch.testing.assert_close(panda64.base_from_canonical(T), panda64.fk(q), atol=1e-12, rtol=0)
    torch.testing.assert_close(panda64.canonical_from_base(panda64.fk(q)), T, atol=1e-12, rtol=0)


# -- tensor behaviour --------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["panda", "ur10"])
def test_gradcheck_fk_and_frames(name):
    robot = ggik.load_robot(name).double()
    q = _sample(robot, 3).requires_grad_(True)
    assert torch.autograd.gradcheck(robot.fk, (q,))
    assert torch.autograd.gradcheck(lambda x: robot.frames(x), (q,))


def test_float32_backward_runs():
    robot = ggik.load_robot("panda")
    q = robot.sample(8).requires_grad_(True)
    robot.fk(q)[..., :3, 3].sum().backward()
    assert q.grad.shape == q.shape and torch.isfinite(q.grad).all() and q.grad.abs().sum() > 0


def test_batch_equals_one_by_one(panda64):
    q = _sample(panda64, 50)
    T = panda64.fk(q)
    T_single = torch.stack([panda64.fk(qi) for qi in q])
    torch.testing.assert_close(T, T_single, atol=1e-14, rtol=0)
    o, z = panda64.frames(q)
    o1, z1 = zip(*(panda64.frames(qi) for qi in q), strict=True)
    torch.testing.assert_close((o, z), (torch.stack(o1), torch.stack(z1)), atol=1e-14, rtol=0)


@pytest.mark.parametrize("name", ["panda", "ur10"])
def test_small_and_large_batches_take_two_layouts_with_one_result(name):
    """Below ``_BROADCAST_FROM`` FK copies the joint factors out to matrices, from it on it
    broadcasts them: the same numbers either way, and the packed frames of
    ``pose_and_frames`` are ``frames_and_pose``'s."""
    from ggik.robots.robot import _BROADCAST_FROM

    robot = ggik.load_robot(name).double()
    q = _sample(robot, _BROADCAST_FROM + 3)
    T, frames = robot.pose_and_frames(q)
    T_small, frames_small = robot.pose_and_frames(q[:40])
    torch.testing.assert_close(T[:40], T_small, atol=1e-14, rtol=0)
    torch.testing.assert_close(frames[:40], frames_small, atol=1e-14, rtol=0)
    torch.testing.assert_close(robot.fk(q)[:40], robot.fk(q[:40]), atol=1e-14, rtol=0)
    origins, zs, T2 = robot.frames_and_pose(q)
    torch.testing.assert_close((frames[..., 1, :], frames[..., 0, :], T), (origins, zs, T2),
                               atol=0, rtol=0)  # fmt: skip
    assert frames.shape == (q.shape[0], robot.dof + 1, 2, 3)
    assert origins.is_contiguous() and zs.is_contiguous()


def test_leading_batch_dims(panda64):
    q = _sample(panda64, 6).view(2, 3, 7)
    T = panda64.fk(q)
    assert T.shape == (2, 3, 4, 4)
    torch.testing.assert_close(T, panda64.fk(q.reshape(6, 7)).view(2, 3, 4, 4), atol=0, rtol=0)
    origins, zs = panda64.frames(q)
    assert origins.shape == zs.shape == (2, 3, 8, 3)
    assert panda64.fk(q[0, 0]).shape == (4, 4)
    assert panda64.frames(q[0, 0])[0].shape == (8, 3)
    assert panda64.fk(q[:, :0]).shape == (2, 0, 4, 4)
    # a non-contiguous q
    q_wide = _sample(panda64, 10).repeat(1, 2)[:, ::2]
    torch.testing.assert_close(panda64.fk(q_wide), panda64.fk(q_wide.contiguous()), atol=0, rtol=0)


def test_dtype_moves_everything():
    robot = ggik.load_robot("panda")
    assert robot.lower.dtype == robot.upper.dtype == torch.float32
    q64 = _sample(robot.double(), 100)
    fresh = ggik.load_robot("panda").to(torch.float64)
    assert fresh.lower.dtype == fresh.upper.dtype == F64
    assert fresh.fk(q64).dtype == F64 and fresh.sample(3).dtype == F64
    ref = fresh.fk(q64)
    # a float32 round trip keeps float64-exact kinematics and limits
    trip = ggik.load_robot("panda").float().double()
    torch.testing.assert_close(trip.fk(q64), ref, atol=0, rtol=0)
    torch.testing.assert_close((trip.lower, trip.upper), (fresh.lower, fresh.upper), atol=0, rtol=0)
    assert trip.lower[0].item() == -2.8973 and trip.upper[5].item() == 3.7525
    # float32 FK agrees with float64 to float32 precision
    f32 = trip.float()
    assert f32.lower.dtype == torch.float32
    T32 = f32.fk(q64.float())
    assert T32.dtype == torch.float32
    torch.testing.assert_close(T32.double(), ref, atol=2e-6, rtol=0)
    # FK follows q's dtype whatever the module's dtype; integer q uses the module's dtype
    torch.testing.assert_close(f32.fk(q64), ref, atol=0, rtol=0)
    assert f32.fk(torch.zeros(7, dtype=torch.long)).dtype == torch.float32


def test_pickle_deepcopy_and_device_moves(panda64):
    q = _sample(panda64, 20)
    ref = panda64.fk(q)
    for clone in (pickle.loads(pickle.dumps(panda64)), copy.deepcopy(panda64)):
        assert clone is not panda64 and clone.name == "panda" and clone.dof == 7
        assert clone.lower.dtype == F64
        torch.testing.assert_close(clone.fk(q), ref, atol=0, rtol=0)
        torch.testing.assert_close(clone.frames(q), panda64.frames(q), atol=0, rtol=0)
    moved = copy.deepcopy(panda64).to("cpu")
    torch.testing.assert_close(moved.fk(q), ref, atol=0, rtol=0)


def test_load_state_dict_refreshes_cached_constants():
    robot, kuka = ggik.load_robot("panda").double(), ggik.load_robot("kuka").double()
    q = torch.zeros(3, 7, dtype=F64)
    before = robot.fk(q)  # fills the constant cache
    robot.load_state_dict(kuka.state_dict())
    torch.testing.assert_close(robot.fk(q), kuka.fk(q), atol=0, rtol=0)
    assert (robot.fk(q) - before).abs().max() > 0.01


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu(panda64):
    q = _sample(panda64, 256)
    robot = copy.deepcopy(panda64).to("cuda")
    assert robot.lower.is_cuda and robot.A_R.is_cuda and robot.A_R.dtype == F64
    T = robot.fk(q.cuda())
    assert T.is_cuda
    torch.testing.assert_close(T.cpu(), panda64.fk(q), atol=1e-12, rtol=0)
    T32 = robot.float().fk(q.float().cuda())
    torch.testing.assert_close(T32.cpu().double(), panda64.fk(q), atol=2e-6, rtol=0)
    assert robot.sample(4, torch.Generator("cuda").manual_seed(0)).is_cuda
    torch.testing.assert_close(
        robot.to("cpu").fk(q.float()).double(), panda64.fk(q), atol=2e-6, rtol=0
    )


def test_sample_uniform_within_limits_and_reproducible():
    robot = ggik.load_robot("panda")
    q = robot.sample(20000, torch.Generator().manual_seed(3))
    assert q.shape == (20000, 7) and q.dtype == torch.float32
    assert robot.within_limits(q).all()
    # uniform: every quarter of every joint's range holds ~25 % (binomial sd ~0.3 %)
    u = (q - robot.lower) / (robot.upper - robot.lower)
    counts = torch.stack([((u >= k / 4) & (u < (k + 1) / 4)).float().mean(0) for k in range(4)])
    torch.testing.assert_close(counts, torch.full_like(counts, 0.25), atol=0.015, rtol=0)
    again = robot.sample(20000, torch.Generator().manual_seed(3))
    torch.testing.assert_close(q, again, atol=0, rtol=0)
    assert not torch.equal(q, robot.sample(20000, torch.Generator().manual_seed(4)))
    assert robot.sample(0).shape == (0, 7)
    with pytest.raises(ValueError, match=r"n must be an integer >= 0, got -1"):
        robot.sample(-1)


def test_within_limits_and_check_q():
    robot = ggik.load_robot("ur10")
    assert robot.within_limits(torch.zeros(6)).item()
    q = torch.zeros(2, 6)
    q[1, 2] = 3.2  # elbow beyond pi
    assert robot.within_limits(q).tolist() == [True, False]
    assert robot.check_q([[0.0] * 6]).shape == (1, 6)
    with pytest.raises(ValueError, match="NaN or inf"):
        robot.check_q(torch.full((6,), float("nan")))
    with pytest.raises(ValueError, match=r"\(\.\.\., 6\)"):
        robot.check_q(torch.zeros(7))


def test_repr_and_summary():
    robot = ggik.load_robot("ur10")
    text = repr(robot)
    for part in ("ur10", "dof=6", "base_link", "ee_link", "float32"):
        assert part in text
    summary = robot.summary()
    assert all(name in summary for name in robot.joint_names)
    assert "[-3.1416, +3.1416] rad" in summary  # the elbow
    assert ggik.list_robots() == sorted(BUILTIN_DOF)


# -- small URDFs written here ------------------------------------------------------------------


def _urdf(joints: str, links=("a", "b", "c"), name="t") -> str:
    body = "".join(f'<link name="{link}"/>' for link in links)
    return f'<?xml version="1.0"?><robot name="{name}">{body}{joints}</robot>'


def _joint(name, parent, child, kind="revolute", xyz="0 0 0.1", rpy="0 0 0", axis="0 0 1"):
    limit = '<limit lower="-1" upper="2" effort="1" velocity="1"/>' if kind != "fixed" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>'
    )


def test_small_urdf_one_joint_fixed_folding_and_defaults(tmp_path):
    path = tmp_path / "one.urdf"
    joints = _joint("j1", "a", "b", xyz="0.1 0 0.2", axis="0 2 0") + _joint(
        "tip", "b", "c", kind="fixed", xyz="0.3 0 0"
    )
    path.write_text(_urdf(joints))
    robot = ggik.load_robot(path).double()  # root and the only leaf by default
    assert (robot.name, robot.base_link, robot.ee_link, robot.dof) == ("t", "a", "c", 1)
    torch.testing.assert_close(robot.lower, torch.tensor([-1.0], dtype=F64), atol=0, rtol=0)
    q = torch.linspace(-1, 2, 7, dtype=F64)[:, None]
    T = robot.fk(q)
    # rotation about +y at (0.1, 0, 0.2), then 0.3 along the rotated x
    expected = torch.stack(
        [0.1 + 0.3 * torch.cos(q[:, 0]), torch.zeros(7, dtype=F64), 0.2 - 0.3 * torch.sin(q[:, 0])],
        -1,
    )
    torch.testing.assert_close(T[:, :3, 3], expected, atol=1e-12, rtol=0)
    origins, zs = robot.frames(q)
    assert origins.shape == (7, 2, 3)
    torch.testing.assert_close(origins[:, 1], robot.fk_canonical(q)[:, :3, 3], atol=1e-12, rtol=0)
    assert torch.autograd.gradcheck(robot.fk, (q[:2].clone().requires_grad_(True),))


def test_continuous_joint_gets_pi_limits(tmp_path):
    path = tmp_path / "cont.urdf"
    path.write_text(_urdf(_joint("j1", "a", "b", kind="continuous") + _joint("j2", "b", "c")))
    robot = ggik.load_robot(path).double()
    torch.testing.assert_close(robot.lower, torch.tensor([-math.pi, -1.0], dtype=F64))
    torch.testing.assert_close(robot.upper, torch.tensor([math.pi, 2.0], dtype=F64))


# -- bad input: one clear error each -----------------------------------------------------------


def test_unknown_robot_name_lists_known_ones():
    with pytest.raises(RobotError, match="unknown robot 'pandaa'") as info:
        ggik.load_robot("pandaa")
    assert all(name in str(info.value) for name in BUILTIN_DOF)
    with pytest.raises(TypeError, match="robot name or a URDF path"):
        ggik.load_robot(None)


def test_missing_file(tmp_path):
    with pytest.raises(RobotError, match="not found"):
        ggik.load_robot(tmp_path / "nope.urdf")
    with pytest.raises(RobotError, match="directory"):
        ggik.load_robot(str(tmp_path) + "/")  # a folder is not a robot


def test_malformed_urdf(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">')
    with pytest.raises(RobotError, match="not well-formed XML"):
        ggik.load_robot(broken)
    other = tmp_path / "other.urdf"
    other.write_text("<sdf/>")
    with pytest.raises(RobotError, match="expected <robot>"):
        ggik.load_robot(other)
    bad_link = tmp_path / "bad_link.urdf"
    bad_link.write_text(_urdf(_joint("j1", "a", "zz")))
    with pytest.raises(RobotError, match="unknown child link 'zz'"):
        ggik.load_robot(bad_link)
    bad_value = tmp_path / "bad_value.urdf"
    bad_value.write_text(_urdf(_joint("j1", "a", "b", xyz="0 0 abc")))
    with pytest.raises(RobotError, match="cannot read URDF"):
        ggik.load_robot(bad_value)


def test_prismatic_joint_in_chain(tmp_path):
    path = tmp_path / "slider.urdf"
    path.write_text(_urdf(_joint("j1", "a", "b") + _joint("slide", "b", "c", kind="prismatic")))
    with pytest.raises(RobotError, match="'slide'.*is prismatic.*revolute"):
        ggik.load_robot(path)
    # the same file is fine when the chain stops before the slider
    assert ggik.load_robot(path, ee_link="b").dof == 1


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_other_unsupported_joint_types(tmp_path, kind):
    path = tmp_path / f"{kind}.urdf"
    path.write_text(_urdf(_joint("j1", "a", "b") + _joint("odd", "b", "c", kind=kind)))
    with pytest.raises(RobotError, match=f"'odd'.*is {kind}"):
        ggik.load_robot(path)


def test_mimic_joint_in_chain(tmp_path):
    mimic = _joint("j2", "b", "c").replace("</joint>", '<mimic joint="j1"/></joint>')
    path = tmp_path / "mimic.urdf"
    path.write_text(_urdf(_joint("j1", "a", "b") + mimic))
    with pytest.raises(RobotError, match="'j2' mimics 'j1'"):
        ggik.load_robot(path)


def test_inconsistent_trees(tmp_path):
    two_parents = tmp_path / "two_parents.urdf"
    two_parents.write_text(_urdf(_joint("j1", "a", "c") + _joint("j2", "b", "c")))
    with pytest.raises(RobotError, match="link 'c' has two parent joints"):
        ggik.load_robot(two_parents)
    cycle = tmp_path / "cycle.urdf"
    cycle.write_text(_urdf(_joint("j1", "a", "b") + _joint("j2", "b", "a"), links=("a", "b")))
    with pytest.raises(RobotError, match="no root link"):
        ggik.load_robot(cycle)
    with pytest.raises(RobotError, match="cycle"):
        ggik.load_robot(cycle, base_link="a", ee_link="b")
    forest = tmp_path / "forest.urdf"
    forest.write_text(_urdf(_joint("j1", "a", "b"), links=("a", "b", "lonely")))
    with pytest.raises(RobotError, match=r"several root links \['a', 'lonely'\]"):
        ggik.load_robot(forest)
    assert ggik.load_robot(forest, base_link="a").dof == 1


def test_ee_link_not_in_file(erd_robots):
    with pytest.raises(RobotError, match="ee_link 'hand' is not a link"):
        ggik.load_robot(erd_robots / "ur_description/urdf/ur5_robot.urdf", ee_link="hand")
    with pytest.raises(RobotError, match="base_link 'floor' is not a link"):
        ggik.load_robot("panda", base_link="floor")


def test_ee_link_not_below_base_link(erd_robots):
    path = erd_robots / "ur_description/urdf/ur5_robot.urdf"
    with pytest.raises(RobotError, match="'base_link' is not below base_link 'tool0'"):
        ggik.load_robot(path, base_link="tool0", ee_link="base_link")


def test_ambiguous_ee_lists_candidates(erd_robots):
    with pytest.raises(RobotError, match="ambiguous") as info:
        ggik.load_robot(erd_robots / "panda_description/urdf/panda.urdf")
    for leaf in ("panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"):
        assert leaf in str(info.value)


def test_wrong_q_shape_is_a_clear_error(panda64):
    for fn in (panda64.fk, panda64.fk_canonical, panda64.frames):
        with pytest.raises(ValueError, match=r"shape \(\.\.\., 7\) for 'panda'.*got \(4, 6\)"):
            fn(torch.zeros(4, 6, dtype=F64))
        with pytest.raises(ValueError, match=r"got \(\)"):
            fn(torch.tensor(0.0))
    with pytest.raises(TypeError, match="torch.Tensor"):
        panda64.fk([0.0] * 7)


def test_builtin_chain_table_is_what_the_urdfs_give(tmp_path):
    """load_robot reads the built-in robots from ggik/robots/urdf/chains.json (no URDF reader
    import); the table must be exactly what read_chain reads from the shipped URDFs."""
    import json

    from ggik.robots import _BUILTIN, _builtin_chains, load_robot, read_chain, write_builtin_chains
    from ggik.robots.urdf_chain import chain_from_dict

    table = _builtin_chains()
    assert sorted(table) == sorted(_BUILTIN)
    for name, (base, ee) in _BUILTIN.items():
        want = read_chain(builtin_urdf_path(name), base, ee)
        got = chain_from_dict(table[name])
        assert (got.name, got.base_link, got.ee_link) == (want.name, want.base_link, want.ee_link)
        assert len(got.joints) == len(want.joints)
        for a, b in zip(got.joints, want.joints, strict=True):
            assert (a.name, a.lower, a.upper) == (b.name, b.lower, b.upper)
            assert np.array_equal(a.T_prev_joint, b.T_prev_joint)
            assert np.array_equal(a.axis, b.axis)
        assert np.array_equal(got.T_last_ee, want.T_last_ee)
        # and the robots are the same: FK of either, bit for bit
        q = load_robot(name).sample(16, torch.Generator().manual_seed(0), dtype=torch.float64)
        fk_table = load_robot(name).double().fk(q)
        fk_urdf = ggik.Robot(want, source=name, name=name).double().fk(q)
        assert torch.equal(fk_table, fk_urdf)
    # the shipped file is what write_builtin_chains writes (rerun it after editing a URDF)
    written = write_builtin_chains(tmp_path / "chains.json")
    shipped = builtin_urdf_path("panda").with_name("chains.json")
    assert written.read_text() == shipped.read_text()
    assert json.loads(written.read_text()) == table


def test_builtin_robot_with_other_links_reads_the_urdf():
    from ggik.robots import load_robot

    full = load_robot("panda")
    # a different end link is not in the table: read from the URDF (the same 7 joints)
    short = load_robot("panda", ee_link="panda_link7")
    assert short.dof == full.dof and short.ee_link == "panda_link7"
    same = load_robot("panda", base_link="panda_link0", ee_link="panda_link8")
    assert torch.equal(same.lower, full.lower) and same.ee_link == full.ee_link


def test_a_missing_or_broken_chain_table_falls_back_to_the_urdf(tmp_path, monkeypatch):
    import ggik.robots as robots

    want = robots.load_robot("ur10").lower.clone()
    for content in (None, "{ not json", "[1, 2]"):
        table = tmp_path / "urdf" / "chains.json"
        table.parent.mkdir(exist_ok=True)
        table.unlink(missing_ok=True)
        if content is not None:
            table.write_text(content)
        for name in robots.list_robots():  # the URDFs where the table looks for itself
            (table.parent / f"{name}.urdf").write_bytes(robots.builtin_urdf_path(name).read_bytes())
        monkeypatch.setattr(robots, "builtin_urdf_path",
                            lambda name, d=table.parent: d / f"{name}.urdf")  # fmt: skip
        robots._builtin_chains.cache_clear()
        try:
            assert robots._builtin_chains() == {}
            assert torch.equal(robots.load_robot("ur10").lower, want)  # read from the URDF
        finally:
            monkeypatch.undo()
            robots._builtin_chains.cache_clear()
