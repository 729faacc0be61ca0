"""A finite-horizon optimal-control problem: one trial of a task on a ``ControlStep``.

Maximise the trial return R = Σ_{k=0}^{N−1} γ^k r(k+1), with r(k+1) = −s(k+1)ᵀQ s(k+1)
− u(k)ᵀP u(k) (eqs. 4-12, 6-38), s = wrap(x[task_index]), i.e. minimise the cost J = −R.
γ = 1 gives the undiscounted trial return, γ = spec.discount the discounted one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lrsel.reference.dynamics import ControlStep
from lrsel.rewards import QuadraticReward


def discounted_sum(rewards: np.ndarray, gamma: float) -> float:
    """Σ_k γ^k r(k+1) of a reward sequence r(1..N)."""
    rewards = np.asarray(rewards, dtype=float)
    return float(rewards @ gamma ** np.arange(rewards.shape[0]))


@dataclass
class TrialProblem:
    """Dynamics, start x0 (full physics state), horizon N, reward and discount γ."""

    dynamics: ControlStep
    x0: np.ndarray
    horizon: int
    reward: QuadraticReward
    gamma: float
    u_low: np.ndarray
    u_high: np.ndarray

    @property
    def weights(self) -> np.ndarray:
        """γ^k for k = 0..N−1, the weight of r(k+1)."""
        return self.gamma ** np.arange(self.horizon)

    def task_states(self, X: np.ndarray) -> np.ndarray:
        """Task states s (periodic components not yet wrapped) of physics states X."""
        return X[..., self.dynamics.task_index]

    def rewards(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, int]:
        """r(1..n) of the states X(0..N) and controls U(0..N−1), cut at the first terminal
        next state (which earns the termination reward); returns (rewards, n)."""
        S = self.task_states(X)
        r = np.asarray(self.reward(S[:-1], U, S[1:]), dtype=float)
        terminal = np.atleast_1d(self.reward.is_terminal(S[1:]))
        n = int(np.argmax(terminal)) + 1 if terminal.any() else len(r)
        return r[:n], n

    def trial_return(self, X: np.ndarray, U: np.ndarray, gamma: float | None = None) -> float:
        """R (with ``gamma``, default the problem's γ) of a trajectory, termination included."""
        r, _ = self.rewards(X, U)
        return discounted_sum(r, self.gamma if gamma is None else gamma)

    def batch_returns(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """R of each trajectory of a batch, X (b, N+1, nx), U (b, N, nu)."""
        return np.array([self.trial_return(x, u) for x, u in zip(X, U, strict=True)])

    def cost_derivatives(
        self, X: np.ndarray, U: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Gradients and Hessians of the cost J = −R per node, without termination:
        l_x(j), l_xx(j) of the state term γ^{j−1} sᵀQs at x(j) (j = 0..N; zero at j = 0)
        and l_u(k), l_uu(k) of γ^k uᵀPu (k = 0..N−1)."""
        N, nx = self.horizon, self.dynamics.nx
        idx = self.dynamics.task_index
        w = self.weights
        S = self.reward.wrap(self.task_states(X))
        lx = np.zeros((N + 1, nx))
        lxx = np.zeros((N + 1, nx, nx))
        lx[1:, idx] = 2.0 * w[:, None] * self.reward.Q * S[1:]
        diag = np.zeros((N + 1, nx))
        diag[1:, idx] = 2.0 * w[:, None] * self.reward.Q
        lxx[:, np.arange(nx), np.arange(nx)] = diag
        lu = 2.0 * w[:, None] * self.reward.P * U
        luu = np.zeros((N, U.shape[1], U.shape[1]))
        luu[:, np.arange(U.shape[1]), np.arange(U.shape[1])] = 2.0 * w[:, None] * self.reward.P
        return lx, lxx, lu, luu
