"""Discounted infinite-horizon LQR with the task's next-state cost, by ``solve_discrete_are``.

Minimises J = Σ_{k≥0} γ^k [x(k+1)ᵀQ x(k+1) + u(k)ᵀP u(k)] for x(k+1) = A x(k) + B u(k).
Substituting x(k+1) gives a stage cost in (x(k), u(k)) with weights AᵀQA, P + BᵀQB and the
cross term AᵀQB; the discount is folded into the system as (√γ A, √γ B).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are


def discounted_lqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, P: np.ndarray, gamma: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """(S, K): the optimal cost J*(x0) = x0ᵀ S x0 and the gain of u = K x."""
    Qs, Rs, Ns = A.T @ Q @ A, P + B.T @ Q @ B, A.T @ Q @ B
    g = np.sqrt(gamma)
    S = solve_discrete_are(g * A, g * B, Qs, Rs, s=Ns)
    K = -np.linalg.solve(Rs + gamma * B.T @ S @ B, gamma * B.T @ S @ A + Ns.T)
    return S, K
