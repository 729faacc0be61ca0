"""Value-Gradient Based Policy (thesis chapter 6, Algorithm 6.1).

A critic-only agent: it learns V (the critic) and a process model (LLR), knows the reward
function, and acts by maximising R + γV over the next step (section 6-6):

    per step, after measuring s' and r:
        critic update with (s, r, s')                      (Alg. 6.1 lines 5-8)
        insert [s a | s'] in the process-model memory      (line 10)
        (β_s, β_a, β_b) ← LLR fit at s'                    (line 12)
        a_c ← solve −∂R/∂a = γ ∂V/∂s(s') β_a               (line 13, eq. 6-39)
        a ← clip(clip(a_c) + ε), ε ~ N(0, σ²)              (lines 14-15)

Three critics, one agent each: ``vgbp-lstd`` (RBF LSTD(λ), solved every ``solve_every``
trials), ``vgbp-llr`` (LLR critic) and ``vgbp-td`` (RBF TD(λ) with a learning rate).

Choices the thesis leaves open, documented here:
* the LLR fit needs an action as part of its query input ("obtain β^P from M^P for
  s_{k+1}" names only the state); we query at the centre of the action box, so the greedy
  policy is a function of the state alone (the pendulum and the arm are control-affine, so
  β_a hardly depends on the query action);
* ``explore_every`` = k adds the noise on every k-th step of a trial only (Table 6-2's
  "once every three time steps"); the other steps apply the clipped greedy action.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lrsel.agents.base import Agent, Param
from lrsel.agents.process_model import ProcessModel
from lrsel.agents.value_gradient import first_order_action, next_state_action
from lrsel.critics import LinearCritic, LlrCritic, LstdCritic, TdCritic
from lrsel.errors import UserError
from lrsel.features import RbfGrid
from lrsel.rewards import QuadraticReward

PENDULUM, ARM = "pendulum-swingup", "arm-regulator"

COMMON_PARAMS = {
    "sigma": Param({PENDULUM: 1.0, ARM: 0.05, "*": 0.1}, "exploration noise std (action units)"),
    "explore_every": Param(1, "add exploration noise on every k-th step"),
    "action_form": Param("first_order", "first_order (eq. 6-39) or next_state (argmax R + γV(ŝ'))"),
    "model_capacity": Param({PENDULUM: 2500, ARM: 5000, "*": 2500}, "process model memory N^P"),
    "model_k": Param({PENDULUM: 30, ARM: 80, "*": 30}, "process model neighbours K^P"),
    "model_scaling": Param(
        {PENDULUM: [1.0, 0.1, 1.0], ARM: [1.0, 0.05, 1.0, 0.05, 5.0, 5.0]},
        "process model input scaling diag(W) over [s; a]",
    ),
    "model_replacement": Param("redundancy", "memory replacement: redundancy or oldest"),
}

RBF_PARAMS = {
    "rbf_count": Param({PENDULUM: [20, 20], ARM: [5, 3, 5, 3]}, "RBF centres per state dimension"),
    "rbf_low": Param({PENDULUM: [-math.pi, -25.0], ARM: [-1.2, -0.8, -1.2, -0.8]}, "lowest centre"),
    "rbf_high": Param({PENDULUM: [math.pi, 25.0], ARM: [1.2, 0.8, 1.2, 0.8]}, "highest centre"),
    "lam": Param(0.3, "eligibility trace decay λ"),
}


class VgbpAgent(Agent):
    """VGBP with a critic chosen by the subclass (see the module docstring)."""

    def __init__(self, task, params: dict[str, Any], rng: np.random.Generator) -> None:
        super().__init__(task, params, rng)
        p = self.p
        if p["action_form"] not in ("first_order", "next_state"):
            raise UserError(
                f"action_form must be first_order or next_state, got {p['action_form']!r}"
            )
        if p["model_replacement"] not in ("redundancy", "oldest"):
            raise UserError(
                f"model_replacement must be redundancy or oldest, got {p['model_replacement']!r}"
            )
        if p["explore_every"] < 1 or p["sigma"] < 0:
            raise UserError("explore_every must be >= 1 and sigma >= 0")
        self.gamma = task.discount
        self.reward = QuadraticReward.from_spec(task)
        self.low, self.high = task.action_low, task.action_high
        try:
            self.model = ProcessModel(
                task.state_dim, task.action_dim, p["model_capacity"], p["model_k"],
                p["model_scaling"], task.periodic, p["model_replacement"],
            )  # fmt: skip
            self.critic = self.make_critic()
        except ValueError as exc:
            raise UserError(f"agent {self.name}: {exc}") from None
        self._query_action = 0.5 * (self.low + self.high)
        self._step = 0
        self._linear = isinstance(self.critic, LinearCritic)
        self._feat_state = self._feat = None
        self._fit_state = self._fit = None

    def make_critic(self):
        raise NotImplementedError

    def _rbf(self) -> RbfGrid:
        p = self.p
        return RbfGrid(p["rbf_low"], p["rbf_high"], [int(c) for c in p["rbf_count"]])

    # -- acting -----------------------------------------------------------------------
    def _features(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """φ(s) and ∂φ/∂s of a linear critic, computed once per state and reused: the
        φ(s') of one step's critic update is the φ(s) of the next, and its Jacobian
        gives the action's value gradient."""
        key = self._feat_state
        if key is None or not (key is s or (key == s).all()):
            self._feat = self.critic.features.phi_and_jacobian(s)
            self._feat_state = s
        return self._feat

    def value_gradient(self, s: np.ndarray) -> np.ndarray:
        """∂V/∂s at s (eq. 6-31 for the RBF critics, β_s^C for the LLR critic)."""
        if self._linear:
            return self._features(s)[1].T @ self.critic.theta
        return self.critic.gradient(s)

    def greedy_action(self, s: np.ndarray) -> np.ndarray:
        """The clipped maximiser of R + γV over the next step, before exploration."""
        beta_s, beta_a, beta_b, self._fit = self.model.local(s, self._query_action)
        self._fit_state = s
        a = first_order_action(self.value_gradient(s), beta_a, self.reward.P, self.gamma)
        if self.p["action_form"] == "next_state":
            a = next_state_action(
                s, beta_s, beta_a, beta_b, self.critic, self.reward, self.gamma,
                self.low, self.high, start=a,
            )  # fmt: skip
        return np.clip(a, self.low, self.high)

    def begin_trial(self, s0: np.ndarray) -> None:
        self._step = 0

    def act(self, s: np.ndarray) -> np.ndarray:
        a = self.greedy_action(s)
        self.last_greedy_action = a
        self._step += 1
        if self.greedy or (self._step - 1) % self.p["explore_every"] != 0:
            return a
        noise = self.rng.normal(0.0, self.p["sigma"], self.task.action_dim)
        return np.clip(a + noise, self.low, self.high)

    # -- learning ---------------------------------------------------------------------
    def observe(self, s, a, r, s_next, terminal) -> None:
        if self.greedy:
            return
        if self._linear:
            phi = self._features(s)[0]
            phi_next = self._features(s_next)[0]
            self.critic.update(phi, r, phi_next, terminal)
        else:
            self.critic.observe(s, r, s_next, terminal)
        fit = self._fit if self._fit_state is s else None
        self.model.add(s, a, s_next, fit)

    def end_trial(self) -> None:
        if not self.greedy:
            self.critic.end_of_trial()


class VgbpLstd(VgbpAgent):
    """VGBP with an RBF LSTD(λ) critic (sections 6-7-1 and 6-7-3)."""

    name = "vgbp-lstd"
    description = "VGBP, RBF LSTD(lambda) critic solved every solve_every trials (ch. 6)"
    params = {
        **COMMON_PARAMS,
        **RBF_PARAMS,
        "q": Param(0.5, "A0 = q I, the LSTD initialisation (section 7-1-1)"),
        "solve_every": Param({PENDULUM: 1, ARM: 4, "*": 1}, "solve the critic every n trials"),
    }

    def make_critic(self):
        p = self.p
        return LstdCritic(
            self._rbf(), gamma=self.gamma, lam=p["lam"], q=p["q"], b0=0.0, mode="batched",
            block_trials=int(p["solve_every"]), cond_warn=None,
        )  # fmt: skip


class VgbpTd(VgbpAgent):
    """VGBP with an RBF TD(λ) critic and a learning rate (the thesis' ``VGBP_td``)."""

    name = "vgbp-td"
    description = "VGBP, RBF TD(lambda) critic with learning rate alpha"
    params = {
        **COMMON_PARAMS,
        **RBF_PARAMS,
        "lam": Param(0.65, "eligibility trace decay λ"),
        "alpha": Param(0.2, "critic learning rate α"),
    }

    def make_critic(self):
        p = self.p
        return TdCritic(self._rbf(), alpha=p["alpha"], gamma=self.gamma, lam=p["lam"])


class VgbpLlr(VgbpAgent):
    """VGBP with the LLR critic (Table 6-2)."""

    name = "vgbp-llr"
    description = "VGBP, LLR critic and process model (Table 6-2)"
    params = {
        **COMMON_PARAMS,
        "explore_every": Param(3, "add exploration noise on every k-th step (Table 6-2: 3)"),
        "critic_capacity": Param(2000, "critic memory N^C"),
        "critic_k": Param(20, "critic neighbours K^C"),
        "critic_scaling": Param(
            {PENDULUM: [1.0, 0.1], ARM: [1.0, 0.05, 1.0, 0.05]}, "critic diag(W)"
        ),
        "alpha": Param(0.1, "critic learning rate α"),
        "lam": Param(0.65, "eligibility trace decay λ"),
        # Not in the thesis: without merging, repeated visits of the fixed start state fill
        # the K neighbours with copies and the critic's slope there vanishes (llr_critic.py).
        "critic_merge_radius": Param(
            0.02, "a state this close (scaled units) to a stored one is not stored again"
        ),
    }

    def make_critic(self):
        p = self.p
        periods = [2 * np.pi if q else None for q in self.task.periodic]
        return LlrCritic(
            self.task.state_dim, capacity=p["critic_capacity"], k=p["critic_k"],
            scaling=p["critic_scaling"], alpha=p["alpha"], gamma=self.gamma, lam=p["lam"],
            merge_radius=p["critic_merge_radius"], periods=periods,
        )  # fmt: skip
