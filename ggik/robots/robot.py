"""The robot: a serial revolute chain as an ``nn.Module`` with batched, differentiable FK."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from .._checks import check_int
from .urdf_chain import Chain

__all__ = ["Robot", "sample_uniform"]


def sample_uniform(
    lower: torch.Tensor,
    upper: torch.Tensor,
    n: int,
    generator: torch.Generator | None = None,
    dtype: torch.dtype | None = None,
) -> torch.Tensor:
    """(n, dof) configurations uniform in the box [``lower``, ``upper``] (each (dof,)).

    Draws u ~ U[0, 1) of shape (n, dof) from ``generator`` on the generator's device (without
    one: torch's default generator of the limits' device), in ``dtype`` (default: the limits'),
    and returns ``lower + u * (upper - lower)`` computed there, in ``dtype``. Every uniform
    configuration in ggik comes from here (:meth:`Robot.sample`, the training stream, the
    problem sets, the chance level of validation, random restarts, constant-edge detection),
    so equal seeds give equal numbers whichever of them asks; draws of several shapes are
    the same numbers as one (n, dof) draw reshaped.
    """
    dtype = dtype if dtype is not None else lower.dtype
    device = generator.device if generator is not None else lower.device
    u = torch.rand(n, lower.shape[-1], generator=generator, dtype=dtype, device=device)
    lower = lower.to(device=device, dtype=dtype)
    upper = upper.to(device=device, dtype=dtype)
    return lower + u * (upper - lower)


def _frame_with_z(z: np.ndarray, x_hints: tuple[np.ndarray, ...]) -> np.ndarray:
    """A rotation whose third column is ``z`` and whose first is the first usable hint projected
    onto the plane perpendicular to ``z``."""
    z = z / np.linalg.norm(z)
    for hint in x_hints:
        x = hint - (hint @ z) * z
        if np.linalg.norm(x) > 1e-9:
            break
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _homogeneous(R: np.ndarray, t: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


# Constants kept as float64 masters: their dtype never changes, so FK in float64 is exact whatever
# dtypes the module went through. Everything FK uses is derived from them (in float64) and cached
# per (dtype, device).
_MASTERS = ("A_R", "A_t", "T_base_F0", "limits64")
# From this batch size on, FK broadcasts the joint factors over xyz instead of copying them out
# to (6, 3B) matrices; below it the copy is small and saves two view calls a joint, where the
# count of calls, not arithmetic, is the cost (measured: benchmarks/README.md, "solve.py").
_BROADCAST_FROM = 512


class _Consts(NamedTuple):
    """Derived FK constants in one dtype/device (see ``Robot._chain`` for the layout)."""

    x0_base: torch.Tensor  # (6, 3, 1): the six-row layout of T_base_F0's columns
    x0_canonical: torch.Tensor  # (6, 3, 1): the same for the identity (FK in F0)
    K: tuple[torch.Tensor, ...]  # dof - 1 x (6, 6): R_z fold and column map of A_1..A_(n-1)
    K_last_zt: torch.Tensor  # (2, 6): z and origin columns of the last R_z and A_n
    K_out: torch.Tensor  # (18, 16): the last R_z fold and A_n, reordered to row-major (4, 4)
    out_bias: torch.Tensor  # (16,): the homogeneous bottom row
    frame0: torch.Tensor  # (2, 3, 1): z axis and origin of F0 in F0
    ones: torch.Tensor  # (1, 1): expanded to the pass-through rows of the joint factors
    T_base_F0: torch.Tensor  # (4, 4)
    T_F0_base: torch.Tensor  # (4, 4)


class Robot(nn.Module):
    r"""A serial manipulator with ``dof`` revolute joints.

    The chain is stored in the canonical frame :math:`F_0` (origin at joint 1's origin, z along
    joint 1's axis, x along ``base_link``'s x projected onto the plane perpendicular to z, or
    ``base_link``'s y where that vanishes). Each joint frame is turned so that its z is the joint
    axis (with the URDF sign), so FK is

    .. math:: T_{F_0, ee}(q) = R_z(q_1) A_1 R_z(q_2) A_2 \cdots R_z(q_n) A_n,
              \qquad T_{base, ee} = T_{base, F_0} T_{F_0, ee},

    with constant rigid transforms :math:`A_i` (``A_R``, ``A_t``).

    Buffers: ``lower``, ``upper`` (dof,) joint limits in radians in the module's dtype
    (continuous joints get :math:`[-\pi, \pi]`); ``A_R`` (dof, 3, 3), ``A_t`` (dof, 3),
    ``T_base_F0`` (4, 4) and ``limits64`` (2, dof) stay float64 whatever the module's dtype, so
    ``.double()`` gives float64-exact kinematics and limits even after ``.float()``.
    Treat all buffers as read-only.

    Args:
        chain: the chain read by :func:`ggik.robots.read_chain`.
        source: where it came from (a built-in name or a file path), for messages.
        name: the robot's name (default: the URDF's robot name).
    """

    def __init__(self, chain: Chain, source: str | None = None, name: str | None = None):
        super().__init__()
        self.name = name if name is not None else chain.name
        self.base_link = chain.base_link
        self.ee_link = chain.ee_link
        self.source = source
        self.joint_names = [j.name for j in chain.joints]
        self.dof = len(chain.joints)

        # Aligned joint frames J_i = (URDF joint frame) @ Al_i with Al_i e_z = axis_i. Joint 1's
        # x follows base x (then base y), expressed in joint 1's frame; the other joints' x is
        # arbitrary (only origins and z axes are geometric), so take the joint frame's own x.
        e = np.eye(3)
        aligned = []
        for i, joint in enumerate(chain.joints):
            if i == 0:
                R_base_j1 = joint.T_prev_joint[:3, :3]
                hints = (R_base_j1.T @ e[0], R_base_j1.T @ e[1], R_base_j1.T @ e[2])
            else:
                hints = (e[0], e[1], e[2])
            aligned.append(_homogeneous(_frame_with_z(joint.axis, hints)))

        T_base_F0 = chain.joints[0].T_prev_joint @ aligned[0]
        A = [
            aligned[i - 1].T @ chain.joints[i].T_prev_joint @ aligned[i] for i in range(1, self.dof)
        ]
        A.append(aligned[-1].T @ chain.T_last_ee)
        A = np.stack(A)  # (dof, 4, 4): A_1 .. A_n

        self.register_buffer("A_R", torch.from_numpy(A[:, :3, :3].copy()))
        self.register_buffer("A_t", torch.from_numpy(A[:, :3, 3].copy()))
        self.register_buffer("T_base_F0", torch.from_numpy(T_base_F0.copy()))
        limits = np.array([[j.lower for j in chain.joints], [j.upper for j in chain.joints]])
        self.register_buffer("limits64", torch.from_numpy(limits))
        dtype = torch.get_default_dtype()
        self.register_buffer("lower", self.limits64[0].to(dtype))
        self.register_buffer("upper", self.limits64[1].to(dtype))
        self._casts: dict = {}

    # -- module plumbing ----------------------------------------------------------------------

    def _apply(self, fn, recurse=True):
        masters = {name: self._buffers[name] for name in _MASTERS}
        dtypes = {name: self._buffers[name].dtype for name in ("lower", "upper")}
        super()._apply(fn, recurse)
        for name, old in masters.items():
            moved = self._buffers[name]
            if moved.dtype != torch.float64:  # a dtype cast: keep the untouched float64 values
                self._buffers[name] = old.to(device=moved.device, dtype=torch.float64)
        for row, name in enumerate(("lower", "upper")):
            moved = self._buffers[name]
            if moved.dtype != dtypes[name]:  # re-derive from the master: exact after a round trip
                self._buffers[name] = self.limits64[row].to(device=moved.device, dtype=moved.dtype)
        self._casts = {}
        return self

    def _load_from_state_dict(
        self, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys, errors
    ):
        self._casts = {}  # new buffer values: drop the derived constants
        super()._load_from_state_dict(
            state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys, errors
        )

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_casts"] = {}
        return state

    def _const(self, dtype: torch.dtype, device: torch.device) -> _Consts:
        key = (dtype, device)
        consts = self._casts.get(key)
        if consts is None:
            consts = self._derive(dtype, device)
            self._casts[key] = consts
        return consts

    @torch.no_grad()
    def _derive(self, dtype: torch.dtype, device: torch.device) -> _Consts:
        """Build the FK constants in float64 from the masters, then cast once."""
        f64 = dict(dtype=torch.float64, device=self.A_R.device)
        n = self.dof
        A = torch.eye(4, **f64).repeat(n, 1, 1)
        A[:, :3, :3] = self.A_R
        A[:, :3, 3] = self.A_t
        # Row k of K_i is the column of A_i that becomes row k of U = K_i @ Y (see _chain).
        K = torch.stack(
            [A[:, :, 0], A[:, :, 1], A[:, :, 1], -A[:, :, 0], A[:, :, 2], A[:, :, 3]], 1
        )  # (n, 6, 4)
        # G folds the joint factors into the four columns: Y = G @ (U * [c, c, s, s, 1, 1]).
        G = torch.zeros(4, 6, **f64)
        G[0, 0] = G[0, 2] = G[1, 1] = G[1, 3] = G[2, 4] = G[3, 5] = 1.0
        KG = K @ G  # (n, 6, 6)

        def six_rows(T):  # the columns [x, y, y, -x, z, t] of T[:3], as (6, 3, 1)
            T3 = T[:3]
            return torch.stack([T3[:, 0], T3[:, 1], T3[:, 1], -T3[:, 0], T3[:, 2], T3[:, 3]])

        # K_out[(k, r), (r', j')] = sum_j G[j, k] A_n[j, j'] (r == r'): the last joint's factor
        # fold, its transform and the transpose from the (column, row, batch) layout to
        # row-major (batch, 4, 4) in one GEMM.
        K_out = torch.einsum("jk,jl,rs->krsl", G, A[-1], torch.eye(3, **f64)).reshape(18, 12)
        K_out = torch.cat([K_out, torch.zeros(18, 4, **f64)], 1)
        out_bias = torch.zeros(16, **f64)
        out_bias[15] = 1.0
        frame0 = torch.tensor([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]], **f64)
        T_F0_base = torch.linalg.inv(self.T_base_F0)
        T_F0_base[3] = torch.tensor([0.0, 0.0, 0.0, 1.0], **f64)

        def cast(x):
            return x.to(device=device, dtype=dtype).contiguous()

        return _Consts(
            x0_base=cast(six_rows(self.T_base_F0)).unsqueeze(-1),
            x0_canonical=cast(six_rows(torch.eye(4, **f64))).unsqueeze(-1),
            K=tuple(cast(k) for k in KG[:-1]),
            K_last_zt=cast(KG[-1][4:6]),
            K_out=cast(K_out),
            out_bias=cast(out_bias),
            frame0=cast(frame0).view(2, 3, 1),
            ones=torch.ones(1, 1, dtype=dtype, device=device),
            T_base_F0=cast(self.T_base_F0),
            T_F0_base=cast(T_F0_base),
        )

    def extra_repr(self) -> str:
        src = "" if self.source in (None, self.name) else f", source={self.source!r}"
        return (
            f"name={self.name!r}, dof={self.dof}, base_link={self.base_link!r}, "
            f"ee_link={self.ee_link!r}, dtype={self.lower.dtype}, device={self.lower.device}{src}"
        )

    def summary(self) -> str:
        """A readable table of the joints: name and limits in radians and degrees."""
        width = max(len(name) for name in self.joint_names)
        lines = [f"{self.name}: {self.dof} revolute joints, {self.base_link} -> {self.ee_link}"]
        for i, (name, (lo, hi)) in enumerate(
            zip(self.joint_names, self.limits64.T.tolist(), strict=True)
        ):
            lines.append(
                f"  {i + 1}  {name:<{width}}  [{lo:+.4f}, {hi:+.4f}] rad"
                f"  [{math.degrees(lo):+8.2f}, {math.degrees(hi):+8.2f}] deg"
            )
        return "\n".join(lines)

    # -- kinematics ---------------------------------------------------------------------------

    def check_q(self, q) -> torch.Tensor:
        """Validate a configuration at an API boundary: (..., dof) floating tensor of finite
        values (a device sync; not for hot paths). Lists and arrays are converted to the
        robot's dtype and device."""
        if not isinstance(q, torch.Tensor):
            q = torch.as_tensor(q, dtype=self.lower.dtype, device=self.lower.device)
        q = self._checked(q)
        if not bool(torch.isfinite(q).all()):
            raise ValueError(f"q for {self.name!r} contains NaN or inf")
        return q

    def _checked(self, q: torch.Tensor) -> torch.Tensor:
        # Python-level checks only (shape ints, dtype): no device sync on the hot path.
        if not isinstance(q, torch.Tensor):
            raise TypeError(f"q must be a torch.Tensor of shape (..., {self.dof}), got {type(q)}")
        if q.ndim == 0 or q.shape[-1] != self.dof:
            raise ValueError(
                f"q must have shape (..., {self.dof}) for {self.name!r} ({self.dof} joints), "
                f"got {tuple(q.shape)}"
            )
        if not q.is_floating_point():
            q = q.to(self.lower.dtype)
        return q

    def _chain(self, q: torch.Tensor, canonical: bool, keep_frames: bool):
        """Batched FK core.

        Poses are carried in a (row, xyz, batch) layout U (6, 3, B) whose rows are the columns
        [x, y, y, -x, z, t] of the pose so far, so that R_z(q) is one elementwise product with
        the factors [c, c, s, s, 1, 1] (x' = c x + s y, y' = c y - s x; z and t pass through),
        and the next joint's transform A_i, with the fold of those rows back into four
        columns, is one GEMM with a constant (6, 6) matrix: U' = K_i @ (U * f_i). All joints'
        factors are built in one pass before the loop, so a joint costs two kernels whatever
        the batch: the fixed per-kernel cost dominates small batches (one goal's samples). The
        base transform (``canonical=False``) is the starting U; the last A_n is folded into
        the GEMM that also writes the (B, 4, 4) output.

        Returns T (..., 4, 4) and, with ``keep_frames``, the frames (..., dof+1, 2, 3): z axis
        and origin of F0..Fn (meaningful with ``canonical`` only).
        """
        q = self._checked(q)
        C = self._const(q.dtype, q.device)
        n = self.dof
        lead = q.shape[:-1]
        qt = q.reshape(-1, n).t()  # (n, B)
        B = qt.shape[1]
        c, s = torch.cos(qt), torch.sin(qt)
        one = C.ones.expand(n, B)
        factors = torch.stack((c, c, s, s, one, one), 1).unsqueeze(2)  # (n, 6, 1, B)
        W = ((C.x0_canonical if canonical else C.x0_base) * factors[0]).view(6, 3 * B)
        small = B < _BROADCAST_FROM
        if small:  # the factors as (6, 3B) matrices: no view ops in the loop
            rest = factors[1:].expand(n - 1, 6, 3, B).reshape(n - 1, 6, 3 * B).unbind(0)
        else:  # broadcast over xyz: no (n, 6, 3, B) copy of the factors
            rest = factors[1:].unbind(0)
        kept = [C.frame0.expand(2, 3, B).reshape(2, 3 * B)] if keep_frames else None
        for i in range(n - 1):
            U = torch.mm(C.K[i], W)
            if keep_frames:
                kept.append(U[4:6])
            W = U * rest[i] if small else (U.view(6, 3, B) * rest[i]).view(6, -1)
        W = W.view(18, B)
        T = torch.addmm(C.out_bias, W.t(), C.K_out).view(lead + (4, 4))
        if not keep_frames:
            return T
        kept.append(torch.mm(C.K_last_zt, W.view(6, 3 * B)))
        # (n+1, 2, 3, B) -> (B, n+1, 2, 3) as a 2-D transpose (torch's fast path for that copy)
        frames = torch.stack(kept).view(6 * (n + 1), B).t().contiguous()
        return T, frames.view(lead + (n + 1, 2, 3))

    def fk(self, q: torch.Tensor) -> torch.Tensor:
        """End-effector pose in ``base_link``.

        Args:
            q: (..., dof) joint angles in radians, float32 or float64, any device.
        Returns:
            T_base_ee: (..., 4, 4) homogeneous transforms, same dtype and device as ``q``
            (differentiable in ``q``).
        Raises:
            ValueError: ``q``'s last dimension is not ``dof`` (a shape check, no device sync).
        """
        return self._chain(q, canonical=False, keep_frames=False)

    def fk_canonical(self, q: torch.Tensor) -> torch.Tensor:
        """(..., dof) -> (..., 4, 4) pose ``T_F0_ee`` of ``ee_link`` in the canonical frame F0."""
        return self._chain(q, canonical=True, keep_frames=False)

    def frames(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Origins and z axes of the frames F0..Fn in F0 (F(i-1) is joint i's frame with z along
        its URDF axis, Fn the ee frame ``ee_link``).

        Args:
            q: (..., dof)
        Returns:
            origins (..., dof+1, 3) and unit z axes (..., dof+1, 3); origins[..., 0, :] = 0 and
            zs[..., 0, :] = e_z; the last entries equal ``fk_canonical(q)``'s translation and z.
        """
        origins, zs, _ = self.frames_and_pose(q)
        return origins, zs

    def frames_and_pose(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``frames(q)`` and ``fk_canonical(q)`` from one pass along the chain.

        Returns:
            origins (..., dof+1, 3), z axes (..., dof+1, 3) and T_F0_ee (..., 4, 4), all in F0.
        """
        T, frames = self._chain(q, canonical=True, keep_frames=True)
        return frames[..., 1, :].contiguous(), frames[..., 0, :].contiguous(), T

    def pose_and_frames(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``fk_canonical(q)`` and the frames in one tensor, from one pass along the chain.

        Returns:
            T_F0_ee (..., 4, 4) and frames (..., dof+1, 2, 3): ``frames[..., 0, :]`` are the z
            axes and ``frames[..., 1, :]`` the origins of :meth:`frames`, all in F0.
        """
        return self._chain(q, canonical=True, keep_frames=True)

    def base_from_canonical(self, T_F0_x: torch.Tensor) -> torch.Tensor:
        """Map poses (..., 4, 4) from F0 to ``base_link``: ``T_base_F0 @ T_F0_x``."""
        return self._const(T_F0_x.dtype, T_F0_x.device).T_base_F0 @ T_F0_x

    def canonical_from_base(self, T_base_x: torch.Tensor) -> torch.Tensor:
        """Map poses (..., 4, 4) from ``base_link`` to F0: ``inv(T_base_F0) @ T_base_x``."""
        return self._const(T_base_x.dtype, T_base_x.device).T_F0_base @ T_base_x

    def sample(
        self,
        n: int,
        generator: torch.Generator | None = None,
        *,
        dtype: torch.dtype | None = None,
    ) -> torch.Tensor:
        """(n, dof) configurations drawn uniformly within the joint limits.

        Uses ``generator`` (drawing on its own device) when given, so equal seeds give equal
        samples (see :func:`sample_uniform`); the result is on the robot's device, in
        ``dtype`` (default: the robot's), from the limits ``lower``/``upper`` in that dtype.
        """
        check_int("n", n, 0)
        q = sample_uniform(self.lower, self.upper, n, generator, dtype)
        return q.to(self.lower.device)

    def within_limits(self, q: torch.Tensor, tol: float = 1e-9) -> torch.Tensor:
        """(..., dof) -> (...) bool: every joint inside its limits (with a small tolerance)."""
        lower, upper = self.lower.to(q), self.upper.to(q)
        return ((q >= lower - tol) & (q <= upper + tol)).all(-1)
