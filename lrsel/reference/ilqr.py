"""Box-constrained iLQR (Tassa, Mansard & Todorov 2014) on a ``TrialProblem``.

Backward pass: second-order expansion of the cost-to-go with Gauss–Newton dynamics
(A(k), B(k) from finite differences of the MuJoCo control step), Levenberg–Marquardt
regularisation μ on Q_uu and an exact box QP for the control step (clamped directions get no
feedback). Forward pass: the closed-loop rollout u = clip(ū + α k + K (x − x̄)) on the MuJoCo
model with a backtracking line search on α, accepted when the actual cost reduction is at
least ``accept`` times the predicted one.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from lrsel.reference.problem import TrialProblem


def box_qp(H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """argmin ½ vᵀHv + gᵀv subject to lo ≤ v ≤ hi, for H positive definite of small size m,
    by enumerating the 3^m active sets; returns (v, free) with ``free`` the unclamped mask."""
    m = g.shape[0]
    best, best_v, best_free = np.inf, None, None
    for pattern in itertools.product((0, 1, 2), repeat=m):
        code = np.array(pattern)
        free = code == 0
        v = np.where(code == 1, lo, hi).astype(float)
        if free.any():
            Hf = H[np.ix_(free, free)]
            rhs = -(g[free] + H[np.ix_(free, ~free)] @ v[~free])
            v[free] = np.linalg.solve(Hf, rhs)
            if np.any(v[free] < lo[free] - 1e-12) or np.any(v[free] > hi[free] + 1e-12):
                continue
        value = 0.5 * v @ H @ v + g @ v
        if value < best:
            best, best_v, best_free = value, v, free
    return best_v, best_free


@dataclass
class ILQRResult:
    """The optimised trajectory, its feedback gains and convergence figures."""

    X: np.ndarray  # (N+1, nx) states
    U: np.ndarray  # (N, nu) controls
    K: np.ndarray  # (N, nu, nx) feedback gains at (X, U)
    cost: float  # J = −R
    iterations: int
    converged: bool
    history: list[float] = field(default_factory=list)  # J after each accepted iteration
    last_rel_improvement: float = np.nan
    final_mu: float = 0.0
    max_feedforward: float = np.nan  # max |k(k)| of the last backward pass

    def summary(self) -> dict:
        return {
            "iterations": self.iterations,
            "converged": bool(self.converged),
            "cost": self.cost,
            "last_rel_improvement": self.last_rel_improvement,
            "max_feedforward": self.max_feedforward,
            "final_mu": self.final_mu,
        }


def _backward(problem: TrialProblem, X, U, A, B, mu):
    """One backward pass; returns (k, K, expected [Δ1, Δ2]) or None if Q_uu is not PD."""
    lx, lxx, lu, luu = problem.cost_derivatives(X, U)
    N, nu = U.shape
    nx = X.shape[1]
    k_ff = np.zeros((N, nu))
    K = np.zeros((N, nu, nx))
    Vx, Vxx = lx[N].copy(), lxx[N].copy()
    d1 = d2 = 0.0
    for k in range(N - 1, -1, -1):
        At, Bt = A[k].T, B[k].T
        Qx = lx[k] + At @ Vx
        Qu = lu[k] + Bt @ Vx
        VB = Vxx @ B[k]
        Qxx = lxx[k] + At @ Vxx @ A[k]
        Quu = luu[k] + Bt @ VB
        Qux = VB.T @ A[k]
        H = Quu + mu * np.eye(nu)
        try:
            np.linalg.cholesky(H)
        except np.linalg.LinAlgError:
            return None
        v, free = box_qp(H, Qu, problem.u_low - U[k], problem.u_high - U[k])
        k_ff[k] = v
        if free.any():
            K[k][free] = -np.linalg.solve(H[np.ix_(free, free)], Qux[free])
        Kk, kk = K[k], k_ff[k]
        d1 += kk @ Qu
        d2 += 0.5 * kk @ Quu @ kk
        Vx = Qx + Kk.T @ Quu @ kk + Kk.T @ Qu + Qux.T @ kk
        Vxx = Qxx + Kk.T @ Quu @ Kk + Kk.T @ Qux + Qux.T @ Kk
        Vxx = 0.5 * (Vxx + Vxx.T)
    return k_ff, K, (d1, d2)


def _forward(problem: TrialProblem, X, U, k_ff, K, alpha):
    """Closed-loop rollout around (X, U) with step α; returns (Xn, Un)."""
    f = problem.dynamics
    Xn = np.empty_like(X)
    Un = np.empty_like(U)
    Xn[0] = X[0]
    for k in range(U.shape[0]):
        u = U[k] + alpha * k_ff[k] + K[k] @ f.difference(Xn[k], X[k])
        Un[k] = np.clip(u, problem.u_low, problem.u_high)
        Xn[k + 1] = f.step(Xn[k], Un[k], warm=k > 0)
    return Xn, Un


def ilqr(
    problem: TrialProblem,
    U0: np.ndarray,
    max_iter: int = 100,
    tol: float = 1e-7,
    mu0: float = 1e-6,
    accept: float = 1e-4,
    eps: tuple[float, float] = (1e-6, 1e-6),
) -> ILQRResult:
    """Minimise J = −R from the initial controls ``U0`` (N, nu); converged when an accepted
    step improves J by less than ``tol`` relative or no descent is predicted; stalled
    (``converged`` False) when no step is accepted even at μ = 1e8.
    ``eps`` = (ε_x, ε_u), the finite-difference steps of the Jacobians."""
    f = problem.dynamics
    U = np.clip(np.asarray(U0, dtype=float), problem.u_low, problem.u_high)
    X = f.rollout(problem.x0, U)
    J = -problem.trial_return(X, U)
    history = [J]
    mu, converged, rel, it = mu0, False, np.nan, 0
    alphas = 0.5 ** np.arange(11)
    max_ff = np.nan
    while it < max_iter:
        it += 1
        A, B = f.jacobians(X, U, *eps)
        accepted = False
        while mu < 1e8 and not accepted:
            back = _backward(problem, X, U, A, B, mu)
            if back is None:
                mu = max(mu * 10, 1e-6)
                continue
            k_ff, K, (d1, d2) = back
            max_ff = float(np.abs(k_ff).max())
            for alpha in alphas:
                expected = -(alpha * d1 + alpha**2 * d2)
                if expected <= 0:
                    break
                Xn, Un = _forward(problem, X, U, k_ff, K, alpha)
                Jn = -problem.trial_return(Xn, Un)
                if J - Jn >= accept * expected:
                    accepted = True
                    break
            if not accepted:
                if expected <= 0 or max_ff < 1e-9:
                    break
                mu = max(mu * 10, 1e-6)
        if not accepted:  # converged unless the step was refused at the largest μ
            converged = mu < 1e8
            break
        rel = (J - Jn) / max(abs(J), 1e-12)
        X, U, J = Xn, Un, Jn
        history.append(J)
        mu = max(mu / 10, 1e-9)
        if rel < tol:
            converged = True
            break
    A, B = f.jacobians(X, U, *eps)
    back = _backward(problem, X, U, A, B, max(mu, 1e-9))
    K = back[1] if back is not None else np.zeros((U.shape[0], U.shape[1], X.shape[1]))
    return ILQRResult(X, U, K, J, it, converged, history, rel, mu, max_ff)
