"""VGBP action selection (thesis section 6-6, eqs. 6-26 to 6-28 and 6-39).

Both forms choose the action that maximises the right-hand side of the Bellman equation,
R(s, a, s') + γ V(s'), with s' from a locally linear process model
s' = β_s s + β_a a + β_b (eq. 6-29):

* ``first_order_action``: the thesis' form. V is linearised at the *current* state,
  V(s') ≈ V(s) + ∂V/∂s(s) β_a a (eq. 6-27), and the stationarity condition
  −∂R/∂a = γ ∂V/∂s β_a (eq. 6-28) is solved. For the quadratic reward's action penalty
  −aᵀPa this is a = ½ γ P⁻¹ β_aᵀ ∂V/∂sᵀ (eq. 6-39). The state penalty of R depends on s',
  which the thesis' R(s, a) treats as independent of a; so does this form.
* ``next_state_action``: maximises R(ŝ'(a), a) + γ V(ŝ'(a)) over the action box with the
  full reward and the critic evaluated at the predicted next state (a bounded quasi-Newton
  solve started from the first-order action and the box corners). It removes the overshoot
  of section 7-2-3 (Figure 7-5), where the value is far from linear over one step.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from lrsel.rewards import QuadraticReward


def first_order_action(
    dV_ds: np.ndarray, beta_a: np.ndarray, P: np.ndarray, gamma: float
) -> np.ndarray:
    """a = ½ γ P⁻¹ β_aᵀ (∂V/∂s)ᵀ (eq. 6-39), unclipped. P is the diagonal of the penalty."""
    return 0.5 * gamma * (beta_a.T @ dV_ds) / P


def next_state_action(
    s: np.ndarray,
    beta_s: np.ndarray,
    beta_a: np.ndarray,
    beta_b: np.ndarray,
    critic,
    reward: QuadraticReward,
    gamma: float,
    low: np.ndarray,
    high: np.ndarray,
    start: np.ndarray | None = None,
) -> np.ndarray:
    """argmax over a ∈ [low, high] of R(ŝ', a) + γ V(ŝ'), ŝ' = β_s s + β_a a + β_b.

    ``critic`` provides ``value_and_gradient(s)``. The termination penalty of the reward is
    not part of the objective (it is a jump, not a cost the solver can follow).
    """
    base = beta_s @ s + beta_b
    Q, P = reward.Q, reward.P

    def negative_q(a: np.ndarray) -> tuple[float, np.ndarray]:
        x = base + beta_a @ a
        v, dv = critic.value_and_gradient(x)
        xw = reward.wrap(x)
        q = -(xw * xw) @ Q - (a * a) @ P + gamma * v
        dq = beta_a.T @ (-2.0 * Q * xw + gamma * dv) - 2.0 * P * a
        return -float(q), -dq

    starts = [np.clip(start, low, high)] if start is not None else []
    starts += [low.copy(), high.copy()]
    best_a, best_f = None, np.inf
    for a0 in starts:
        res = minimize(
            negative_q, a0, jac=True, method="L-BFGS-B", bounds=list(zip(low, high, strict=True))
        )
        if res.fun < best_f:
            best_a, best_f = res.x, res.fun
    return best_a
