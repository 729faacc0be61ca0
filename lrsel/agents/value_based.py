"""Value-based baselines: Sarsa(λ) as in section 6-7-1 and Watkins' Q-learning (2-2-1).

Both learn linear action values Q(s, a) = θ_aᵀ φ(s) over a discrete action set
(``lrsel.critics.action_values``) with φ the task's normalised RBF grid (20×20 over
[−π, π] × [−25, 25] on the pendulum, 6-7-1) and act ε-greedily
(``lrsel.policies.EpsilonGreedy``: a uniformly random action with probability ε, which may
coincide with the greedy one; ties broken at random) with the thesis' schedule (eq. 6-40)

    ε(trial) = max(ε_min, d^(trial − 1)),  d = 0.96, ε_min = 0.1, trial counted from 1.

Discrete actions: ``action_levels`` evenly spaced values per action component from the
lower to the upper bound, all combinations. Three levels give the thesis' {−3, 0, 3} V on
the pendulum; on the arm (not in the thesis, our choice) {−0.1, 0, 0.1}² N m, 9 actions:
the two bounds and zero per joint, so the agent can stop, hold and push either way.

Sarsa chooses the next action a' inside ``observe`` (it needs it for its target) and
returns exactly that action from the next ``act``. Choices the thesis leaves open: θ₀ = 0
(optimistic, all rewards are negative), accumulating traces decaying with λ (eq. 6-13),
traces reset at every trial start. Q-learning takes Sarsa's features and exploration;
its traces (λ, default 0 = one-step Q-learning) are cut after exploratory actions.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from lrsel.agents.base import Agent
from lrsel.agents.groups import make_rbf, rbf_features, rbf_params
from lrsel.agents.params import Float, Int
from lrsel.agents.registry import register
from lrsel.critics.action_values import LinearActionValues
from lrsel.features.base import grid_states
from lrsel.policies import EpsilonGreedy

__all__ = ["QLearning", "Sarsa", "discrete_actions", "epsilon_schedule"]


def discrete_actions(low: np.ndarray, high: np.ndarray, levels: int) -> np.ndarray:
    """All combinations of ``levels`` evenly spaced values per component, ``(levels^m, m)``."""
    axes = [np.linspace(lo, hi, levels) for lo, hi in zip(low, high, strict=True)]
    return np.array(list(itertools.product(*axes)), dtype=float)


def epsilon_schedule(trial: int, decay: float, minimum: float) -> float:
    """ε of trial ``trial`` (counted from 1): max(ε_min, decay^(trial − 1)) (eq. 6-40)."""
    return max(minimum, decay ** (trial - 1))


class DiscreteValueAgent(Agent):
    """Shared machinery: features, discrete actions, ε schedule, the next-action cache."""

    params = {
        **rbf_params(),
        "action_levels": Int(3, "discrete values per action component (bounds and between)",
                             minimum=2),
        "alpha": Float(0.5, "learning rate α", 0.0, above=True),
        "lam": Float(0.85, "eligibility trace decay λ", 0.0, 1.0),
        "epsilon_decay": Float(0.96, "ε = max(ε_min, decay^(trial−1)) (eq. 6-40)", 0.0, 1.0),
        "epsilon_min": Float(0.1, "the smallest exploration probability ε_min", 0.0, 1.0),
    }  # fmt: skip

    def __init__(self, task, params: dict[str, Any], rng: np.random.Generator) -> None:
        super().__init__(task, params, rng)
        p = self.p
        self.features = make_rbf(p)
        self.actions = discrete_actions(task.action_low, task.action_high, p["action_levels"])
        self.q = LinearActionValues(
            self.features.n_features, len(self.actions), p["alpha"], task.discount, p["lam"]
        )
        self.policy = EpsilonGreedy(len(self.actions), 1.0)
        self.trial = 0
        self._next = None  # (state object, its φ, the action index chosen for it)
        self._taken: int | None = None
        self._taken_phi: np.ndarray | None = None

    @classmethod
    def memory_bytes(cls, task, params) -> dict[str, float]:
        n = rbf_features(params) * params["action_levels"] ** task.action_dim
        return {"rbf_count": 8.0 * n * 4}  # θ and its double buffer, e, the temporary (α δ) e

    def _phi(self, s: np.ndarray) -> np.ndarray:
        return self.features(s)

    def _choose(self, q: np.ndarray) -> int:
        return self.policy.greedy(q) if self.greedy else self.policy.choose(q, self.rng)

    # -- the loop -----------------------------------------------------------------------
    def begin_trial(self, s0: np.ndarray) -> None:
        self.trial += 0 if self.greedy else 1
        self.policy.epsilon = epsilon_schedule(
            max(self.trial, 1), self.p["epsilon_decay"], self.p["epsilon_min"]
        )
        self._next = None

    @property
    def last_greedy_action(self) -> np.ndarray | None:
        """The greedy action at the state of the last ``act``, under θ as it was then.

        Evaluated when first read (the runner reads it only when it records a trial): ``act``
        keeps φ(s) and the θ array of that moment. The critic's double buffer leaves that
        array unchanged through the next update (which writes the other one); ``observe``
        evaluates the greedy action before a second update would overwrite it.
        """
        if self._greedy_pending is not None:
            self._evaluate_greedy()
        return self._last_greedy

    @last_greedy_action.setter
    def last_greedy_action(self, value: np.ndarray | None) -> None:
        self._last_greedy, self._greedy_pending = value, None

    _last_greedy: np.ndarray | None = None
    _greedy_pending: tuple[np.ndarray, np.ndarray] | None = None  # (φ(s), θ array at act)

    def _evaluate_greedy(self) -> None:
        phi, theta = self._greedy_pending
        self._greedy_pending = None
        self._last_greedy = self.actions[self.policy.greedy(theta.dot(phi))]

    def act(self, s: np.ndarray) -> np.ndarray:
        nxt = self._next
        if nxt is not None and nxt[0] is s:  # chosen in observe, under the θ before its update
            phi, i = nxt[1], nxt[2]
            self._last_greedy, self._greedy_pending = None, (phi, self.q.theta)
        else:
            phi = self._phi(s)
            q = self.q.values(phi)
            i = self._choose(q)  # in greedy mode the greedy action itself
            self.last_greedy_action = self.actions[i if self.greedy else self.policy.greedy(q)]
        self._taken, self._taken_phi = i, phi
        return self.actions[i].copy()

    def observe(self, s, a, r, s_next, terminal) -> None:
        if self.greedy:
            return
        phi = self._taken_phi if self._taken is not None else self._phi(s)
        i = self._taken if self._taken is not None else self._index(a)
        phi_next = self._phi(s_next)
        q_next = self.q.values(phi_next)
        i_next = self.policy.choose(q_next, self.rng)  # learning: not greedy
        pending = self._greedy_pending
        if pending is not None and pending[1] is not self.q.theta:
            self._evaluate_greedy()  # its θ is the buffer this update overwrites
        self.learn(phi, i, float(r), phi_next, i_next, bool(terminal), q_next)
        self._next = (s_next, phi_next, i_next)
        self._taken = None

    def learn(self, phi, i, r, phi_next, i_next, terminal, q_next) -> None:
        """One update from (φ(s), a, r, φ(s'), a', terminal); ``q_next`` = Q(s', ·) before it."""
        raise NotImplementedError

    def _index(self, a: np.ndarray) -> int:
        """The discrete action nearest to ``a`` (for transitions not chosen by ``act``)."""
        return int(np.argmin(((self.actions - np.asarray(a, float)) ** 2).sum(axis=1)))

    def end_trial(self) -> None:
        if not self.greedy:
            self.q.end_trial()
        self._next = None

    def greedy_action(self, s: np.ndarray) -> np.ndarray:
        return self.actions[self.policy.greedy(self.q.values(self._phi(s)))].copy()

    # -- what a viewer shows ------------------------------------------------------------
    def value_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray:
        """max_a Q(s, a) on the grid (the greedy policy's value estimate)."""
        S, shape = grid_states(axes, self.task.state_dim)
        return self.q.values(self.features(S)).max(axis=1).reshape(shape)

    def policy_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray:
        S, shape = grid_states(axes, self.task.state_dim)
        best = np.argmax(self.q.values(self.features(S)), axis=1)  # first maximum
        return self.actions[best].reshape(*shape, self.task.action_dim)

    def state_domain(self) -> tuple[np.ndarray, np.ndarray]:
        grid = self.features.grid
        return grid.low.copy(), grid.high.copy()


@register("sarsa", tags=("value-based", "ch6"))
class Sarsa(DiscreteValueAgent):
    """Sarsa(lambda), RBFs per discrete action, epsilon-greedy with eq. 6-40's schedule."""

    def learn(self, phi, i, r, phi_next, i_next, terminal, q_next) -> None:
        self.q.sarsa(phi, i, r, phi_next, i_next, terminal)


@register("q-learning", tags=("value-based", "ch2"))
class QLearning(DiscreteValueAgent):
    """Watkins' Q-learning (lambda, default 0), Sarsa's features and exploration."""

    params = {
        **DiscreteValueAgent.params,
        "lam": Float(0.0, "trace decay λ (Watkins: cut after exploratory actions)", 0.0, 1.0),
    }

    def learn(self, phi, i, r, phi_next, i_next, terminal, q_next) -> None:
        self.q.q_learning(phi, i, r, phi_next, i_next, terminal, q_next=q_next)
