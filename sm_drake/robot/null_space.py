"""The redundancy resolution's linear algebra of eq. (5): J+, the null-space projector N, a basis.

:func:`right_pseudo_inverse`; :func:`damped_pseudo_inverse_and_projector`
(J+ damped near singular configurations, what the RRS uses);
:func:`null_space_projector` (unique, so nothing downstream depends on an
SVD's arbitrary basis); :func:`null_space_basis` (aligned with the previous
tick's basis when given).
"""

from __future__ import annotations

import numpy as np


def right_pseudo_inverse(J: np.ndarray) -> np.ndarray:
    """J^+ = J^T (J J^T)^-1 for a full-row-rank J (m x n, m <= n), eq. (5)."""
    return np.linalg.solve(J @ J.T, J).T


def damped_pseudo_inverse_and_projector(
    J: np.ndarray, threshold: float, max_damping: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """(J+, N, sigma_min): J+ damped near singular configurations, N the null-space projector.

    Away from singularities (smallest singular value sigma_min >= threshold)
    J+ is the exact right pseudo-inverse of eq. (5). Below it, damped least
    squares with a damping that grows smoothly from 0 as sigma_min falls
    (Nakamura & Hanafusa 1986; Maciejewski & Klein 1988):

        J+ = V diag(s_i / (s_i^2 + l^2)) U^T,   l^2 = (1 - (sigma_min / threshold)^2) max_damping^2,

    so |J+| <= 1 / (2 max_damping) instead of growing as 1 / sigma_min, and
    the joint speeds stay bounded while the tracking degrades in the one
    direction the robot cannot move. N = I - V_1 V_1^T projects onto the
    orthogonal complement of J's row space (the null space, for full rank),
    whatever the damping; it does not depend on the SVD's choice of basis.
    A J that is not finite (a NaN upstream) gives J+ and N of NaN: the fault goes on downstream, where
    the run finds it and names its origin, instead of stopping in the SVD.
    """
    m, n = J.shape
    if not np.isfinite(J).all():
        return np.full((n, m), np.nan), np.full((n, n), np.nan), float("nan")
    U, s, Vt = np.linalg.svd(J, full_matrices=True)
    sigma_min = float(s[-1])
    damping2 = 0.0 if sigma_min >= threshold else (1.0 - (sigma_min / threshold) ** 2) * max_damping**2
    V1 = Vt[:m].T
    denominator = s * s + damping2
    inverse = np.divide(s, denominator, out=np.zeros_like(s), where=denominator > 0)
    J_pinv = V1 @ (inverse[:, None] * U.T)
    N = np.eye(J.shape[1]) - V1 @ V1.T
    return J_pinv, N, sigma_min


def null_space_projector(J: np.ndarray, J_pinv: np.ndarray | None = None) -> np.ndarray:
    """N = I - J^+ J, the orthogonal projector onto the null space of J.

    N equals B B^T for every orthonormal null-space basis B, so a result
    written with N is independent of the basis an SVD happens to return.
    """
    if J_pinv is None:
        J_pinv = right_pseudo_inverse(J)
    return np.eye(J.shape[1]) - J_pinv @ J


def null_space_basis(J: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """An orthonormal basis B (n x (n - m)) of the null space of J.

    An SVD's basis of a null space of dimension two or more is not unique: it
    may flip sign or rotate between two nearby configurations. Given the
    previous tick's basis, the returned basis is the one closest to it (the
    orthogonal Procrustes solution B = B_svd R, R = polar(B_svd^T previous)),
    so coordinates in B change smoothly with q.
    """
    m = J.shape[0]
    _, _, Vt = np.linalg.svd(J)
    B = Vt[m:].T
    if previous is not None:
        U, _, Wt = np.linalg.svd(B.T @ previous)
        B = B @ (U @ Wt)
    return B
