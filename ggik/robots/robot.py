"""The robot: a serial revolute chain as an ``nn.Module`` with batched, differentiable FK."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .urdf_chain import Chain

__all__ = ["Robot"]


def _frame_with_z(z: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """A rotation whose third column is ``z`` and whose first is ``x_hint`` projected onto the
    plane perpendicular to ``z`` (the next basis vector where that projection vanishes)."""
    z = z / np.linalg.norm(z)
    for hint in (x_hint, np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])):
        x = hint - (hint @ z) * z
        if np.linalg.norm(x) > 1e-9:
            break
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


# Constants kept as float64 masters: their dtype never changes, so ``fk`` in float64 is exact
# whatever dtype the module was moved to. Casts to the working dtype are cached.
_MASTERS = ("A_R", "A_t", "T_base_F0")


class Robot(nn.Module):
    r"""A serial manipulator with ``dof`` revolute joints.

    The chain is stored in the canonical frame :math:`F_0` (origin at joint 1's origin, z along
    joint 1's axis, x along ``base_link``'s x projected onto the plane perpendicular to z). Each
    joint frame is turned so that its z is the joint axis, so FK is

    .. math:: T_{F_0, ee}(q) = R_z(q_1) A_1 R_z(q_2) A_2 \cdots R_z(q_n) A_n,
              \qquad T_{base, ee} = T_{base, F_0} T_{F_0, ee},

    with constant transforms :math:`A_i` (``A_R``, ``A_t``; ``A_0`` is :math:`T_{base,F_0}`).

    Buffers: ``lower``, ``upper`` (dof,) joint limits in radians (continuous joints get
    :math:`[-\pi, \pi]`); ``A_R`` (dof, 3, 3), ``A_t`` (dof, 3) and ``T_base_F0`` (4, 4) in
    float64 whatever the module's dtype.
    """

    def __init__(self, chain: Chain, source: str | None = None):
        super().__init__()
        self.name = chain.name
        self.base_link = chain.base_link
        self.ee_link = chain.ee_link
        self.source = source
        self.joint_names = [j.name for j in chain.joints]
        self.dof = len(chain.joints)

        # Aligned joint frames: J_i = (URDF joint frame) @ R_i with R_i e_z = axis_i.
        aligned = []
        for i, joint in enumerate(chain.joints):
            if i == 0:
                # x of F0 follows base x, expressed in joint 1's frame.
                hint = joint.T_prev_joint[:3, :3].T @ np.array([1.0, 0.0, 0.0])
            else:
                hint = np.array([1.0, 0.0, 0.0])
            aligned.append(_frame_with_z(joint.axis, hint))

        def homogeneous(R):
            T = np.eye(4)
            T[:3, :3] = R
            return T

        T_base_F0 = chain.joints[0].T_prev_joint @ homogeneous(aligned[0])
        A = []
        for i in range(1, self.dof):
            A.append(
                homogeneous(aligned[i - 1]).T
                @ chain.joints[i].T_prev_joint
                @ homogeneous(aligned[i])
            )
        A.append(homogeneous(aligned[-1]).T @ chain.T_last_ee)
        A = np.stack(A)  # (dof, 4, 4): A_1 .. A_n

        self.register_buffer("A_R", torch.from_numpy(A[:, :3, :3].copy()))
        self.register_buffer("A_t", torch.from_numpy(A[:, :3, 3].copy()))
        self.register_buffer("T_base_F0", torch.from_numpy(T_base_F0.copy()))
        lower = np.array([j.lower for j in chain.joints])
        upper = np.array([j.upper for j in chain.joints])
        self.register_buffer("lower", torch.tensor(lower, dtype=torch.get_default_dtype()))
        self.register_buffer("upper", torch.tensor(upper, dtype=torch.get_default_dtype()))
        self._casts: dict = {}

    # -- module plumbing ----------------------------------------------------------------------

    def _apply(self, fn, recurse=True):
        masters = {name: self._buffers[name] for name in _MASTERS}
        super()._apply(fn, recurse)
        for name, old in masters.items():
            moved = self._buffers[name]
            # keep float64 (only the device follows), rebuilt from the untouched master values
            self._buffers[name] = old.to(device=moved.device, dtype=torch.float64)
        self._casts = {}
        return self

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_casts"] = {}
        return state

    def _const(self, dtype: torch.dtype, device: torch.device):
        key = (dtype, device)
        cached = self._casts.get(key)
        if cached is None:
            cached = tuple(self._buffers[n].to(device=device, dtype=dtype) for n in _MASTERS)
            self._casts[key] = cached
        return cached

    def extra_repr(self) -> str:
        return f"name={self.name!r}, dof={self.dof}, base_link={self.base_link!r}, ee_link={self.ee_link!r}"

    # -- kinematics ---------------------------------------------------------------------------

    def check_q(self, q: torch.Tensor) -> torch.Tensor:
        """Validate a configuration tensor at an API boundary (not on the FK hot path)."""
        if not isinstance(q, torch.Tensor):
            q = torch.as_tensor(q, dtype=self.lower.dtype)
        if q.ndim == 0 or q.shape[-1] != self.dof:
            raise ValueError(
                f"q must have shape (..., {self.dof}) for {self.name!r}, got {tuple(q.shape)}"
            )
        if not q.is_floating_point():
            q = q.to(self.lower.dtype)
        return q

    def _chain(self, q: torch.Tensor, keep_frames: bool):
        """Rotations and translations along the chain in F0. Returns (R, t) of the ee frame and,
        with ``keep_frames``, the origins (..., dof+1, 3) and z axes (..., dof+1, 3) of the
        joint frames F0..F(n-1) and of the ee frame."""
        A_R, A_t, _ = self._const(q.dtype, q.device)
        c, s = torch.cos(q), torch.sin(q)
        zero = torch.zeros_like(c[..., 0])
        one = torch.ones_like(zero)
        # R_z(q1): the first joint frame is F0 itself.
        R = torch.stack(
            [
                torch.stack([c[..., 0], -s[..., 0], zero], -1),
                torch.stack([s[..., 0], c[..., 0], zero], -1),
                torch.stack([zero, zero, one], -1),
            ],
            -2,
        )
        t = torch.zeros(q.shape[:-1] + (3,), dtype=q.dtype, device=q.device)
        origins, zs = [t], [R[..., :, 2]]
        for i in range(self.dof):
            t = t + (R @ A_t[i].unsqueeze(-1)).squeeze(-1)
            R = R @ A_R[i]
            if i + 1 < self.dof:
                ci, si = c[..., i + 1, None], s[..., i + 1, None]
                x, y = R[..., :, 0], R[..., :, 1]
                R = torch.stack([ci * x + si * y, ci * y - si * x, R[..., :, 2]], -1)
            if keep_frames:
                origins.append(t)
                zs.append(R[..., :, 2])
        if keep_frames:
            return R, t, torch.stack(origins, -2), torch.stack(zs, -2)
        return R, t

    def fk(self, q: torch.Tensor) -> torch.Tensor:
        """End-effector pose in ``base_link``.

        Args:
            q: (..., dof) joint angles in radians, float32 or float64, any device.
        Returns:
            T_base_ee: (..., 4, 4) homogeneous transforms, same dtype and device as ``q``.
        """
        return self.base_from_canonical(self.fk_canonical(q))

    def fk_canonical(self, q: torch.Tensor) -> torch.Tensor:
        """(..., dof) -> (..., 4, 4) pose of ``ee_link`` in the canonical frame F0."""
        R, t = self._chain(q, keep_frames=False)
        return _homogeneous(R, t)

    def frames(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Origins and z axes of the frames F0..Fn in F0 (F(i-1) is joint i's frame, Fn the ee).

        Args:
            q: (..., dof)
        Returns:
            origins (..., dof+1, 3) and unit z axes (..., dof+1, 3).
        """
        _, _, origins, zs = self._chain(q, keep_frames=True)
        return origins, zs

    def base_from_canonical(self, T_F0_x: torch.Tensor) -> torch.Tensor:
        """Map poses (..., 4, 4) from F0 to ``base_link``."""
        _, _, T = self._const(T_F0_x.dtype, T_F0_x.device)
        return T @ T_F0_x

    def canonical_from_base(self, T_base_x: torch.Tensor) -> torch.Tensor:
        """Map poses (..., 4, 4) from ``base_link`` to F0."""
        _, _, T = self._const(T_base_x.dtype, T_base_x.device)
        R, t = T[:3, :3], T[:3, 3]
        T_inv = torch.eye(4, dtype=T.dtype, device=T.device)
        T_inv[:3, :3] = R.T
        T_inv[:3, 3] = -(R.T @ t)
        return T_inv @ T_base_x

    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """(n, dof) configurations drawn uniformly within the joint limits."""
        device = self.lower.device
        u = torch.rand(n, self.dof, generator=generator, dtype=self.lower.dtype, device=device)
        return self.lower + u * (self.upper - self.lower)

    def within_limits(self, q: torch.Tensor, tol: float = 1e-9) -> torch.Tensor:
        """(..., dof) -> (...) bool: every joint inside its limits (with a small tolerance)."""
        lower, upper = self.lower.to(q), self.upper.to(q)
        return ((q >= lower - tol) & (q <= upper + tol)).all(-1)


def _homogeneous(R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    bottom = torch.zeros(R.shape[:-2] + (1, 4), dtype=R.dtype, device=R.device)
    bottom[..., 0, 3] = 1
    return torch.cat([torch.cat([R, t.unsqueeze(-1)], -1), bottom], -2)
