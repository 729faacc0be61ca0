"""Automatic A₀ for an LSTD critic: detect overfitting and restart with a larger A₀.

Our extension (feature F3) of the thesis' recommendation (9-2; section 7-1-1): "If it is
possible to automatically determine if overfitting occurs, the learning experiment could be
restarted with a bigger initial matrix A₀. The algorithm is then independent on the critic
initialization."

Detector. Every reward lies in [r_min, r_max], so every value lies in the feasible range

    V_min = r_min/(1 − γ) (+ the termination reward if the task has one) ≤ V ≤ r_max/(1 − γ),

and, for normalised RBFs (φ ≥ 0, Σφ = 1), so would the weights θ of a critic that fits a
value function without overfitting. Section 7-1-1 describes overfitting with too small a q
exactly as weights far outside such a range: "assigning very large values to unvisited
states", both very positive (attractive) and very negative (the valleys of Figure 7-1a). A
weight outside the range widened by ``margin``·(V_max − V_min) flags the critic. Two
ranges (``bounds``):

* ``"task"``: r_min, r_max of the task's reward function (F3 as THESIS-AC proposes it). On
  the pendulum V_min = −120.8/0.03 = −4027, which q = 10⁻² (final return −2960 in our
  q-study, no swing-up) never leaves: its weights stay near −2700, so ``q=auto`` with these
  bounds stops at q = 10⁻².
* ``"returns"`` (default): the lowest discounted return observed, rescaled to an infinite
  horizon: per step k of a trial of T steps, Ĝ_k = G_k/(1 − γ^{T−k}) with
  G_k = Σ_{j≥k} γ^{j−k} r_{j+1} (the rate of the truncated return, continued), over the
  first half of every trial so far (where the truncated part weighs ≥ 1 − γ^{T/2}). A
  weight below the lowest Ĝ is a value worse than anything the agent has experienced —
  the "valleys" of unvisited states that, once assigned, are never corrected (7-1-1). The
  upper bound stays the task's r_max/(1 − γ) (0 on both tasks), which the prior θ₀ = b₀/q
  = 0 of unvisited features meets, so optimism is not flagged. On the pendulum, q = 10⁻²
  leaves weights near −2750 with Ĝ above −2200; q = 0.1 keeps them above 0.9·Ĝ (our
  probes, seed 0).

The condition number of A (section 7-2-2) is a further, optional detector (``cond_max``).

Restart. q ← ``factor``·q (up to ``q_max``), either keeping the recorded statistics
(``restart="keep"``: A ← A + (q' − q)I, exactly LSTD with the new A₀ on the same data) or
discarding them (``restart="reset"``: the thesis' restart of the learning experiment, for
the critic; the process model keeps its samples).

The reward bounds come from the task's quadratic reward over the box the critic's grid
covers (the pendulum's ω is saturated at the grid edge, ±25 rad/s): r_max = 0,
r_min = −(Σ_i Q_ii max s_i² + Σ_j P_jj max a_j²); on the pendulum V_min = −120.8/0.03 =
−4027.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = ["AutoPrior", "feasible_value_range"]


def feasible_value_range(task, low: np.ndarray, high: np.ndarray) -> tuple[float, float]:
    """(V_min, V_max) of a quadratic-reward task over the state box [low, high]."""
    s_max = np.maximum(np.abs(low), np.abs(high))
    if task.periodic is not None:
        s_max = np.where(np.asarray(task.periodic), np.minimum(s_max, np.pi), s_max)
    a_max = np.maximum(np.abs(task.action_low), np.abs(task.action_high))
    r_min = -float(task.reward_Q @ s_max**2 + task.reward_P @ a_max**2)
    v_min = r_min / (1.0 - task.discount)
    if task.termination is not None:
        v_min += min(float(task.termination.reward), 0.0)
    return v_min, 0.0


@dataclass
class AutoPrior:
    """Watches an LSTD critic after every trial and enlarges its A₀ when it overfits.

    ``observe_reward(r)`` per step collects the trial's rewards; ``check(critic)`` after
    each trial (after the critic's solve) updates the lowest return and restarts the critic
    when it looks overfitted."""

    gamma: float
    task_range: tuple[float, float]
    q: float = 1e-3
    factor: float = 10.0
    q_max: float = 1e3
    margin: float = 0.01
    bounds: Literal["returns", "task"] = "returns"
    cond_max: float | None = None
    restart: Literal["keep", "reset"] = "keep"
    prior: float = 0.0
    history: list[tuple[int, float, str]] = field(default_factory=list)
    trials: int = 0
    lowest_return: float = 0.0
    _rewards: list[float] = field(default_factory=list)

    def observe_reward(self, r: float) -> None:
        self._rewards.append(float(r))

    def _end_trial_returns(self) -> None:
        r = np.asarray(self._rewards)
        self._rewards = []
        T = r.size
        if T == 0:
            return
        g = self.gamma ** np.arange(T)
        G = np.cumsum((r * g)[::-1])[::-1] / g  # G_k = Σ_{j≥k} γ^{j−k} r_j
        horizon = 1.0 - self.gamma ** (T - np.arange(T))
        half = max(1, T // 2)
        self.lowest_return = min(self.lowest_return, float((G / horizon)[:half].min()))

    def value_range(self) -> tuple[float, float]:
        """(V_min, V_max) the weights are checked against."""
        if self.bounds == "task":
            return self.task_range
        return min(self.lowest_return, self.prior), max(self.task_range[1], self.prior)

    def overfit(self, critic) -> str:
        """Why the critic looks overfitted ('' if it does not)."""
        lo, hi = self.value_range()
        pad = self.margin * (hi - lo)
        theta = critic.theta
        if theta.min() < lo - pad:
            return f"weight {theta.min():.4g} < V_min {lo:.4g}"
        if theta.max() > hi + pad:
            return f"weight {theta.max():.4g} > V_max {hi:.4g}"
        if self.cond_max is not None and not critic.cond <= self.cond_max:
            return f"cond(A) {critic.cond:.3g} > {self.cond_max:.3g}"
        return ""

    def check(self, critic) -> bool:
        """After a trial: restart the critic with a larger A₀ if it overfits; True if so."""
        self.trials += 1
        self._end_trial_returns()
        why = self.overfit(critic)
        if not why or self.q * self.factor > self.q_max:
            return False
        self.q *= self.factor
        system = critic.system
        if self.restart == "keep":
            system.set_prior(self.q)
        else:
            system.q = self.q
            critic.reset()
        self.history.append((self.trials, self.q, why))
        return True
