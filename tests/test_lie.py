"""SO(3) and SE(3) logarithms (ggik._lie) against independent implementations, near 0, in
general position and near π, where the formulas change."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from ggik._lie import se3_log, so3_angle, so3_log, so3_log_generic
from ggik.metrics import rotation_error, se3_error


def _rotvecs(seed: int = 3) -> np.ndarray:
    """Rotation vectors (float64) of random axes with angles near 0, in (0, π) and near π."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(700, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.concatenate(
        [
            10.0 ** rng.uniform(-12, -5, 200),  # the series of theta / (2 sin theta)
            rng.uniform(0, math.pi, 200),
            math.pi - 10.0 ** rng.uniform(-9, -1.5, 200),  # the symmetric part's axis
            np.full(100, math.pi),
        ]
    )
    return axis * angle[:, None]


def test_so3_log_is_scipys_rotation_vector_near_zero_and_pi():
    w = _rotvecs()
    R = Rotation.from_rotvec(w).as_matrix()
    ours = so3_log(torch.from_numpy(R)).numpy()
    oracle = Rotation.from_matrix(R).as_rotvec()
    theta = np.linalg.norm(oracle, axis=-1)
    # at theta = pi, w and -w are the same rotation: compare up to that sign there
    at_pi = theta > math.pi - 1e-12
    flip = at_pi & (np.sum(ours * oracle, axis=-1) < 0)
    ours[flip] *= -1
    np.testing.assert_allclose(ours, oracle, rtol=0, atol=1e-9)
    # near 0 relative to the angle: the series keeps every digit
    small = theta < 1e-5
    rel = np.linalg.norm(ours[small] - oracle[small], axis=-1) / theta[small]
    assert rel.max() < 1e-9
    # and it inverts the exponential
    np.testing.assert_allclose(Rotation.from_rotvec(ours).as_matrix(), R, rtol=0, atol=1e-12)


def test_so3_log_generic_is_so3_log_away_from_pi():
    """The refinement's log without the branch near π: the same vectors up to 1e-6 rad below
    π − 1e-6 (the skew part still has ten digits there), the same norm up to 1e-9 wherever
    its skew part is not zero."""
    w = _rotvecs()
    R = torch.from_numpy(Rotation.from_rotvec(w).as_matrix())
    theta = np.linalg.norm(w, axis=-1)
    ours, exact = so3_log_generic(R).numpy(), so3_log(R).numpy()
    away = theta < math.pi - 1e-6
    np.testing.assert_allclose(ours[away], exact[away], rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours[theta < 3.0], exact[theta < 3.0], rtol=0, atol=1e-12)
    nonzero = np.linalg.norm(ours, axis=-1) > 0
    assert nonzero[away].all()
    np.testing.assert_allclose(np.linalg.norm(ours[nonzero], axis=-1),
                               np.linalg.norm(exact[nonzero], axis=-1), rtol=1e-9)  # fmt: skip


def test_so3_angle_and_rotation_error_are_the_rotation_angle():
    w = _rotvecs(4)
    R = torch.from_numpy(Rotation.from_rotvec(w).as_matrix())
    theta = torch.from_numpy(np.linalg.norm(w, axis=-1))
    torch.testing.assert_close(so3_angle(R), theta, rtol=1e-9, atol=1e-12)
    T_a = torch.eye(4, dtype=torch.float64).repeat(len(w), 1, 1)
    T_a[:, :3, :3] = torch.from_numpy(Rotation.random(len(w), random_state=5).as_matrix())
    T_b = T_a.clone()
    T_b[:, :3, :3] = T_a[:, :3, :3] @ R
    torch.testing.assert_close(rotation_error(T_a, T_b), theta, rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(
        torch.linalg.vector_norm(so3_log(R), dim=-1), theta, rtol=1e-9, atol=1e-12
    )


def _hat(rho: np.ndarray, phi: np.ndarray) -> np.ndarray:
    X = np.zeros((4, 4))
    X[:3, :3] = [[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]]
    X[:3, 3] = rho
    return X


@pytest.mark.parametrize("which", ["near 0", "generic", "near pi"])
def test_se3_log_inverts_the_matrix_exponential(which):
    rng = np.random.default_rng(7)
    w = _rotvecs(8)
    w = {"near 0": w[:200], "generic": w[200:400], "near pi": w[400:600]}[which]
    rho = rng.normal(size=w.shape)
    T = np.stack([expm(_hat(r, p)) for r, p in zip(rho, w, strict=True)])
    T_t = torch.from_numpy(T)
    rho_ours, phi_ours = se3_log(T_t[:, :3, :3], T_t[:, :3, 3])
    back = np.stack(
        [expm(_hat(r, p)) for r, p in zip(rho_ours.numpy(), phi_ours.numpy(), strict=True)]
    )
    np.testing.assert_allclose(back, T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(phi_ours.numpy(), w, rtol=0, atol=1e-8)
    np.testing.assert_allclose(rho_ours.numpy(), rho, rtol=0, atol=1e-6)
    # se3_error is the twist's norm, for poses given in any common frame
    frame = torch.from_numpy(expm(_hat(rng.normal(size=3), rng.normal(size=3))))
    expected = torch.from_numpy(np.sqrt((rho**2).sum(-1) + (w**2).sum(-1)))
    got = se3_error(frame.expand(len(T), 4, 4), frame @ T_t)
    torch.testing.assert_close(got, expected, rtol=1e-6, atol=1e-8)
