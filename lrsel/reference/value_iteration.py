"""Time-indexed value iteration for the pendulum on a (θ, ω) grid with bilinear interpolation.

V_N = 0,  V_j(s) = max_a [ r(s, a, f(s, a)) + γ V_{j+1}(f(s, a)) ],  j = N−1 … 0,
the finite-horizon Bellman recursion of the trial return (γ = 1 undiscounted, γ < 1
discounted), over a finite action set. f is one MuJoCo control step from every grid node with
every action (one batched ``mujoco.rollout``); V_{j+1}(s') is interpolated bilinearly, periodic
in θ and clamped in ω, as one sparse matrix W so that a backup is r + γ W V.

Two numbers come out: the grid value V_0(s0), and the return of the greedy policy that uses V
with a one-step look-ahead on the MuJoCo model itself (``greedy_return``), a lower bound on
the optimum over the action set, with no interpolation error in the dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from lrsel.reference.problem import TrialProblem, discounted_sum
from lrsel.rewards import wrap_angle


@dataclass
class PendulumGrid:
    """n_theta nodes over [−π, π) (periodic), n_omega over [−ω_max, ω_max] rad/s, n_actions
    levels over the action bounds."""

    n_theta: int = 181
    n_omega: int = 121
    omega_max: float = 25.0
    n_actions: int = 13

    def nodes(self) -> tuple[np.ndarray, np.ndarray]:
        theta = -np.pi + 2 * np.pi * np.arange(self.n_theta) / self.n_theta
        return theta, np.linspace(-self.omega_max, self.omega_max, self.n_omega)

    def interpolation(self, theta: np.ndarray, omega: np.ndarray) -> sparse.csr_matrix:
        """Sparse (len(theta), n_theta·n_omega) bilinear weights; node index i·n_omega + j."""
        h_t = 2 * np.pi / self.n_theta
        h_w = 2 * self.omega_max / (self.n_omega - 1)
        t = (wrap_angle(theta) + np.pi) / h_t
        i0 = np.floor(t).astype(int) % self.n_theta
        ft = t - np.floor(t)
        i1 = (i0 + 1) % self.n_theta
        w = np.clip((omega + self.omega_max) / h_w, 0, self.n_omega - 1 - 1e-12)
        j0 = np.floor(w).astype(int)
        fw = w - j0
        rows = np.repeat(np.arange(len(theta)), 4)
        cols = np.stack(
            [
                i0 * self.n_omega + j0,
                i0 * self.n_omega + j0 + 1,
                i1 * self.n_omega + j0,
                i1 * self.n_omega + j0 + 1,
            ],
            axis=1,
        ).ravel()
        vals = np.stack(
            [(1 - ft) * (1 - fw), (1 - ft) * fw, ft * (1 - fw), ft * fw], axis=1
        ).ravel()
        n = self.n_theta * self.n_omega
        return sparse.csr_matrix((vals, (rows, cols)), shape=(len(theta), n))


@dataclass
class VIResult:
    grid: PendulumGrid
    values: np.ndarray  # (N+1, n_states) V_j at the nodes
    actions: np.ndarray  # (n_actions, nu)
    grid_value: float  # V_0(s0), interpolated
    greedy_return: float  # R of the look-ahead greedy policy on the MuJoCo model
    greedy_final_state: np.ndarray

    def summary(self) -> dict:
        g = self.grid
        return {
            "grid": [g.n_theta, g.n_omega],
            "omega_max": g.omega_max,
            "n_actions": g.n_actions,
            "grid_value": self.grid_value,
            "greedy_return": self.greedy_return,
            "greedy_final_state": self.greedy_final_state.tolist(),
        }


def value_iteration(problem: TrialProblem, grid: PendulumGrid | None = None) -> VIResult:
    """Solve the recursion above for the one-hinge pendulum ``problem`` (x = [θ, ω])."""
    grid = grid or PendulumGrid()
    f, gamma, N = problem.dynamics, problem.gamma, problem.horizon
    theta, omega = grid.nodes()
    S = np.stack(np.meshgrid(theta, omega, indexing="ij"), axis=-1).reshape(-1, 2)
    acts = np.linspace(problem.u_low, problem.u_high, grid.n_actions)
    nS, nA = S.shape[0], acts.shape[0]
    Xb = np.repeat(S, nA, axis=0)
    Ub = np.tile(acts, (nS, 1))
    Xn = f.step_batch(Xb, Ub)
    R = np.asarray(problem.reward(Xb, Ub, Xn)).reshape(nS, nA)
    W = grid.interpolation(Xn[:, 0], Xn[:, 1])
    V = np.zeros((N + 1, nS))
    for j in range(N - 1, -1, -1):
        V[j] = (R + gamma * (W @ V[j + 1]).reshape(nS, nA)).max(axis=1)

    def interp(j: int, X: np.ndarray) -> np.ndarray:
        return grid.interpolation(X[:, 0], X[:, 1]) @ V[j]

    x0 = problem.x0
    grid_value = float(interp(0, x0[None])[0])
    x, rewards = x0.copy(), []
    for j in range(N):
        xs = np.repeat(x[None], nA, axis=0)
        nxt = f.step_batch(xs, acts)
        r = np.asarray(problem.reward(xs, acts, nxt))
        best = int(np.argmax(r + gamma * interp(j + 1, nxt)))
        rewards.append(r[best])
        x = nxt[best]
    greedy = discounted_sum(np.array(rewards), gamma)
    return VIResult(grid, V, acts, grid_value, greedy, np.array([wrap_angle(x[0]), x[1]]))
