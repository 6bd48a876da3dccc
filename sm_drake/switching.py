"""The switching law the PCA and the RRS share (Sections 4 and 5, the appendix's lines 5-6).

:func:`SwitchingDirection` is the normalised law (u, u+) = (-A k / |k|, A / |k|);
:func:`SlidingBound` the lower bound (22)/(30) on u+ for the sliding mode to
exist, with :func:`min_eigenvalue` for its denominator; :func:`FollowBound`
Section 6's guideline, an amplitude that follows a multiple of that bound.
"""

from __future__ import annotations

import math

import numpy as np

SWITCH_THRESHOLD = 1e-6  # |k| (PCA) or |B^T k| (RRS) below which u = 0, appendix pseudo-code lines 5-6


def SwitchingDirection(k: np.ndarray, amplitude: float, zero: np.ndarray) -> tuple[np.ndarray, float]:
    """The normalised switching law of the PCA and RRS: (u, u+) = (-A k / |k|, A / |k|).

    ``zero`` (a zero vector like ``k``) and 0 when |k| is below :data:`SWITCH_THRESHOLD`.
    """
    k_norm = math.sqrt(k @ k)
    if k_norm <= SWITCH_THRESHOLD:
        return zero, 0.0
    return (-amplitude / k_norm) * k, amplitude / k_norm


def FollowBound(u: np.ndarray, u_plus: float, bound: float, factor: float) -> tuple[np.ndarray, float]:
    """Section 6's guideline for the amplitude: u+ = factor x its lower bound, at most the fixed one.

    Scales the switching law's (u, u+) from :func:`SwitchingDirection` so that
    u+ = ``factor`` * ``bound``, never above the u+ of the fixed amplitude (an
    infinite bound keeps it). ``factor`` 0 returns them unchanged: the paper's
    fixed amplitude.
    """
    if factor <= 0.0 or u_plus <= 0.0:
        return u, u_plus
    target = min(factor * bound, u_plus)
    return (target / u_plus) * u, target


def SlidingBound(D: np.ndarray, eig_min: float) -> float:
    """The lower bound (22)/(30) on u+: sum(max(D, 0)) / eig_min.

    Infinite when the (projected) gradients are dependent, eig_min <= 1e-12:
    transversality fails and no finite amplitude is enough.
    """
    if eig_min <= 1e-12:
        return math.inf
    return float(np.maximum(D, 0.0).sum() / eig_min)


def min_eigenvalue(M: np.ndarray) -> float:
    """The smallest eigenvalue of a small symmetric matrix (closed forms up to 2 x 2)."""
    n = len(M)
    if n == 1:
        return float(M[0, 0])
    if n == 2:
        a, b, d = float(M[0, 0]), float(M[0, 1]), float(M[1, 1])
        return 0.5 * (a + d) - math.sqrt(0.25 * (a - d) ** 2 + b * b)
    return float(np.linalg.eigvalsh(M)[0])
