"""Discrete low-pass filters of the three algorithms, eqs. (15), (19), (27).

All are the exact zero-order-hold discretisation of the paper's continuous
filters at the algorithm period T: the discontinuous input u_k computed at
tick k is held over the step that ends at tick k, so

    x_k = A_d x_{k-1} + B_d u_k,   A_d = exp(A T),   B_d = int_0^T exp(A s) ds B,

and the output at tick k already responds to u_k (first order: by
(1 - exp(-alpha T)) u_k). With alpha T = 0.01 << pi (Section 6) this differs
from forward Euler by O((alpha T)^2).
"""

from __future__ import annotations

import math

import numpy as np


def first_order_factor(alpha: float, period: float) -> float:
    """a = exp(-alpha T): f_k = a f_{k-1} + (1 - a) u_k for f' = -alpha f + alpha u."""
    return math.exp(-alpha * period)


def butterworth2_matrices(alpha: float, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(A_d, B_d) of the 2nd-order Butterworth filter (19) with state [f, f'].

    f'' = -sqrt(2) alpha f' - alpha^2 f + alpha^2 u; A_d is 2x2, B_d is (2,).
    """
    A = np.array([[0.0, 1.0], [-(alpha**2), -math.sqrt(2.0) * alpha]])
    B = np.array([0.0, alpha**2])
    # exp([[A, B], [0, 0]] T) holds A_d in its top-left block and B_d beside it.
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = A * period
    augmented[:2, 2] = B * period
    E = _expm(augmented)
    return E[:2, :2].copy(), E[:2, 2].copy()


def _expm(M: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring a Taylor series (small matrices)."""
    norm = np.abs(M).sum(axis=1).max()
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    X = M / 2.0**squarings
    result = np.eye(len(M))
    term = np.eye(len(M))
    for k in range(1, 20):
        term = term @ X / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result
